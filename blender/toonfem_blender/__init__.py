# toonfem for Blender: import a toonfem run, or run a scene file through `toonfem run` and import
# what it wrote. Two ways in, both setting the scene's frame rate and frame range, smooth shading,
# the bodies' colours, the obstacles (moving ones keyframed) and the camera:
#   - "glb": the run's exports/<scene>.glb through Blender's glTF importer (bodies' frames are
#     shape keys), with the frame rate and range read from the file's extras;
#   - "mesh_cache": each body's <body>_rest.obj through Blender's OBJ importer with a Mesh Cache
#     modifier playing <body>.pc2, obstacles from exports/obstacles/, all from exports/toonfem.json.
# Debian's Blender 3.4 glTF importer uses numpy.bool, which numpy 1.24 removed (Blender 3.5 fixed
# it): the alias is restored before importing, only where it is missing.
# Coordinates: toonfem is +Y up, Blender +Z up; (x, y, z) in toonfem is (x, −z, y) in Blender.
bl_info = {
    "name": "toonfem",
    "author": "toonfem",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "File > Import > toonfem run (.glb / OBJ + PC2); File > Import > Run toonfem scene",
    "description": "Import cartoon-deformation runs of toonfem, or simulate a scene file and import it",
    "category": "Import-Export",
}

import json
import math
import os
import shutil
import struct
import subprocess
import tempfile

import bpy
from bpy.props import EnumProperty, FloatProperty, StringProperty
from bpy_extras.io_utils import ImportHelper
from mathutils import Matrix, Quaternion, Vector

# toonfem's +Y-up world into Blender's +Z-up one: a quarter turn about X.
Y_UP_TO_Z_UP = Matrix.Rotation(math.pi / 2, 4, "X")

METHODS = [
    ("glb", "glTF binary", "exports/<scene>.glb through Blender's glTF importer (shape keys)"),
    ("mesh_cache", "OBJ + PC2 (Mesh Cache)", "rest OBJ per body with a Mesh Cache modifier playing its PC2"),
]


def restore_numpy_bool():
    """Debian's Blender 3.4 glTF importer needs numpy.bool (removed in numpy 1.24)."""
    import numpy

    if "bool" not in numpy.__dict__:
        numpy.bool = bool


def find_exports(path):
    """The exports folder of a run from the run folder, its exports/ folder, a .glb or toonfem.json."""
    path = os.path.abspath(bpy.path.abspath(path))
    if os.path.isfile(path):
        path = os.path.dirname(path)
    for candidate in (path, os.path.join(path, "exports")):
        if os.path.isfile(os.path.join(candidate, "toonfem.json")):
            return candidate
    raise FileNotFoundError(f"no toonfem export (toonfem.json) in {path} or {os.path.join(path, 'exports')}")


def read_manifest(exports):
    with open(os.path.join(exports, "toonfem.json")) as f:
        return json.load(f)


def glb_extras(path):
    """scenes[0].extras.toonfem of a .glb, read from its JSON chunk."""
    with open(path, "rb") as f:
        magic, _version, _length, chunk_length, chunk_type = struct.unpack("<4sIIII", f.read(20))
        if magic != b"glTF" or chunk_type != 0x4E4F534A:
            raise ValueError(f"{path} is not a glTF binary")
        gltf = json.loads(f.read(chunk_length))
    return gltf["scenes"][gltf.get("scene", 0)].get("extras", {}).get("toonfem", {})


def set_timing(scene, fps, frame_start, frame_end):
    scene.render.fps = int(fps)
    scene.render.fps_base = 1.0
    scene.frame_start = int(frame_start)
    scene.frame_end = int(frame_end)
    scene.frame_set(int(frame_start))


def set_color(obj, rgba):
    """Base colour of the object's material (made if it has none) and its viewport colour."""
    if not obj.data.materials:
        obj.data.materials.append(bpy.data.materials.new(obj.name))
    for mat in obj.data.materials:
        mat.diffuse_color = rgba
        if mat.use_nodes:
            for node in mat.node_tree.nodes:
                if node.type == "BSDF_PRINCIPLED":
                    node.inputs["Base Color"].default_value = rgba
    obj.color = rgba


def shade_smooth(obj):
    obj.data.polygons.foreach_set("use_smooth", [True] * len(obj.data.polygons))
    obj.data.update()


def blender_pose(pose):
    """toonfem pose [px, py, pz, qw, qx, qy, qz] (+Y up) as a Blender world matrix (+Z up)."""
    px, py, pz, qw, qx, qy, qz = pose
    return Y_UP_TO_Z_UP @ Matrix.Translation(Vector((px, py, pz))) @ Quaternion((qw, qx, qy, qz)).to_matrix().to_4x4()


def add_camera(context, camera):
    """The scene camera: at `position` looking at `target` with a vertical field of view."""
    data = bpy.data.cameras.new("camera")
    data.sensor_fit = "VERTICAL"
    data.angle_y = math.radians(camera["fov_deg"])
    obj = bpy.data.objects.new("camera", data)
    context.scene.collection.objects.link(obj)
    eye = Y_UP_TO_Z_UP @ Vector(camera["position"])
    target = Y_UP_TO_Z_UP @ Vector(camera["target"])
    obj.location = eye
    obj.rotation_euler = (target - eye).to_track_quat("-Z", "Y").to_euler()
    return obj


def set_camera(context, camera_obj, aspect):
    scene = context.scene
    scene.camera = camera_obj
    scene.render.resolution_x = int(round(scene.render.resolution_y * aspect))


def import_obj(path):
    """One OBJ with its coordinates as written (toonfem's +Y up); returns the new object."""
    before = set(bpy.data.objects)
    if hasattr(bpy.ops.wm, "obj_import"):  # Blender ≥ 3.2's importer
        bpy.ops.wm.obj_import(filepath=path, forward_axis="Y", up_axis="Z")
    else:
        bpy.ops.import_scene.obj(filepath=path, axis_forward="Y", axis_up="Z", split_mode="OFF")
    new = [o for o in bpy.data.objects if o not in before]
    if len(new) != 1:
        raise RuntimeError(f"{path}: expected one object, the importer made {len(new)}")
    return new[0]


def import_mesh_cache(context, exports, manifest):
    objects = {}
    for body in manifest["bodies"]:
        if "pc2" not in body:
            raise FileNotFoundError(f"{exports}: the run has no PC2 export (run it with --export pc2)")
        obj = import_obj(os.path.join(exports, body["rest_obj"]))
        obj.name = body["name"]
        obj.matrix_world = Y_UP_TO_Z_UP
        if len(obj.data.vertices) != body["vertices"]:
            raise RuntimeError(f"{body['name']}: the OBJ importer kept {len(obj.data.vertices)} of {body['vertices']} vertices")
        cache = obj.modifiers.new("toonfem", "MESH_CACHE")
        cache.cache_format = "PC2"
        cache.filepath = os.path.join(exports, body["pc2"])
        cache.time_mode = "FRAME"
        cache.play_mode = "SCENE"
        cache.frame_start = manifest["frame_start"]  # PC2 sample k at scene frame frame_start + k
        cache.frame_scale = 1.0
        cache.interpolation = "NONE"
        shade_smooth(obj)
        set_color(obj, (*body["color"], 1.0))
        objects[body["name"]] = obj
    for ob in manifest["obstacles"]:
        if "obj" not in ob:
            continue
        obj = import_obj(os.path.join(exports, ob["obj"]))
        obj.name = ob["name"]
        set_color(obj, (*ob["color"], 1.0))
        shade_smooth(obj)  # boxes have 4 vertices per face: they stay flat
        obj.matrix_world = blender_pose(ob["poses"][0])
        if ob["moving"]:
            obj.rotation_mode = "QUATERNION"
            for k, pose in enumerate(ob["poses"]):
                obj.matrix_world = blender_pose(pose)
                frame = manifest["frame_start"] + k
                obj.keyframe_insert("location", frame=frame)
                obj.keyframe_insert("rotation_quaternion", frame=frame)
            for fcurve in obj.animation_data.action.fcurves:
                for key in fcurve.keyframe_points:
                    key.interpolation = "LINEAR"
        objects[ob["name"]] = obj
    set_camera(context, add_camera(context, manifest["camera"]), manifest["camera"]["aspect"])
    return objects


def import_glb(context, exports, manifest):
    path = os.path.join(exports, manifest["glb"]) if "glb" in manifest else None
    if not path or not os.path.isfile(path):
        raise FileNotFoundError(f"{exports}: the run has no glTF export (run it with --export gltf)")
    extras = glb_extras(path)
    # The importer keys time t at frame t · scene fps: the frame rate must be set first.
    set_timing(context.scene, extras["fps"], extras["frame_start"], extras["frame_end"])
    restore_numpy_bool()
    before = set(bpy.data.objects)
    bpy.ops.import_scene.gltf(filepath=path)
    new = {o.name: o for o in bpy.data.objects if o not in before}
    objects = {}
    for body in manifest["bodies"]:
        obj = new[body["name"]]
        shade_smooth(obj)
        set_color(obj, (*body["color"], 1.0))
        objects[body["name"]] = obj
    for ob in manifest["obstacles"]:
        objects[ob["name"]] = new[ob["name"]]
        new[ob["name"]].color = (*ob["color"], 1.0)
    cameras = [o for o in new.values() if o.type == "CAMERA"]
    if cameras:
        set_camera(context, cameras[0], manifest["camera"]["aspect"])
    return objects


def import_run(context, path, method="glb"):
    """Imports the toonfem run at path (run folder, exports folder, .glb or toonfem.json) and
    returns {name: object} for its bodies and obstacles."""
    exports = find_exports(path)
    manifest = read_manifest(exports)
    set_timing(context.scene, manifest["fps"], manifest["frame_start"], manifest["frame_end"])
    objects = (import_glb if method == "glb" else import_mesh_cache)(context, exports, manifest)
    set_timing(context.scene, manifest["fps"], manifest["frame_start"], manifest["frame_end"])
    return objects


def toonfem_executable(context):
    prefs = context.preferences.addons.get(__name__)
    configured = prefs.preferences.executable if prefs else ""
    for candidate in (configured, os.environ.get("TOONFEM_EXE", ""), shutil.which("toonfem") or ""):
        if candidate and os.path.isfile(bpy.path.abspath(candidate)):
            return bpy.path.abspath(candidate)
    raise FileNotFoundError("toonfem not found: set its path in the add-on's preferences, TOONFEM_EXE, or PATH")


def run_scene(context, scene_path, out_dir="", method="glb", duration=0.0):
    """`toonfem run SCENE --export gltf,pc2 --no-render` into out_dir (default: a new temporary
    folder), then import_run. Returns (objects, out_dir)."""
    out_dir = bpy.path.abspath(out_dir) if out_dir else tempfile.mkdtemp(prefix="toonfem_")
    cmd = [toonfem_executable(context), "run", bpy.path.abspath(scene_path), "--out", out_dir, "-q", "--no-render",
           "--export", "gltf,pc2"]
    if duration > 0:
        cmd += ["--duration", repr(duration)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"toonfem run failed ({r.returncode}): {r.stderr.strip() or r.stdout.strip()}")
    return import_run(context, out_dir, method), out_dir


class IMPORT_SCENE_OT_toonfem(bpy.types.Operator, ImportHelper):
    """Import a toonfem run: bodies, obstacles, camera, frame rate and range"""

    bl_idname = "import_scene.toonfem"
    bl_label = "Import toonfem run"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(default="*.glb;*.json", options={"HIDDEN"})
    method: EnumProperty(name="Method", items=METHODS, default="glb")

    def execute(self, context):
        try:
            objects = import_run(context, self.filepath, self.method)
        except (OSError, RuntimeError, ValueError, KeyError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"toonfem: imported {len(objects)} objects")
        return {"FINISHED"}


class TOONFEM_OT_run_scene(bpy.types.Operator, ImportHelper):
    """Simulate a toonfem scene file with `toonfem run` and import the result"""

    bl_idname = "toonfem.run_scene"
    bl_label = "Run toonfem scene"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})
    method: EnumProperty(name="Method", items=METHODS, default="glb")
    out_dir: StringProperty(name="Output folder", subtype="DIR_PATH", default="",
                            description="Where toonfem writes the run (empty: a new temporary folder)")
    duration: FloatProperty(name="Duration", default=0.0, min=0.0, unit="TIME_ABSOLUTE",
                            description="Simulated seconds (0: the scene's duration)")

    def execute(self, context):
        try:
            objects, out_dir = run_scene(context, self.filepath, self.out_dir, self.method, self.duration)
        except (OSError, RuntimeError, ValueError, KeyError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"toonfem: ran into {out_dir}, imported {len(objects)} objects")
        return {"FINISHED"}


class ToonfemPreferences(bpy.types.AddonPreferences):
    bl_idname = __name__
    executable: StringProperty(name="toonfem executable", subtype="FILE_PATH", default="",
                               description="The toonfem command line (empty: TOONFEM_EXE or PATH)")

    def draw(self, context):
        self.layout.prop(self, "executable")


def menu_import(self, context):
    self.layout.operator(IMPORT_SCENE_OT_toonfem.bl_idname, text="toonfem run (.glb / OBJ + PC2)")
    self.layout.operator(TOONFEM_OT_run_scene.bl_idname, text="Run toonfem scene (.json)")


CLASSES = (ToonfemPreferences, IMPORT_SCENE_OT_toonfem, TOONFEM_OT_run_scene)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
