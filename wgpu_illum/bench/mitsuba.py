"""Mitsuba 3 as the outside reference for the radiosity baker: a scene as a Mitsuba dict (world-space
PLY meshes, diffuse BSDFs with reflectance k_d, area emitters of radiance E, point lights of
intensity pi I: our point lights carry no 1/pi, k_d I cos / d^2 is Mitsuba's (k_d / pi)(pi I) cos
/ d^2) and the error measure.  Mitsuba is a bench/test extra (`pip install mitsuba`), imported by
the caller; only point lights with attenuation [0, 0, 1] and emissive surfaces convert.
benchmarks/mitsuba_cornell.py and tests/radiosity/test_mitsuba.py use it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wgpu_illum.core import camera as cam
from wgpu_illum.core.errors import InputError
from wgpu_illum.plan.assets import AssetCache


def mitsuba_scene(mi, scene, folder: Path, spp: int, max_depth: int) -> dict:
    """The scene as a Mitsuba dict: world-space PLY meshes, diffuse BSDFs, area and point emitters."""
    import trimesh
    assets = AssetCache()
    out = {"type": "scene", "integrator": {"type": "path", "max_depth": max_depth}}
    c = scene.camera
    out["sensor"] = {"type": "perspective", "fov": float(c.fov_y), "fov_axis": "y",
                     "to_world": mi.ScalarTransform4f().look_at(origin=list(c.eye), target=list(c.target), up=list(c.up)),
                     "film": {"type": "hdrfilm", "width": scene.output.width, "height": scene.output.height,
                              "rfilter": {"type": "box"}, "pixel_format": "rgb"},
                     "sampler": {"type": "independent", "sample_count": spp}}
    for i, obj in enumerate(scene.objects):
        t = obj.transform
        model = cam.model_matrix(t.translate, t.rotate, t.scale)
        mesh, _ = assets.mesh(scene, i, obj, bool(np.linalg.det(model[:3, :3]) < 0))
        p = mesh.positions @ model[:3, :3].T + model[:3, 3]
        path = folder / f"o{i}.ply"
        trimesh.Trimesh(p, mesh.faces, process=False).export(path)
        m = scene.materials[obj.material]
        shape = {"type": "ply", "filename": str(path), "face_normals": True,
                 "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": _rgb(m.k_d)}}}
        if max(_rgb(m.emission)) > 0:
            shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": _rgb(m.emission)}}
        out[f"o{i}"] = shape
    for j, light in enumerate(scene.lights):
        if getattr(light, "type", None) != "point" or tuple(light.attenuation) != (0.0, 0.0, 1.0):
            raise InputError(scene.source or "<scene>", f"lights[{j}]", "only point lights with attenuation "
                             "[0, 0, 1] convert to Mitsuba")
        base = np.array(_rgb(light.color)) * float(light.intensity) if light.diffuse is None else _rgb(light.diffuse)
        out[f"l{j}"] = {"type": "point", "position": list(light.position),
                        "intensity": {"type": "rgb", "value": [float(np.pi * x) for x in base]}}
    return out


def _rgb(v) -> list:
    return [float(x) for x in np.broadcast_to(np.asarray(v, np.float64), (3,))]


def compare(ours: np.ndarray, ref: np.ndarray, same: np.ndarray) -> float:
    d = (ours - ref)[same]
    return float(np.sqrt((d ** 2).mean()) / np.sqrt((ref[same] ** 2).mean()))


#: a fold between two faces of one object sharper than this (cosine of the angle between their
#: normals: 8.1 degrees) is a crease: light may jump across it (a lit top beside an unlit side)
CREASE_COS = 0.99


def face_normals(frame) -> np.ndarray:
    """(H, W, 3) unit geometric normals (eye space, from the plan's model-views) of the face each
    pixel of ``frame`` (render_frame(..., visibility=True)) shows; zero on the background."""
    vis = np.asarray(frame.visibility)
    out = np.zeros(vis.shape[:2] + (3,))
    for obj in frame.plan.objects:
        sel = vis[..., 0] == obj.index + 1
        if not sel.any():
            continue
        p = obj.mesh.positions.astype(np.float64) @ obj.model_view[:3, :3].T
        f = obj.mesh.faces.astype(np.int64)[vis[..., 1][sel].astype(np.int64)]
        n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
        out[sel] = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    return out


def interior(vis, normals: np.ndarray | None = None) -> np.ndarray:
    """Pixels whose 3 x 3 neighbourhood shows one object (the visibility buffer's object ids) and,
    given ``normals`` (face_normals), no crease: every neighbour's face normal within CREASE_COS of
    the pixel's.  A pixel straddling an edge or a crease averages both sides in a path tracer's
    pixel (Mitsuba's box filter) but shows one side at its centre in our raster, so such pixels
    measure coverage, not light (on the Cornell box's short block, whose top is seen almost
    edge-on: its only lit interior pixels were the top/front crease's row, -7 % of the block)."""
    obj = np.asarray(vis)[..., 0] if np.ndim(vis) == 3 else np.asarray(vis)
    same = np.ones(obj.shape, bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            same &= np.roll(np.roll(obj, dy, 0), dx, 1) == obj
            if normals is not None:
                same &= (np.roll(np.roll(normals, dy, 0), dx, 1) * normals).sum(-1) >= CREASE_COS
    same[[0, -1], :] = False
    same[:, [0, -1]] = False
    return same


# ---- the variant, converged references and their noise (benchmarks/mitsuba_cornell.py) ----------------

#: Debian 12's libLLVM, which Mitsuba's LLVM variant needs (Mesa's lavapipe installs it)
LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1"

_PROBE = ("import mitsuba as mi; mi.set_variant('llvm_ad_rgb'); d = mi.cornell_box(); "
          "d['sensor']['film'].update(width=8, height=8); d['integrator']['max_depth'] = 4; "
          "import numpy as np; print(float(np.asarray(mi.render(mi.load_dict(d), spp=4)).mean()))")


def import_mitsuba(prefer_llvm: bool = True):
    """(mi, variant, note): Mitsuba with ``llvm_ad_rgb`` where a probe render in a child process
    works (DRJIT_LIBLLVM_PATH set to LIBLLVM if unset and present: an LLVM that cannot compile a
    render kernel aborts the process, hence the child), else ``scalar_rgb``; ``note`` says why.
    Raises ImportError without Mitsuba."""
    import os
    import subprocess
    import sys
    if os.path.exists(LIBLLVM):
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", LIBLLVM)
    import mitsuba as mi
    note = "scalar_rgb (asked for)"
    if prefer_llvm:
        try:
            p = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=300)
            ok, why = p.returncode == 0, (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[0][:160]
        except subprocess.TimeoutExpired:
            ok, why = False, "the probe render took over 300 s"
        if ok:
            mi.set_variant("llvm_ad_rgb")
            return mi, "llvm_ad_rgb", f"llvm_ad_rgb ({os.environ.get('DRJIT_LIBLLVM_PATH', 'libLLVM')})"
        note = (f"scalar_rgb: the llvm_ad_rgb probe render failed with DRJIT_LIBLLVM_PATH="
                f"{os.environ.get('DRJIT_LIBLLVM_PATH', '(unset)')} ({why})")
    mi.set_variant("scalar_rgb")
    return mi, "scalar_rgb", note


def scene_key(d: dict, variant: str) -> str:
    """A hash of a Mitsuba scene dict (mitsuba_scene's): its values, the PLY files by content,
    transforms by their matrices, and the variant."""
    import hashlib
    import json

    def plain(x):
        if isinstance(x, dict):
            return {k: (hashlib.sha256(Path(v).read_bytes()).hexdigest() if k == "filename" else plain(v))
                    for k, v in sorted(x.items())}
        if isinstance(x, (list, tuple)):
            return [plain(v) for v in x]
        if hasattr(x, "matrix"):
            return np.asarray(x.matrix, np.float64).round(12).tolist()
        return x
    return hashlib.sha256(json.dumps([variant, plain(d)], sort_keys=True).encode()).hexdigest()[:16]


@dataclass
class Reference:
    """Mitsuba's image as the mean of ``runs`` independent renders (seeds seed0 ..), with the
    per-pixel standard error of that mean (the runs' sample std / sqrt(runs)) and the time."""
    mean: np.ndarray
    sem: np.ndarray
    spp: int                    # in all (spp / runs per run)
    runs: int
    wall_s: float
    cpu_s: float
    cached: bool = False


def render_runs(mi, d: dict, spp: int, runs: int, seed0: int = 0) -> Reference:
    """``runs`` renders of ``spp // runs`` samples each, seeds seed0 .. seed0 + runs - 1."""
    import time
    sc = mi.load_dict(d)
    per = max(1, spp // runs)
    t, c = time.perf_counter(), time.process_time()
    ims = np.stack([np.asarray(mi.render(sc, seed=seed0 + k, spp=per), np.float64)[..., :3] for k in range(runs)])
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    sem = ims.std(0, ddof=1) / np.sqrt(runs) if runs > 1 else np.zeros_like(ims[0])
    return Reference(ims.mean(0), sem, per * runs, runs, wall, cpu)


def reference(mi, scene, folder: Path, variant: str, max_depth: int, spp: int, runs: int = 4,
              cache: Path | None = None, seed0: int = 0) -> Reference:
    """Mitsuba's path tracer at ``max_depth``, ``spp`` in ``runs`` runs; cached in ``cache`` as
    mitsuba-<scene key>-d<max_depth>-s<spp>-r<runs>-<seed0>.npz (written atomically)."""
    import os
    d = mitsuba_scene(mi, scene, folder, spp, max_depth)
    path = None
    if cache is not None:
        path = Path(cache) / f"mitsuba-{scene_key(d, variant)}-d{max_depth}-s{spp}-r{runs}-{seed0}.npz"
        if path.exists():
            z = np.load(path, allow_pickle=False)
            return Reference(z["mean"], z["sem"], int(z["spp"]), runs, float(z["wall_s"]), float(z["cpu_s"]), True)
    ref = render_runs(mi, d, spp, runs, seed0)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + f".tmp{os.getpid()}.npz")
        np.savez(tmp, mean=ref.mean, sem=ref.sem, spp=ref.spp, wall_s=ref.wall_s, cpu_s=ref.cpu_s)
        os.replace(tmp, path)
    return ref


def noise_floor(ref: Reference, same: np.ndarray) -> float:
    """The reference's own noise as a relative RMS over ``same``: sqrt(mean sem^2) / rms(mean).
    An image's measured error against it is sqrt(error^2 + floor^2) in expectation."""
    return float(np.sqrt((ref.sem[same] ** 2).mean()) / np.sqrt((ref.mean[same] ** 2).mean()))


def denoised(err: float, floor: float) -> float:
    """The error with the reference's noise taken out: sqrt(max(err^2 - floor^2, 0))."""
    return float(np.sqrt(max(err * err - floor * floor, 0.0)))


def spp_for(floor: float, spp: int, target: float, runs: int) -> int:
    """The samples per pixel at which a floor measured at ``spp`` falls to ``target`` (noise
    ~ 1 / sqrt(spp)), rounded up to a multiple of ``runs``."""
    need = int(np.ceil(spp * (floor / target) ** 2))
    return max(runs, -(-need // runs) * runs)
