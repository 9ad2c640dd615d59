#!/usr/bin/env bash
# Renders the pictures in docs/images/ from the example scenes (after scripts/setup.sh):
#   bash docs/make_images.sh
set -euo pipefail
cd "$(dirname "$0")/.."
toonfem=build/release/apps/toonfem
out=$(mktemp -d)
img=docs/images
mkdir -p "$img"
still() {  # scene, frame number, picture name
  "$toonfem" run "scenes/$1.json" --out "$out/$1" --frames -q
  cp "$out/$1/frames/frame_$(printf %05d "$2").png" "$img/$3.png"
}
timelapse() {  # scene, moments, picture name
  "$toonfem" run "scenes/$1.json" --out "$out/$1" --timelapse "$2" -q
  cp "$out/$1/timelapse.png" "$img/$3.png"
}
timelapse fig1 14 fig1_bouncing_ball
timelapse fig6 10 fig6_plain_vs_stylised
still fig3 40 fig3_multibody
still fig5 30 fig5_complex_objects
still pile 75 pile
still paddle 24 paddle
still press 40 press
for p in subtle classic rubbery jelly; do timelapse "preset_$p" 12 "preset_$p"; done
# The animation principles (docs/model.md), each the same throw with and without it.
timelapse exaggeration 12 exaggeration
still anticipation 18 anticipation   # the frame before the contact
still follow_through 50 follow_through  # just after the paddles stop
timelapse goals 12 goals
timelapse principles 14 principles
# The rubbery preset dropped from 2.2 m with 1.8 m/s across: every bounce lower than the one before.
python3 - "$out/rubbery_bounces.json" <<'PY'
import json, sys
s = json.load(open("scenes/preset_rubbery.json"))
s.update(name="rubbery_bounces", duration=4.8, camera={"position": [0, 1.2, 9.0], "target": [0, 1.0, 0], "fov_deg": 40})
s["bodies"][0].update(position=[-3.6, 2.2, 0], velocity=[1.8, 0, 0])
s["output"] = {"video": False, "fps": 30, "width": 960, "height": 400}
json.dump(s, open(sys.argv[1], "w"))
PY
"$toonfem" run "$out/rubbery_bounces.json" --out "$out/rubbery_bounces" --timelapse 17 -q
cp "$out/rubbery_bounces/timelapse.png" "$img/rubbery_bounces.png"
# The same throw without and with output.style (smear and speed lines), and a close-up of a frame.
python3 - "$out" <<'PY'
import json, sys
s = json.load(open("scenes/smear.json"))
plain = json.loads(json.dumps(s))
del plain["output"]["style"]
plain["name"] = "smear_plain"
json.dump(plain, open(sys.argv[1] + "/smear_plain.json", "w"))
s.update(name="smear_close", camera={"position": [-2.2, 1.6, 2.2], "target": [-2.6, 1.6, 0], "fov_deg": 40})
json.dump(s, open(sys.argv[1] + "/smear_close.json", "w"))
PY
"$toonfem" run "$out/smear_plain.json" --out "$out/smear_plain" --timelapse 5 -q
cp "$out/smear_plain/timelapse.png" "$img/smear_off.png"
timelapse smear 5 smear_on
"$toonfem" run "$out/smear_close.json" --out "$out/smear_close" --frames -q
cp "$out/smear_close/frames/frame_00003.png" "$img/smear_closeup.png"
# The viewer, panels included (under Xvfb: no display needed).
xvfb-run -a -s "-screen 0 1280x720x24" "$toonfem" view scenes/fig3.json --width 1280 --height 720 \
  --keys "pppppppppppppppppppp " --max-frames 40 --screenshot "$img/viewer.png" >/dev/null
# The viewer on the smear scene, its style panel open.
xvfb-run -a -s "-screen 0 1280x720x24" "$toonfem" view scenes/smear.json --width 1280 --height 720 \
  --keys "ppppppppppppp " --max-frames 16 --screenshot "$img/viewer_style.png" >/dev/null
# fig3 imported into Blender by the add-on (its glb), frame 30, Workbench.
"$toonfem" run scenes/fig3.json --out "$out/fig3_blender" --export gltf --no-render -q
blender -b --factory-startup --python tests/blender/check_import.py -- --addon blender --run "$out/fig3_blender" \
  --method glb --report "$out/blender.json" --render "$PWD/$img/blender_fig3.png" --frame 30 >/dev/null
rm -rf "$out"
echo "pictures in $img/"
