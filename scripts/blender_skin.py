#!/usr/bin/env python3
"""Blender's own armature deform of a glTF model, as an outside reference for crowdskin (issue 14).

Run with a Python that has Blender's module (`pip install bpy==5.0.1` into a venv; nothing from
Debian is needed):

    python blender_skin.py MODEL.glb OUT.bin CLIP TIME [TIME ...]

Imports MODEL with Blender's glTF importer (bpy.ops.import_scene.gltf), plays animation number CLIP
(the importer's action of that name, or Anim_CLIP for an unnamed one) on every armature, and for each TIME (seconds; the importer keys frame = time * fps) reads the
evaluated mesh of every object with an Armature modifier twice: Preserve Volume off (Blender's LBS)
and on (Blender's DQS). Positions are in the world, converted back to glTF's Y-up axes
(x, y, z)_gltf = (x, z, -y)_blender. OUT, little-endian:

    uint32 vertices, uint32 times
    float64 rest_data[vertices][3]    the mesh data's positions, glTF axes (to match vertices by)
    float64 rest_world[vertices][3]   the same through each object's world matrix
    float64 rest_pose[vertices][3]    the evaluated mesh at the armatures' rest pose, world, glTF axes
    per time: float64 lbs[vertices][3], float64 dqs[vertices][3]

Exit 2 with a message for a model Blender cannot import or that has no skinned mesh.
"""
import json
import struct
import sys


def animation_names(path):
    """The animations' names from the file's JSON (a .glb's first chunk, or a .gltf)."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] == b"glTF":
        length = struct.unpack_from("<I", data, 12)[0]
        data = data[20:20 + length]
    return [a.get("name", "") for a in json.loads(data).get("animations", [])]


def to_gltf(v):
    return (v[0], v[2], -v[1])


def main(argv):
    if len(argv) < 5:
        sys.stderr.write(__doc__)
        return 2
    model, out, clip_index, times = argv[1], argv[2], int(argv[3]), [float(t) for t in argv[4:]]
    import bpy  # noqa: E402 (a clear error above when the module is missing is the caller's)

    bpy.ops.wm.read_factory_settings(use_empty=True)
    try:
        bpy.ops.import_scene.gltf(filepath=model)
        names = animation_names(model)
    except (RuntimeError, OSError, ValueError, struct.error) as e:
        sys.stderr.write(f"{model}: not a glTF file Blender can import: {e}\n")
        return 2
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    clip = names[clip_index] if clip_index < len(names) and names[clip_index] else f"Anim_{clip_index}"
    action = bpy.data.actions.get(clip)
    if action is None:
        sys.stderr.write(f"{model}: no animation '{clip}' (Blender has {', '.join(a.name for a in bpy.data.actions) or 'none'})\n")
        return 2
    for o in bpy.data.objects:
        if o.type == 'ARMATURE':
            if o.animation_data is None:
                o.animation_data_create()
            o.animation_data.action = action
            if hasattr(o.animation_data, "action_slot") and len(action.slots):  # Blender 4.4+: slotted actions
                o.animation_data.action_slot = action.slots[0]
    skinned = [o for o in bpy.data.objects if o.type == 'MESH' and any(m.type == 'ARMATURE' for m in o.modifiers)]
    if not skinned:
        sys.stderr.write(f"{model}: Blender imported no mesh with an Armature modifier\n")
        return 2

    def evaluated(preserve):
        for o in skinned:
            for m in o.modifiers:
                if m.type == 'ARMATURE':
                    m.use_deform_preserve_volume = preserve
        depsgraph = bpy.context.evaluated_depsgraph_get()
        depsgraph.update()
        pts = []
        for o in skinned:
            e = o.evaluated_get(depsgraph)
            mesh = e.to_mesh()
            if len(mesh.vertices) != len(o.data.vertices):
                raise SystemExit(f"{model}: the evaluated mesh of '{o.name}' has another vertex count")
            w = e.matrix_world
            pts.extend(to_gltf(w @ v.co) for v in mesh.vertices)
            e.to_mesh_clear()
        return pts

    # The rest positions to match vertices by, three ways: the mesh data (the importer keeps POSITION
    # there for most files) and the data through the object's world matrix (where the importer moved
    # a scale into the object, as for an armature at x100 with compensating inverse binds), and the
    # evaluated mesh at the armatures' rest pose (where the importer moved the bind into the bones).
    rest_data = [to_gltf(v.co) for o in skinned for v in o.data.vertices]
    rest_world = [to_gltf(o.matrix_world @ v.co) for o in skinned for v in o.data.vertices]
    armatures = [o for o in bpy.data.objects if o.type == 'ARMATURE']
    for a in armatures:
        a.data.pose_position = 'REST'
    rest_pose = evaluated(False)  # and the mesh at the armatures' rest pose, in the world
    for a in armatures:
        a.data.pose_position = 'POSE'
    with open(out, "wb") as f:
        f.write(struct.pack("<II", len(rest_data), len(times)))
        for p in rest_data + rest_world + rest_pose:
            f.write(struct.pack("<3d", *p))
        for t in times:
            frame = t * fps
            whole = int(frame // 1)
            scene.frame_set(whole, subframe=frame - whole)
            for preserve in (False, True):
                for p in evaluated(preserve):
                    f.write(struct.pack("<3d", *p))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
