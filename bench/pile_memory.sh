#!/usr/bin/env bash
# Resident memory of a pile of N balls (80 tets, global solver, poured into a box, as the pile
# benchmark's) run for a second by `toonfem run --no-render`, against the binary alone and a run of
# one step (the memory of the world as built, before contacts):
#   bench/pile_memory.sh [N=1000]      (after scripts/setup.sh; bench/run.sh runs it; docs/benchmarks.md has a run)
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-1000}
toonfem=build/release/apps/toonfem
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
python3 - "$n" "$dir/pile$n.json" <<'PY'
import json, math, sys
n, path = int(sys.argv[1]), sys.argv[2]
r = 0.15
per = max(2, math.ceil(math.sqrt(n / 4)))
spacing = 2.4 * r
half = 0.5 * per * spacing
bodies = []
for k in range(n):
    layer, i, j = k // (per * per), (k // per) % per, k % per
    bodies.append({"name": f"ball{k}", "primitive": {"shape": "sphere", "radius": r, "tets": 80},
                   "position": [-half + spacing * (i + 0.5), r + 0.05 + spacing * layer, -half + spacing * (j + 0.5)],
                   "material": {"young_modulus": 1e5, "poisson_ratio": 0.3, "density": 1000, "stiffness_damping": 0.01},
                   "solver": "global"})
obstacles = [{"name": "ground", "type": "plane"}]
for side in range(4):
    along_x, sign = side < 2, 1 if side % 2 else -1
    obstacles.append({"name": f"wall{side}", "type": "box",
                      "center": [sign * (half + 0.05), 20, 0] if along_x else [0, 20, sign * (half + 0.05)],
                      "size": [0.1, 40, 2 * half + 0.2] if along_x else [2 * half + 0.2, 40, 0.1]})
json.dump({"name": f"pile{n}", "duration": 1.0, "time_step": 1 / 60, "bodies": bodies, "obstacles": obstacles}, open(path, "w"))
PY
rss() { /usr/bin/time -v "$@" 2>&1 >/dev/null | grep 'Maximum resident' | grep -o '[0-9]*$'; }
base=$(rss $toonfem --version)
first=$(rss $toonfem run "$dir/pile$n.json" --no-render --duration 0.0166667 --out "$dir/out" -q)
run=$(rss $toonfem run "$dir/pile$n.json" --no-render --out "$dir/out" -q)
echo "pile of $n balls, 1 s: $((run / 1024)) MB resident ($run KB); the binary alone: $((base / 1024)) MB; the scene: $(((run - base) / n)) KB per ball" \
  "($(((first - base) / n)) KB per ball after the first step)"
if [ "$n" = 1000 ]; then
  if [ "$run" -le 65536 ]; then verdict=met; else verdict="NOT met"; fi
  echo "target (issue 10): a 1000-ball pile's run <= 64 MiB (65536 KB) resident: $verdict"
fi
