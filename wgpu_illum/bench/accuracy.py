"""Error measurement: a frame against the float64 twin (on a sampled budget of pixel-lights) and
against the ground truth (per-fragment Phong of the densest sphere, supersampled), on linear RGB
clamped to [0, 1]."""

from __future__ import annotations

import time

import numpy as np

from wgpu_illum.bench.configs import Config, bench_scene, sphere_triangles


GT_MAX_SIDE = 8192                  # ground-truth supersampling is lowered to keep within this
GT_MAX_PIXELS = 2 * 4096 * 4096     # ... and this many pixels


def clamp01(x):
    """What a display shows of a linear value: clipped to [0, 1]."""
    return np.clip(x, 0.0, 1.0)


def error_between(a, b):
    """RMS and max of ``a - b`` (pixels x channels, in float64), and the number of pixels."""
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    if d.size == 0:
        return {"rms": None, "max": None, "pixels": 0}
    return {"rms": float(np.sqrt(np.mean(d * d))), "max": float(np.abs(d).max()), "pixels": int(d.shape[0])}


class GroundTruth:
    """Per-fragment Phong of the densest sphere, k x k supersampled and box-downsampled; cached by
    (size, lights, specular model)."""

    def __init__(self, renderer, density: str, ss: int, progress=None):
        self.renderer = renderer
        self.density = density
        self.ss = ss
        self.progress = progress
        self._cache = {}

    def factor(self, w: int, h: int) -> int:
        k = max(1, self.ss)
        while k > 1 and (k * max(w, h) > GT_MAX_SIDE or k * k * w * h > GT_MAX_PIXELS):
            k -= 1
        return k

    def get(self, cfg: Config):
        key = (cfg.width, cfg.height, cfg.lights, cfg.specular)
        if key not in self._cache:
            w, h = cfg.size
            k = self.factor(w, h)
            t0 = time.perf_counter()
            scene = bench_scene("phong", self.density, (k * w, k * h), cfg.lights, cfg.specular, 1)
            res = self.renderer.render_frame(scene, depth=True, color_format="rgba32float")
            col = res.color[..., :3].reshape(h, k, w, k, 3).mean(axis=(1, 3), dtype=np.float64)
            cov = (res.depth < 1.0).reshape(h, k, w, k).any(axis=(1, 3))
            del res
            secs = time.perf_counter() - t0
            self._cache[key] = {"color": clamp01(col), "covered": cov, "ss": k, "seconds": secs,
                                "density": self.density, "triangles": sphere_triangles(self.density)}
            if self.progress:
                self.progress(f"  ground truth {w}x{h} L{cfg.lights} {cfg.specular}: phong {self.density}, "
                              f"{k}x{k} supersampled ({k * w}x{k * h}) in {secs:.1f} s")
        return self._cache[key]


def error_vs_gt(color, covered, gt) -> dict:
    mask = covered | gt["covered"]
    e = error_between(clamp01(color[..., :3][mask]), gt["color"][mask])
    e["ss"] = gt["ss"]
    return e


def error_vs_reference(res, cfg: Config, budget: int, rng) -> dict:
    """Error of a frame (rendered with visibility=True) against the float64 twin, on at most
    ``budget`` pixel-lights (a random subset of the covered pixels; under MSAA without the
    face/object edges, where the single-sample visibility does not describe the resolved pixel).
    The twin shades every light, so under light culling this error includes what culling dropped."""
    from wgpu_illum.bench.peers import numpy_reference
    from wgpu_illum.reference.image import edge_mask
    vis = res.visibility
    sel = vis[..., 0] > 0
    n_covered = int(sel.sum())
    if cfg.samples > 1:
        sel &= ~edge_mask(vis)
    idx = np.flatnonzero(sel)
    m = max(1000, budget // max(cfg.lights, 1))
    if idx.size > m:
        idx = np.sort(rng.choice(idx, m, replace=False))
        sel = np.zeros(sel.shape, bool)
        sel.flat[idx] = True
    vis2 = vis.copy()
    vis2[..., 0][~sel] = 0
    ref, bound, _, secs = numpy_reference(res.plan, vis2)
    c = res.color[..., :3][sel].astype(np.float64)
    r = ref[sel]
    e = error_between(clamp01(c), clamp01(r))
    e.update(covered=n_covered, seconds=secs, sampled=bool(idx.size < n_covered))
    if cfg.effective_format == "rgba32float" and idx.size:
        # the twin shades every light: under culling, what the culled lights could add joins the bound
        b = bound[sel] + max((float(ob.cull_error) for ob in res.plan.objects), default=0.0)
        e["max_err_over_bound"] = float((np.abs(c - r) / np.maximum(b, 1e-300)).max())
    return e
