"""Run inside Blender: import a BVH with the importer's default settings, report bone ends per frame.

    blender -b --factory-startup --python tests/blender_bvh_joints.py -- poses.bvh out.json

Writes {"rest": {bone: [head, tail]}, "frames": [{bone: [head, tail]}, ...]} in Blender world
coordinates (Z up), plus the scene's frame range of the imported action.
"""

import json
import sys

import bpy


def _patch_importer_for_python_311() -> None:
    """Debian's Blender 3.4 importer opens files with mode 'rU', which Python 3.11 removed; read as 'r'.

    Only the file mode changes: the importer's own parser and defaults read the file.
    """
    import builtins

    from io_anim_bvh import import_bvh

    def open_r(file, mode="r", *args, **kwargs):
        return builtins.open(file, mode.replace("U", ""), *args, **kwargs)

    import_bvh.open = open_r


bvh_path, out_path = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
_patch_importer_for_python_311()
bpy.ops.import_anim.bvh(filepath=bvh_path)  # defaults: Y up, -Z forward, scale 1
arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
mw = arm.matrix_world
rest = {b.name: [list(mw @ b.head_local), list(mw @ b.tail_local)] for b in arm.data.bones}
start, end = (int(round(v)) for v in arm.animation_data.action.frame_range)
frames = []
for f in range(start, end + 1):
    bpy.context.scene.frame_set(f)
    frames.append({pb.name: [list(mw @ pb.head), list(mw @ pb.tail)] for pb in arm.pose.bones})
with open(out_path, "w") as fh:
    json.dump({"rest": rest, "frames": frames, "start": start, "end": end}, fh)
