#!/usr/bin/env python3
"""Re-opens a `crowdskin bake --format usd` stage with Pixar's library and compares it with a raw
bake of the same crowd: check_usd.py USD_DIR RAW_DIR. Prints what it checked; exit 0 when every check
holds, 1 naming the first that does not, 77 when usd-core is not installed."""
import json
import os
import sys

try:
    import numpy as np
    from pxr import Usd, UsdGeom, UsdShade
except ImportError as e:
    print(f"SKIPPED: {e} (python3 -m pip install usd-core numpy)")
    sys.exit(77)


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def main(usd_dir, raw_dir):
    m = json.load(open(os.path.join(usd_dir, "manifest.json")))
    raw = json.load(open(os.path.join(raw_dir, "manifest.json")))
    stage = Usd.Stage.Open(os.path.join(usd_dir, "crowd.usda"))
    if stage is None:
        fail("crowd.usda does not open")
    # USD's own validators (UsdValidation: schema, shader, material-binding and stage-metadata rules).
    try:
        from pxr import UsdValidation
        reg = UsdValidation.ValidationRegistry()
        ctx = UsdValidation.ValidationContext(reg.GetOrLoadAllValidators())
        problems = [e for e in ctx.Validate(stage) if e.GetType() == UsdValidation.ValidationErrorType.Error]
        if problems:
            fail("USD's validators: " + "; ".join(e.GetMessage() for e in problems[:5]))
        validated = "USD's validators pass"
    except ImportError:
        validated = "(this usd-core has no UsdValidation)"
    fb, fe = m["frame_range"]
    if stage.GetTimeCodesPerSecond() != m["fps"] or stage.GetFramesPerSecond() != m["fps"]:
        fail(f"timeCodesPerSecond {stage.GetTimeCodesPerSecond()} != fps {m['fps']}")
    if stage.GetStartTimeCode() != fb or stage.GetEndTimeCode() != fe - 1:
        fail(f"time range {stage.GetStartTimeCode()}..{stage.GetEndTimeCode()} != {fb}..{fe - 1}")
    n_inst, nv, s = len(raw["instances"]), raw["vertex_count"], raw["vertex_bytes"] // 4
    topo = m["topology"]
    tb = np.fromfile(os.path.join(usd_dir, topo["file"]), dtype=np.uint8)
    idx = tb[: 4 * topo["indices"]["count"]].view("<u4")
    uvs = tb[topo["uvs"]["offset"] :].view("<f4").reshape(-1, 2) if topo["uvs"] else None
    meshes = [UsdGeom.Mesh(stage.GetPrimAtPath(f"/Crowd/instance_{i:05d}")) for i in range(n_inst)]
    for i, mesh in enumerate(meshes):
        if not mesh:
            fail(f"instance {i} is not a UsdGeomMesh")
        if list(mesh.GetFaceVertexIndicesAttr().Get()) != idx.tolist():
            fail(f"instance {i}: faceVertexIndices differ from the topology")
        if uvs is not None:
            st = np.array(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st").Get())
            if not np.array_equal(st[:, 0], uvs[:, 0]) or np.abs(st[:, 1] - (1 - uvs[:, 1])).max() > 1e-6:
                fail(f"instance {i}: primvars:st differ from the source UVs (v flipped)")
        if m["materials"]:
            mat, _ = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()
            if not mat:
                fail(f"instance {i}: no material bound")
            tex = stage.GetPrimAtPath(str(mat.GetPath()) + "/BaseColor")
            if m["materials"][0]["base_color_texture"]:
                f = tex.GetAttribute("inputs:file").Get()
                if not f or not os.path.isfile(f.resolvedPath):
                    fail(f"instance {i}: the base colour texture {f} does not resolve to a file")
    worst_p = worst_n = 0.0
    for fr in raw["frames"]:
        a = np.fromfile(os.path.join(raw_dir, fr["file"]), dtype="<f4").reshape(n_inst, nv, s)
        t = fr["index"]
        for i, mesh in enumerate(meshes):
            p = np.array(mesh.GetPointsAttr().Get(t))
            n = np.array(mesh.GetNormalsAttr().Get(t))
            if p.shape != (nv, 3):
                fail(f"frame {t} instance {i}: points {p.shape}, want {(nv, 3)}")
            worst_p = max(worst_p, float(np.abs(p - a[i, :, 0:3]).max()))
            worst_n = max(worst_n, float(np.abs(n - a[i, :, 3:6]).max()))
            ext = np.array(mesh.GetExtentAttr().Get(t))
            if np.abs(ext.reshape(6) - np.array(fr["bounds"][i])).max() > 1e-6:
                fail(f"frame {t} instance {i}: extent {ext.tolist()} != the manifest's bounds {fr['bounds'][i]}")
    if worst_p != 0 or worst_n != 0:
        fail(f"USD samples differ from the raw bake: positions by {worst_p}, normals by {worst_n}")
    print(f"OK: {n_inst} instances x {len(raw['frames'])} frames equal the raw bake exactly; time range, topology, UVs, materials checked; {validated}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
