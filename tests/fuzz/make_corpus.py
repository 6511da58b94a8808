#!/usr/bin/env python3
"""Writes the fuzz target's seed corpus and the hostile files of issue 22 (the reliability pass's
crashes, hangs and silent wrong results) into OUT_DIR, with expected.json: for each file what the
loader must answer (a substring of its LoadError, or "" where the file loads) and, for those that
load, what `crowdskin bake` must answer (exit code and a substring of its message).

    tests/fuzz/make_corpus.py OUT_DIR

The regression test (tests/fuzz/regressions_test.cpp) runs it and checks every answer; scripts/fuzz.sh
starts the fuzzer from these files and the project's generated assets."""
import base64
import json
import os
import struct
import sys

# One triangle at the origin: 3 float32 VEC3 positions.
TRIANGLE = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
# Its influences: joint 0 (uint16 VEC4) with weight 1 (float32 VEC4), per vertex.
WEIGHTS = struct.pack("<12H", *([0] * 12)) + struct.pack("<12f", *([1, 0, 0, 0] * 3))
IDENTITY = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]


def uri(data):
    return "data:application/octet-stream;base64," + base64.b64encode(data).decode()


def document(nodes, scene_nodes, skins=None, extras=0, positions=TRIANGLE, animations=None, inverse_binds=None):
    """A glTF document: `nodes`, the scene's roots, optional skins, one triangle as mesh 0 and, with
    influences, as mesh 1 (buffer 2 holds inverse bind matrices where given)."""
    buffers = [{"byteLength": len(positions), "uri": uri(positions)}, {"byteLength": len(WEIGHTS), "uri": uri(WEIGHTS)}]
    views = [{"buffer": 0, "byteLength": len(positions)}, {"buffer": 1, "byteLength": 24}, {"buffer": 1, "byteOffset": 24, "byteLength": 48}]
    xs = struct.unpack("<9f", positions)
    accessors = [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                  "min": [min(xs[0::3]), min(xs[1::3]), min(xs[2::3])], "max": [max(xs[0::3]), max(xs[1::3]), max(xs[2::3])]},
                 {"bufferView": 1, "componentType": 5123, "count": 3, "type": "VEC4"},
                 {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC4"}]
    doc = {"asset": {"version": "2.0", "extras": extras},
           "buffers": buffers, "bufferViews": views, "accessors": accessors,
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]},
                      {"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2}}]}],
           "nodes": nodes, "scenes": [{"nodes": scene_nodes}], "scene": 0}
    if skins is not None:
        doc["skins"] = skins
    if animations is not None:
        doc["animations"] = animations
    return doc


def chain(n, first_child_offset=0):
    """n nodes, each the child of the one before; the last holds the mesh."""
    return [{"children": [i + 1 + first_child_offset]} if i + 1 < n else {"mesh": 0} for i in range(n)]


def skinned(translation=(0, 0, 0), positions=TRIANGLE):
    """A one-joint skinned triangle whose joint stands at `translation`."""
    return document([{"name": "root", "translation": list(translation), "children": [1]}, {"name": "joint"},
                     {"mesh": 1, "skin": 0}], [0, 2], skins=[{"joints": [1]}], positions=positions)


def glb(doc):
    """The document as a binary glTF: its JSON chunk (the buffers stay data URIs)."""
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    return struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text)) + struct.pack("<I4s", len(text), b"JSON") + text


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    expected = {}

    def write(name, doc, load="", bake=None, raw=None):
        path = os.path.join(out, name)
        if raw is not None:
            data = raw
        elif name.endswith(".glb"):
            data = glb(doc)
        else:
            data = json.dumps(doc, separators=(",", ":")).encode()
        with open(path, "wb") as f:
            f.write(data)
        expected[name] = {"load": load}
        if bake:
            expected[name]["bake"] = bake

    # Seeds that load: the fuzzer mutates from these.
    write("triangle.gltf", document([{"mesh": 0}], [0]))
    write("triangle.glb", document([{"mesh": 0}], [0]))
    write("skinned.gltf", skinned())
    write("skinned.glb", skinned())
    write("animated.gltf", document([{"name": "joint", "children": [1]}, {"mesh": 1, "skin": 0}], [0], skins=[{"joints": [0]}]))

    # The reliability pass's crashes and hangs: each a named error, in bounded time.
    write("deep_skeleton_20000.gltf", document(chain(20000), [0]), load="levels deep in the node hierarchy, more than the limit of 1024")
    nested = "[" * 20000 + "]" * 20000
    text = json.dumps(document([{"mesh": 0}], [0], extras="@@")).replace('"@@"', nested).encode()
    write("nested_json_20000.gltf", None, load="the JSON nests arrays and objects more than 64 deep", raw=text)
    write("nested_json_20000.glb", None, load="the JSON nests arrays and objects more than 64 deep",
          raw=struct.pack("<4sII", b"glTF", 2, 20 + len(text) + (-len(text) % 4)) + struct.pack("<I4s", len(text) + (-len(text) % 4), b"JSON")
          + text + b" " * (-len(text) % 4))
    write("unreferenced_chain_100000.gltf", document([{"mesh": 0}] + chain(100000, 1)[:-1] + [{}], [0]),
          load="levels deep in the node hierarchy, more than the limit of 1024")
    write("cycle.gltf", document([{"children": [1]}, {"children": [0]}, {"mesh": 0}], [2]), load="is part of a cycle in the node hierarchy")

    # Silent wrong results, now refused: more joints than 16-bit ids hold...
    joints = 40000
    nodes = [{"mesh": 1, "skin": 0}, {"mesh": 1, "skin": 1}] + [{} for _ in range(2 * joints)]
    write("two_skins_of_40000.gltf", document(nodes, list(range(2 * joints + 2)),
                                              skins=[{"joints": list(range(2, 2 + joints))}, {"joints": list(range(2 + joints, 2 + 2 * joints))}]),
          load="the model's skins and rigid attachments together may have at most 65535 (joint ids are 16-bit)")
    # ...finite transforms that overflow float in the kernels (the Service refuses the pose)...
    write("translation_3e38.gltf", skinned(translation=(3e38, 0, 0)), bake={"code": 2, "message": "would carry vertex "})
    # ...and a vertex so far out that a grid of instances would overflow.
    far = struct.pack("<9f", 3e38, 0, 0, 1, 0, 0, 0, 1, 0)
    write("vertex_3e38.gltf", skinned(positions=far), bake={"code": 2, "message": "would carry vertex "})

    # The fuzzer's finding: a small glb whose JSON chunk header claims ~3 GB (the loader allocated it
    # before checking it against the file).
    small = glb(document([{"mesh": 0}], [0]))
    write("json_chunk_3GB.glb", None, load="its JSON chunk claims 3036676968 bytes, but the file has",
          raw=small[:12] + struct.pack("<I", 0xB5000368) + small[16:])

    # The bake's image path (issue 13): a textured triangle whose PNG lives in a buffer view, the seed
    # the fuzzer mutates towards load_look; and views that run past their buffer (the bake copied heap
    # bytes into its textures, or crashed), now refused before a byte is handed on.
    png = b"\x89PNG\r\n\x1a\n" + bytes(range(64))
    textured = document([{"mesh": 0}], [0])
    textured["buffers"].append({"byteLength": len(png), "uri": uri(png)})
    textured["bufferViews"].append({"buffer": 2, "byteLength": len(png)})
    textured["images"] = [{"bufferView": 3, "mimeType": "image/png"}]
    textured["textures"] = [{"source": 0}]
    textured["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}, "emissiveTexture": {"index": 0}}]
    textured["meshes"][0]["primitives"][0]["material"] = 0
    write("textured.gltf", textured)
    write("textured.glb", textured)
    past = json.loads(json.dumps(textured))
    past["bufferViews"][3]["byteLength"] = 60000
    write("image_view_past_buffer.gltf", past, load="(offset 0, length 60000) runs past the end of buffer 2 (72 bytes) [BUFFER_VIEW_TOO_LONG]")
    far = json.loads(json.dumps(textured))
    far["bufferViews"][3]["byteOffset"] = 1 << 34
    write("image_view_offset_2e34.glb", far, load="(offset 17179869184, length 72) runs past the end of buffer 2")

    # Placement seeds for the placement parser (not models: expected.json does not list them).
    with open(os.path.join(out, "placement.csv"), "w") as f:
        f.write("x,y,z,heading,scale,clip,time_offset,speed\n0,0,0,90,1,0,0.5,1\n1,0,2,,1.5,,,2\n")
    with open(os.path.join(out, "placement_matrix.csv"), "w") as f:
        f.write(",".join(f"m{k}" for k in range(16)) + "\n" + ",".join(str(v) for v in IDENTITY) + "\n")
    with open(os.path.join(out, "placement.json"), "w") as f:
        json.dump({"instances": [{"position": [1, 0, 2], "heading": 45, "scale": [1, 2, 1], "clip": 0, "time_offset": 0.1, "speed": 1},
                                 {"transform": IDENTITY}]}, f)

    with open(os.path.join(out, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1)


if __name__ == "__main__":
    main()
