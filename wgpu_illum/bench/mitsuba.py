"""Mitsuba 3 as the outside reference for the radiosity baker: a scene as a Mitsuba dict (world-space
PLY meshes, diffuse BSDFs with reflectance k_d, area emitters of radiance E, point lights of
intensity pi I: our point lights carry no 1/pi, k_d I cos / d^2 is Mitsuba's (k_d / pi)(pi I) cos
/ d^2) and the error measure.  Mitsuba is a bench/test extra (`pip install mitsuba`), imported by
the caller; only point lights with attenuation [0, 0, 1] and emissive surfaces convert.
benchmarks/mitsuba_cornell.py and tests/radiosity/test_mitsuba.py use it."""

from __future__ import annotations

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


def interior(vis) -> np.ndarray:
    """Pixels whose 3 x 3 neighbourhood shows one object (the visibility buffer's object ids)."""
    obj = np.asarray(vis)[..., 0] if np.ndim(vis) == 3 else np.asarray(vis)
    same = np.ones(obj.shape, bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            same &= np.roll(np.roll(obj, dy, 0), dx, 1) == obj
    same[[0, -1], :] = False
    same[:, [0, -1]] = False
    return same
