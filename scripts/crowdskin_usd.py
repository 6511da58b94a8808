#!/usr/bin/env python3
"""USD point caches of a crowdskin bake, written with Pixar's own library (usd-core).

`crowdskin bake --format usd` runs this on the manifest it wrote; `crowdskin bake --merge` runs it
with --root on the merged manifest. By hand:

    crowdskin_usd.py --manifest DIR/manifest.json --root

What it writes (docs/BAKE.md):
  DIR/usd/points_<first>_<last>.usdc  value-clip layers, each a run of the manifest's frames (at most
                                      about 256 MB of samples): per instance the time-sampled
                                      `points`, `normals` and `extent` of /Crowd/instance_NNNNN
  DIR/usd/<manifest>.layers.json      which layers cover which frames (a rerun skips them)
  DIR/usd/clip_manifest.usda          the attributes the clips provide (USD value clips)
  DIR/crowd.usda                      the root layer (--root): the stage's timeCodesPerSecond,
                                      framesPerSecond, start and end time; /Crowd composes the clip
                                      layers; each instance a UsdGeomMesh with the topology, the UVs
                                      (primvars:st) and the material binding, written once; the
                                      materials as UsdPreviewSurface with the source's textures.
Exit status: 0 done, 2 bad manifest or frames, 3 a file could not be written, 4 no usd-core.
"""
import argparse
import json
import os
import sys
import time

try:
    import numpy as np
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt
except ImportError as e:  # the bake turns this into a message naming the package
    print(f"crowdskin_usd: {e}: install Pixar's USD for Python: python3 -m pip install usd-core numpy", file=sys.stderr)
    sys.exit(4)

LAYER_BYTES = 256 << 20
CROWD = "/Crowd"


class Bad(Exception):
    pass


def member(d, rel, what):
    """The path of a file that the manifest or a layer listing names: a plain relative name that stays
    inside the bake's directory d after every symlink is followed (SECURITY.md), else Bad."""
    root = os.path.realpath(d)
    if not isinstance(rel, str) or not rel or os.path.isabs(rel) or "\\" in rel or ".." in rel.split("/"):
        raise Bad(f"{what} {rel!r} is not a file name inside the bake's directory")
    path = os.path.realpath(os.path.join(root, rel))
    if os.path.commonpath([path, root]) != root:
        raise Bad(f"{what} {rel!r} resolves to {path}, outside the bake's directory {root}")
    return path


def disk_full(d):
    """Whether the file system of d has no room left (USD's own errors do not carry errno)."""
    try:
        st = os.statvfs(d)
        return st.f_bavail * st.f_frsize < (1 << 20)
    except OSError:
        return False


def instance_path(i):
    return f"{CROWD}/instance_{i:05d}"


def atomic_json(path, obj):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def frame_array(d, m, fr):
    """A raw frame as (instances, vertices, floats per vertex) float32."""
    if m["vertex_format"] != "f32":
        raise Bad(f"{fr['file']}: vertex format {m['vertex_format']}; USD export needs f32")
    n_inst, nv, s = len(m["instances"]), m["vertex_count"], m["vertex_bytes"] // 4
    a = np.fromfile(member(d, fr["file"], f"frame {fr.get('index')}"), dtype="<f4")
    if a.size != n_inst * nv * s:
        raise Bad(f"{fr['file']}: {a.size * 4} bytes, the manifest says {n_inst * nv * s * 4}")
    return a.reshape(n_inst, nv, s)


def write_layer(d, m, frames, path, progress):
    """One clip layer holding the samples of `frames` (manifest frame entries)."""
    n_inst = len(m["instances"])
    tmp = path[: -len(".usdc")] + ".tmp.usdc"
    if os.path.exists(tmp):
        os.remove(tmp)
    layer = Sdf.Layer.CreateNew(tmp)
    attrs = []
    crowd = Sdf.CreatePrimInLayer(layer, CROWD)
    crowd.specifier = Sdf.SpecifierDef
    for i in range(n_inst):
        prim = Sdf.CreatePrimInLayer(layer, instance_path(i))
        prim.specifier = Sdf.SpecifierDef
        prim.typeName = "Mesh"
        p = Sdf.AttributeSpec(prim, "points", Sdf.ValueTypeNames.Point3fArray)
        n = Sdf.AttributeSpec(prim, "normals", Sdf.ValueTypeNames.Normal3fArray)
        e = Sdf.AttributeSpec(prim, "extent", Sdf.ValueTypeNames.Float3Array)
        attrs.append((p.path, n.path, e.path))
    for fr in frames:
        a = frame_array(d, m, fr)
        t = float(fr["index"])
        for i, (pp, np_, ep) in enumerate(attrs):
            layer.SetTimeSample(pp, t, Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(a[i, :, 0:3])))
            layer.SetTimeSample(np_, t, Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(a[i, :, 3:6])))
            b = fr["bounds"][i]
            layer.SetTimeSample(ep, t, Vt.Vec3fArray([Gf.Vec3f(*b[0:3]), Gf.Vec3f(*b[3:6])]))
        progress.step()
    if not layer.Save():
        raise OSError(f"{path}: USD could not save the layer")
    os.replace(tmp, path)


class Progress:
    def __init__(self, mode, total):
        self.mode, self.total, self.done = mode, total, 0
        self.start = self.last = time.monotonic()

    def step(self):
        self.done += 1
        now = time.monotonic()
        rate = self.done / max(now - self.start, 1e-9)
        msg = f"usd: {self.done}/{self.total} frames, {rate:.2f} frames/s, ETA {(self.total - self.done) / rate:.1f} s"
        if self.mode == "bar":
            print("\r" + msg + "   ", end="", file=sys.stderr, flush=True)
        elif self.mode == "lines" and (now - self.last >= 5 or self.done == self.total):
            self.last = now
            print(msg, file=sys.stderr, flush=True)

    def finish(self):
        if self.mode == "bar" and self.total:
            print(file=sys.stderr)


def ensure_layers(d, m, manifest_path, progress_mode):
    """Clip layers for every frame of the manifest not yet in one; returns {frame: layer file}."""
    usd_dir = os.path.join(d, "usd")
    os.makedirs(usd_dir, exist_ok=True)
    covered = {}
    for name in sorted(os.listdir(usd_dir)):
        if name.endswith(".layers.json"):
            with open(os.path.join(usd_dir, name)) as f:
                for entry in json.load(f):
                    if os.path.isfile(member(d, entry["file"], f"usd/{name}: layer")):
                        for fi in entry["frames"]:
                            covered[fi] = entry["file"]
    frames = sorted(m["frames"], key=lambda fr: fr["index"])
    todo = [fr for fr in frames if fr["index"] not in covered]
    listing_path = os.path.join(usd_dir, os.path.basename(manifest_path)[: -len(".json")] + ".layers.json")
    listing = []
    if os.path.isfile(listing_path):
        with open(listing_path) as f:
            listing = [e for e in json.load(f) if os.path.isfile(member(d, e["file"], f"{listing_path}: layer"))]
    frame_bytes = len(m["instances"]) * m["vertex_count"] * 28  # points, normals as Vec3f + extents
    per_layer = max(1, LAYER_BYTES // max(frame_bytes, 1))
    progress = Progress(progress_mode, len(todo))
    for k in range(0, len(todo), per_layer):
        chunk = todo[k : k + per_layer]
        rel = f"usd/points_{chunk[0]['index']:06d}_{chunk[-1]['index']:06d}.usdc"
        write_layer(d, m, chunk, os.path.join(d, rel), progress)
        listing.append({"file": rel, "frames": [fr["index"] for fr in chunk]})
        atomic_json(listing_path, listing)
        for fr in chunk:
            covered[fr["index"]] = rel
    progress.finish()
    return covered


def define_materials(stage, d, m):
    looks = []
    if not m.get("materials"):
        return looks
    UsdGeom.Scope.Define(stage, f"{CROWD}/Looks")
    for k, mat in enumerate(m["materials"]):
        name = "".join(ch if ch.isalnum() else "_" for ch in mat["name"]) or f"material_{k}"
        path = f"{CROWD}/Looks/m{k}_{name}"
        material = UsdShade.Material.Define(stage, path)
        shader = UsdShade.Shader.Define(stage, path + "/Surface")
        shader.CreateIdAttr("UsdPreviewSurface")
        bc = mat["base_color"]
        shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(float(mat["metallic"]))
        shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(mat["roughness"]))
        shader.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*mat["emissive"]))
        if mat["alpha_mode"] != "OPAQUE" or bc[3] < 1:
            shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(float(bc[3]))
        if mat["alpha_mode"] == "MASK":
            shader.CreateInput("opacityThreshold", Sdf.ValueTypeNames.Float).Set(float(mat["alpha_cutoff"]))
        diffuse = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
        if mat.get("base_color_texture"):
            reader = UsdShade.Shader.Define(stage, path + "/st")
            reader.CreateIdAttr("UsdPrimvarReader_float2")
            reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
            tex = UsdShade.Shader.Define(stage, path + "/BaseColor")
            tex.CreateIdAttr("UsdUVTexture")
            member(d, mat["base_color_texture"], f"material {k}'s base_color_texture")
            tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath("./" + mat["base_color_texture"]))
            tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
            tex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(*bc))
            tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
            tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
            diffuse.ConnectToSource(tex.ConnectableAPI(), "rgb")
        else:
            diffuse.Set(Gf.Vec3f(*bc[0:3]))
        material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        looks.append(material)
    return looks


def write_root(d, m, covered):
    fb, fe = m["frame_range"]
    frames = sorted(fr["index"] for fr in m["frames"])
    missing = [f for f in range(fb, fe) if f not in covered]
    if missing:
        raise Bad(f"frames {missing[:5]}{'...' if len(missing) > 5 else ''} are in no USD layer (the bake is incomplete: merge its shards first)")
    layers = sorted(set(covered[f] for f in frames))
    index = {name: k for k, name in enumerate(layers)}
    manifest_rel = "usd/clip_manifest.usda"
    clip_manifest = Usd.ClipsAPI.GenerateClipManifestFromLayers([Sdf.Layer.FindOrOpen(os.path.join(d, l)) for l in layers], Sdf.Path(CROWD))
    clip_manifest.Export(os.path.join(d, manifest_rel))

    root_path = os.path.join(d, "crowd.usda")
    tmp = os.path.join(d, "crowd.tmp.usda")
    if os.path.exists(tmp):
        os.remove(tmp)
    stage = Usd.Stage.CreateNew(tmp)
    stage.SetTimeCodesPerSecond(m["fps"])
    stage.SetFramesPerSecond(m["fps"])
    stage.SetStartTimeCode(fb)
    stage.SetEndTimeCode(fe - 1)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    crowd = UsdGeom.Xform.Define(stage, CROWD)
    stage.SetDefaultPrim(crowd.GetPrim())
    stage.GetRootLayer().customLayerData = {"crowdskin": {"model": m["model"], "model_sha256": m["model_sha256"], "method": m["method"]}}
    clips = Usd.ClipsAPI(crowd.GetPrim())
    clips.SetClipAssetPaths(Sdf.AssetPathArray([Sdf.AssetPath("./" + l) for l in layers]))
    clips.SetClipPrimPath(CROWD)
    clips.SetClipActive(Vt.Vec2dArray([Gf.Vec2d(f, index[covered[f]]) for f in frames]))
    clips.SetClipTimes(Vt.Vec2dArray([Gf.Vec2d(f, f) for f in frames]))
    clips.SetClipManifestAssetPath(Sdf.AssetPath("./" + manifest_rel))

    topo = m["topology"]
    raw = np.fromfile(member(d, topo["file"], "topology"), dtype=np.uint8)
    idx = raw[topo["indices"]["offset"] : topo["indices"]["offset"] + 4 * topo["indices"]["count"]].view("<u4")
    uv = None
    if topo.get("uvs"):
        u = topo["uvs"]
        uv = raw[u["offset"] : u["offset"] + 8 * u["count"]].view("<f4").reshape(-1, 2).copy()
        uv[:, 1] = 1.0 - uv[:, 1]  # glTF's v runs down the image, USD's st up
    looks = define_materials(stage, d, m)
    counts = Vt.IntArray(len(idx) // 3, 3)
    indices = Vt.IntArray.FromNumpy(idx.astype(np.int32))
    st = Vt.Vec2fArray.FromNumpy(uv) if uv is not None else None
    parts = m["parts"]
    for i in range(len(m["instances"])):
        mesh = UsdGeom.Mesh.Define(stage, instance_path(i))
        mesh.CreateFaceVertexCountsAttr(counts)
        mesh.CreateFaceVertexIndicesAttr(indices)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        mesh.CreateDoubleSidedAttr(any(mt["double_sided"] for mt in m.get("materials", [])))
        if st is not None:
            UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(st)
        bound = [p for p in parts if p.get("material") is not None and p["material"] < len(looks)]
        if len(bound) == len(parts) and len({p["material"] for p in parts}) == 1:
            UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(looks[parts[0]["material"]])
        else:
            for k, p in enumerate(bound):
                faces = Vt.IntArray(list(range(p["index_offset"] // 3, (p["index_offset"] + p["index_count"]) // 3)))
                sub = UsdGeom.Subset.CreateUniqueGeomSubset(mesh, f"part_{k}", UsdGeom.Tokens.face, faces, UsdShade.Tokens.materialBind)
                UsdShade.MaterialBindingAPI.Apply(sub.GetPrim()).Bind(looks[p["material"]])
    if not stage.GetRootLayer().Save():
        raise OSError(f"{root_path}: USD could not save the root layer")
    os.replace(tmp, root_path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--manifest", required=True)
    ap.add_argument("--root", action="store_true", help="also write DIR/crowd.usda over every layer")
    ap.add_argument("--progress", choices=["bar", "lines", "off"], default="lines")
    a = ap.parse_args()
    try:
        with open(a.manifest) as f:
            m = json.load(f)
        d = os.path.dirname(os.path.abspath(a.manifest))
        covered = ensure_layers(d, m, a.manifest, a.progress)
        if a.root:
            write_root(d, m, covered)
    except (Bad, KeyError, ValueError) as e:
        print(f"crowdskin_usd: {a.manifest}: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"crowdskin_usd: {e}", file=sys.stderr)
        return 3
    except Exception as e:  # USD's own errors (Tf.ErrorException) and anything unforeseen: named, not a traceback
        print(f"crowdskin_usd: {a.manifest}: {type(e).__name__}: {e}", file=sys.stderr)
        full = "No space left" in str(e) or disk_full(os.path.dirname(os.path.abspath(a.manifest)))
        return 3 if full else 1  # a full disk is the bake's exit code 3, however USD reports it
    return 0


if __name__ == "__main__":
    sys.exit(main())
