"""Runs inside Blender (`blender -b --factory-startup --python check_import.py -- ARGS`): imports
a toonfem run with the add-on and writes what Blender shows at the last frame as JSON.
    --addon DIR      the folder holding toonfem_blender/
    --run DIR        the run (or its exports/ folder), or --scene FILE to run one with the add-on
    --method glb|mesh_cache
    --report FILE    JSON: fps, frame range, camera, and per object vertices (world, toonfem's
                     +Y-up coordinates), smooth shading, material colour
    --render FILE    optional: a PNG (Workbench) of --frame (default: the last frame)"""
import argparse
import json
import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
ap = argparse.ArgumentParser()
ap.add_argument("--addon", required=True)
ap.add_argument("--run")
ap.add_argument("--scene")
ap.add_argument("--method", default="glb")
ap.add_argument("--report", required=True)
ap.add_argument("--render")
ap.add_argument("--frame", type=int)
args = ap.parse_args(argv)

sys.path.insert(0, args.addon)
import toonfem_blender  # noqa: E402

bpy.ops.wm.read_factory_settings(use_empty=True)
toonfem_blender.register()
if args.scene:
    result = bpy.ops.toonfem.run_scene(filepath=args.scene, method=args.method)
else:
    result = bpy.ops.import_scene.toonfem(filepath=args.run, method=args.method)
assert result == {"FINISHED"}, result

scene = bpy.context.scene
scene.frame_set(scene.frame_end)
depsgraph = bpy.context.evaluated_depsgraph_get()
to_y_up = toonfem_blender.Y_UP_TO_Z_UP.inverted()
report = {"fps": scene.render.fps, "fps_base": scene.render.fps_base, "frame_start": scene.frame_start,
          "frame_end": scene.frame_end, "camera": scene.camera.name if scene.camera else None, "objects": {}}
for obj in scene.objects:
    if obj.type != "MESH":
        continue
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    m = to_y_up @ ev.matrix_world
    mat = obj.data.materials[0] if obj.data.materials else None
    color = None
    if mat and mat.use_nodes:
        bsdf = next((n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
        color = list(bsdf.inputs["Base Color"].default_value) if bsdf else None
    report["objects"][obj.name] = {
        "vertices": [list(m @ v.co) for v in mesh.vertices],
        "base_vertices": len(obj.data.vertices),
        "smooth": all(p.use_smooth for p in obj.data.polygons),
        "color": color,
        "modifiers": [md.type for md in obj.modifiers],
        "shape_keys": len(obj.data.shape_keys.key_blocks) if obj.data.shape_keys else 0,
    }
    ev.to_mesh_clear()
if args.render:
    if args.frame is not None:
        scene.frame_set(args.frame)
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.color_type = "OBJECT"
    scene.display.shading.light = "STUDIO"
    scene.render.resolution_percentage = 50
    if scene.world is None:
        scene.world = bpy.data.worlds.new("sky")
    scene.world.color = (0.45, 0.62, 0.85)
    scene.render.filepath = args.render
    bpy.ops.render.render(write_still=True)
with open(args.report, "w") as f:
    json.dump(report, f)
