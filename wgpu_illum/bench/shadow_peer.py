"""pygfx's shadow maps as a peer of our exact ray-cast shadows (issue 14), ``wgpu-illum bench --shadow-peer``.

The scene is the bench scene (``configs.bench_scene``: the 80k sphere over the ground plane, its
point light and its spotlight), Phong shading, at ``size`` (default 512x512).  pygfx has both light
kinds with shadows (``PointLight``: a cube shadow map; ``SpotLight``: one perspective map over the
cone; both ``cast_shadow``, the meshes ``cast_shadow`` and ``receive_shadow``), so both lights are
matched, each measured on its own.  pygfx's light model is not ours (``peers.PygfxPeer``: decay,
penumbra, its BRDF), so shadows are compared as *visibility*, which does not depend on the model:
per renderer and per light l, three frames on the same pixel grid,

    U   no shadows,      S_l  shadows from light l only,      A_l  light l off,

and per pixel ``v = (S_l - A_l) / (U - A_l)`` on the colour channel where light l adds most
(``U - A_l`` is light l's whole contribution; a shadow takes a fraction of it away).  Ours has
V_l in {0, 1} (hard shadows, float32 frames), pygfx's 17-tap PCF gives fractions.  A pixel is
*shadowed* where ``v < 1/2`` - the midpoint of lit (1) and unlit (0), which is where a filtered
edge is, so pygfx's PCF penumbra is split at its centre.  Only pixels where light l adds at least
``MIN_CODES`` sRGB codes in pygfx's 8-bit frame (and a positive amount in ours) are judged: there
the rounding of the three 8-bit frames moves v by at most (1/2 + 1/2 + 1/2 codes)/MIN_CODES
(in code space, locally linear), 0.1875 at 8 codes < 1/2, so rounding alone can misread only
pixels whose v is within 0.19 of 1/2, i.e. pixels in a genuine penumbra, never a lit or a fully
shadowed pixel.  Pixels must show the same object in both (our visibility buffer; pygfx's
background is black, its coverage checked by U - A_l).

Each judged pixel is then one of: agree, *acne* (pygfx dark where ours is lit, farther than
``EDGE_BAND`` pixels from our shadow's edge: false shadow on lit surfaces), *leak* (pygfx lit where
ours is shadowed, farther than the band from the edge; the part of it on the ground within
``CONTACT_RADIUS`` of the sphere's contact point is reported apart as *peter-panning*: the shadow
detached from its caster near contact), and *edge* (a disagreement within the band: the shadow's
outline displaced).  The edge error is reported as a mean displacement in pixels: edge pixels
disagreeing / pixels on our edge (both from one side, so a uniform shift by d pixels reads d).
The band is 3 pixels: a choice that splits outline error from artefacts away from it, reported
with the figures, not a tolerance.

pygfx fixes its shadow maps at 1024x1024 (``LightRenderState.shadow_map_size``, "could make this
configurable"); the resolution axis sets it before pygfx allocates the maps (a fresh peer per
size, pygfx's render-state cache cleared).

Timing: ours (raster Phong, exact ray-cast shadows from both lights) and pygfx (shadow maps of
both lights at its default 1024, its MeshPhongMaterial), both without and with shadows, on the
same pixels, both delivering uint8 into NumPy, interleaved rounds, medians (wall and process CPU).
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from wgpu_illum.bench.configs import bench_scene
from wgpu_illum.bench.timing import wall_and_cpu
from wgpu_illum.core.paths import save_figure

MAP_SIZES = (512, 1024, 2048, 4096)
# pygfx's settings beside its defaults (cull_mode "front", bias 0), at its default 1024 map: front faces
# drawn into the map ("back", the textbook set-up that acne is known from) and both ("none")
# ("none" draws the same depths as "back" here: the ground faces every light).  Then the bias that
# cures acne, and too much of it (peter-panning; the spotlight's map, whose depth range is its far
# plane / 10^6 to 500, loses the whole shadow at 1e-4)
VARIANTS = (("back", 0.0), ("back", 1e-4), ("back", 1e-3), ("front", 1e-2))
MIN_CODES = 8            # light l's least contribution in pygfx's 8-bit frame for a pixel to be judged
EDGE_BAND = 3            # pixels from our shadow's edge within which a disagreement is edge error
CONTACT_RADIUS = 0.5     # world units on the ground around the sphere's contact point (peter-panning)
CONTACT_POINT = (0.0, -1.0, 0.0)    # the bench sphere (radius 1 at the origin) touches the ground (y = -1) here
LIGHT_NAMES = ("point", "spot")


def shadow_scene(size=(512, 512), density: str = "80k"):
    """The bench scene (2 lights, Phong), no shadows."""
    return bench_scene("phong", density, tuple(size), lights=2)


def with_shadows(scene, which):
    """``scene`` with ``shadows = true`` on the lights whose index is in ``which``."""
    lights = [dataclasses.replace(light, shadows=(i in which)) for i, light in enumerate(scene.lights)]
    return dataclasses.replace(scene, lights=lights)


def with_light_off(scene, index: int):
    lights = [dataclasses.replace(light, intensity=0.0) if i == index else light for i, light in enumerate(scene.lights)]
    return dataclasses.replace(scene, lights=lights)


# ------------------------------------------------------------------------------------------------
# visibility from three frames, and its classification
# ------------------------------------------------------------------------------------------------

def visibility(U: np.ndarray, S: np.ndarray, A: np.ndarray):
    """(v, contribution, channel) per pixel from linear RGB frames U, S, A: on the channel where
    U - A is largest, v = (S - A) / (U - A) (NaN where U - A <= 0)."""
    d = (U[..., :3] - A[..., :3]).astype(np.float64)
    ch = np.argmax(d, axis=-1)
    take = lambda x: np.take_along_axis(x[..., :3].astype(np.float64), ch[..., None], -1)[..., 0]
    du = take(U) - take(A)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(du > 0, (take(S) - take(A)) / du, np.nan)
    return v, du, ch


def dilate(mask: np.ndarray, steps: int) -> np.ndarray:
    """``mask`` grown by ``steps`` pixels (8-neighbour: a Chebyshev distance)."""
    m = mask.copy()
    for _ in range(steps):
        g = m.copy()
        g[1:] |= m[:-1]
        g[:-1] |= m[1:]
        g[:, 1:] |= m[:, :-1]
        g[:, :-1] |= m[:, 1:]
        g[1:, 1:] |= m[:-1, :-1]
        g[:-1, :-1] |= m[1:, 1:]
        g[1:, :-1] |= m[:-1, 1:]
        g[:-1, 1:] |= m[1:, :-1]
        m = g
    return m


def edge_pixels(shadow: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Shadowed valid pixels with a lit valid 4-neighbour: the shadow's outline, one pixel wide, from the inside."""
    lit = valid & ~shadow
    e = np.zeros_like(shadow)
    e[1:] |= lit[:-1]
    e[:-1] |= lit[1:]
    e[:, 1:] |= lit[:, :-1]
    e[:, :-1] |= lit[:, 1:]
    return e & shadow & valid


def classify(ours_v, peer_v, valid, near_contact):
    """The per-pixel classes and their counts: ours_v, peer_v visibilities (v < 1/2: shadowed),
    valid: the judged pixels, near_contact: ground pixels near the sphere's contact point."""
    o = valid & (ours_v < 0.5)
    p = valid & (peer_v < 0.5)
    edge = edge_pixels(o, valid)
    band = dilate(edge | edge_pixels(valid & ~o, valid), EDGE_BAND - 1)
    false_shadow = valid & p & ~o
    missing = valid & o & ~p
    acne = false_shadow & ~band
    leak = missing & ~band
    peter = leak & near_contact
    edge_err = (false_shadow | missing) & band
    n_edge = int(edge.sum())
    counts = {
        "judged": int(valid.sum()), "shadowed_ours": int(o.sum()), "shadowed_peer": int(p.sum()),
        "agree": int((valid & (o == p)).sum()), "acne": int(acne.sum()), "leak": int(leak.sum()),
        "peter_panning": int(peter.sum()), "edge": int(edge_err.sum()), "edge_length": n_edge,
        "lit_ours": int((valid & ~o).sum()),
    }
    counts["edge_px"] = counts["edge"] / n_edge if n_edge else None
    counts["acne_frac"] = counts["acne"] / counts["lit_ours"] if counts["lit_ours"] else None
    counts["leak_frac"] = counts["leak"] / counts["shadowed_ours"] if counts["shadowed_ours"] else None
    masks = {"ours": o, "peer": p, "acne": acne, "leak": leak, "edge": edge_err, "valid": valid}
    return counts, masks


def world_points(depth: np.ndarray, view: np.ndarray, projection: np.ndarray) -> np.ndarray:
    """(H, W, 3) world positions of the pixel centres from a [0, 1] depth buffer (WebGPU's NDC)."""
    h, w = depth.shape
    x = (np.arange(w) + 0.5) / w * 2 - 1
    y = 1 - (np.arange(h) + 0.5) / h * 2
    X, Y = np.meshgrid(x, y)
    ndc = np.stack([X, Y, depth.astype(np.float64), np.ones_like(X)], -1)
    inv = np.linalg.inv(projection @ view)
    p = ndc @ inv.T
    return p[..., :3] / p[..., 3:4]


# ------------------------------------------------------------------------------------------------
# the two renderers' frames
# ------------------------------------------------------------------------------------------------

def our_frames(renderer, scene):
    """Ours, float32 linear: U, and per light (S_l, A_l); the object ids and world points of U."""
    res = renderer.render_frame(scene, visibility=True, depth=True)
    U = np.asarray(res.color, np.float32)
    ids = res.visibility[..., 0].astype(np.int64)
    world = world_points(res.depth, res.plan.view, res.plan.projection)
    per_light = []
    for i in range(len(scene.lights)):
        S = np.asarray(renderer.render_frame(with_shadows(scene, {i})).color, np.float32)
        A = np.asarray(renderer.render_frame(with_light_off(scene, i)).color, np.float32)
        per_light.append((S, A))
    return U, per_light, ids, world


class PygfxShadows:
    """pygfx's peer (bench/peers.py PygfxPeer) of ``scene`` with its shadow maps at ``map_size``."""

    def __init__(self, scene, map_size: int = 1024, cull_mode: str = "front", bias: float = 0.0):
        from wgpu_illum.bench.peers import PygfxPeer, PeerUnavailable
        try:
            import pygfx as gfx
            from pygfx.renderers.wgpu.engine import renderstate
        except ImportError as e:
            raise PeerUnavailable(f"pygfx not installed ({e}); pip install 'pygfx>=0.17'") from e
        self.map_size = int(map_size)
        cls = renderstate.LightRenderState
        original = cls._setup_light_resources
        size = self.map_size

        def sized(state):       # pygfx's maps are 1024 by a constant set in __init__: set before they are made
            state.shadow_map_size = (size, size)
            return original(state)
        renderstate._renderstate_instance_cache.clear()
        cls._setup_light_resources = sized
        try:
            self.peer = PygfxPeer(scene)
            self.peer.frame()               # the render states (and the maps) are made at the first draw
        finally:
            cls._setup_light_resources = original
        kids = self.peer.scene.children
        self.lights = [o for o in kids if isinstance(o, (gfx.PointLight, gfx.SpotLight, gfx.DirectionalLight))]
        self.meshes = [o for o in kids if isinstance(o, gfx.Mesh)]
        self.intensity = [light.intensity for light in self.lights]
        for light in self.lights:
            light.shadow.cull_mode = cull_mode
            light.shadow.bias = bias
        for m in self.meshes:
            m.cast_shadow = True
            m.receive_shadow = True
        self.set(shadows=(), off=None)

    def set(self, shadows=(), off=None):
        for i, light in enumerate(self.lights):
            light.cast_shadow = i in shadows
            light.intensity = 0.0 if i == off else self.intensity[i]

    def frame(self) -> np.ndarray:
        return self.peer.frame()

    def linear(self, **kw) -> np.ndarray:
        from wgpu_illum.images.color import srgb_to_linear
        self.set(**kw)
        img = self.frame().copy()
        return srgb_to_linear(img[..., :3] / 255.0), img

    def close(self):
        self.peer.close()


def peer_frames(peer: PygfxShadows, n_lights: int):
    """pygfx's U, per light (S_l, A_l) linear, and U's 8-bit codes (to judge contributions)."""
    U, U8 = peer.linear(shadows=(), off=None)
    per_light = []
    for i in range(n_lights):
        S, _ = peer.linear(shadows=(i,), off=None)
        A, A8 = peer.linear(shadows=(), off=i)
        per_light.append((S, A, A8))
    peer.set()
    return U, U8, per_light


def judged(ours_du, peer_U8, peer_A8, ch, ids):
    """The pixels a light is judged on: covered by an object in ours, lit by the light in ours,
    and by at least MIN_CODES sRGB codes in pygfx's 8-bit frame on ours' strongest channel."""
    codes = np.take_along_axis(peer_U8[..., :3].astype(np.int64) - peer_A8[..., :3].astype(np.int64),
                               ch[..., None], -1)[..., 0]
    return (ids > 0) & (ours_du > 0) & (codes >= MIN_CODES)


# ------------------------------------------------------------------------------------------------
# timing
# ------------------------------------------------------------------------------------------------

def time_frames(contestants: dict, rounds: int, seed: int = 0, log=None) -> dict:
    """Interleaved rounds (order shuffled per round), one warm-up frame each, no settle frame (the
    bench's wall_and_cpu): name -> wall and CPU ms medians; every frame must be delivered as uint8."""
    def uint8(fn):
        def frame():
            out = fn()
            assert out.dtype == np.uint8
            return out
        return frame
    timed = wall_and_cpu({n: uint8(fn) for n, fn in contestants.items()}, rounds, seed, warmup=1, settle=0,
                         progress=log)
    wall = {n: w for n, (w, _) in timed.items()}
    cpu = {n: c for n, (_, c) in timed.items()}
    return {n: {"wall_ms": float(np.median(wall[n])), "cpu_ms": float(np.median(cpu[n])),
                "wall_samples": [round(x, 1) for x in wall[n]]} for n in contestants}


# ------------------------------------------------------------------------------------------------
# the run
# ------------------------------------------------------------------------------------------------

def run(renderer, size=(512, 512), map_sizes=MAP_SIZES, rounds: int = 5, density: str = "80k",
        timing: bool = True, variants=VARIANTS, log=None) -> dict:
    """The comparison: per light and per pygfx map size, the classes' counts; the frame times.
    Returns a JSON-able dict; the masks of each case are under the key "_masks" (not JSON)."""
    log = log or (lambda s: None)
    os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
    scene = shadow_scene(size, density)
    n = len(scene.lights)
    log(f"shadow peer: ours at {size[0]}x{size[1]} (U, and per light S_l, A_l)")
    U, ours_pl, ids, world = our_frames(renderer, scene)
    cp = np.asarray(CONTACT_POINT)
    near_contact = (ids == 2) & (np.linalg.norm(world - cp, axis=-1) < CONTACT_RADIUS)
    cases, masks, images = [], {}, {}
    images["ours"] = renderer.render_frame(with_shadows(scene, set(range(n)))).color
    settings = [(ms, "front", 0.0) for ms in map_sizes] + [(1024, cm, b) for cm, b in variants]
    for ms, cull_mode, bias in settings:
        log(f"shadow peer: pygfx, shadow maps {ms}x{ms}, cull {cull_mode}, bias {bias}")
        peer = PygfxShadows(scene, ms, cull_mode, bias)
        key = (ms, cull_mode, bias)
        try:
            pU, pU8, peer_pl = peer_frames(peer, n)
            if cull_mode == "front" and ms == (1024 if 1024 in map_sizes else map_sizes[0]):
                peer.set(shadows=tuple(range(n)))
                images[f"pygfx {ms}"] = peer.frame().copy()
                peer.set()
        finally:
            peer.close()
        for i in range(n):
            S, A = ours_pl[i]
            ov, odu, ch = visibility(U, S, A)
            pS, pA, pA8 = peer_pl[i]
            pv = np.take_along_axis(_vis3(pU, pS, pA), ch[..., None], -1)[..., 0]
            valid = judged(odu, pU8, pA8, ch, ids)
            counts, m = classify(ov, pv, valid, near_contact)
            counts.update(light=LIGHT_NAMES[i] if i < len(LIGHT_NAMES) else f"light {i}", map_size=ms,
                          cull_mode=cull_mode, bias=bias)
            cases.append(counts)
            masks[(i,) + key] = m
    out = {"size": list(size), "density": density, "map_sizes": list(map_sizes), "settings": settings, "cases": cases,
           "rules": {"threshold": 0.5, "min_codes": MIN_CODES, "edge_band_px": EDGE_BAND,
                     "contact_radius": CONTACT_RADIUS}}
    if timing:
        out["timing"] = time_both(renderer, scene, rounds, log)
    out["load_avg"] = os.getloadavg()
    out["_masks"] = masks
    out["_images"] = images
    return out


def _vis3(U, S, A):
    """Per-channel v = (S - A) / (U - A) of linear frames (NaN where U - A <= 0)."""
    d = U - A
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(d > 0, (S - A) / d, np.nan)


def time_both(renderer, scene, rounds: int, log) -> dict:
    """Frame times, uint8 into NumPy: ours and pygfx (default 1024 maps), without and with shadows of both lights."""
    n = len(scene.lights)
    shadowed = with_shadows(scene, set(range(n)))
    peer = PygfxShadows(scene, 1024)

    def pygfx(shadows):
        def f():
            peer.set(shadows=shadows)
            return peer.frame()
        return f
    try:
        contestants = {
            "ours": lambda: renderer.render_frame(scene, color_format="rgba8unorm", dtype="uint8").color,
            "ours shadows": lambda: renderer.render_frame(shadowed, color_format="rgba8unorm", dtype="uint8").color,
            "pygfx": pygfx(()),
            "pygfx shadows": pygfx(tuple(range(n))),
        }
        log(f"shadow peer: timing, {rounds} interleaved rounds")
        t = time_frames(contestants, rounds, log=log)
    finally:
        peer.close()
    return t


def table(result: dict) -> str:
    """The printed table."""
    r = result["rules"]
    lines = [f"shadow peer: pygfx's shadow maps vs our exact ray-cast shadows, bench scene {result['size'][0]}x"
             f"{result['size'][1]} (v < {r['threshold']} shadowed; judged where the light adds >= {r['min_codes']} "
             f"sRGB codes in pygfx; edge band {r['edge_band_px']} px)",
             f"{'light':6} {'map':>5} {'cull':>5} {'bias':>5} {'judged':>7} {'shadow ours':>11} {'pygfx':>7} {'agree %':>8} {'acne':>6} "
             f"{'acne %lit':>9} {'leak':>6} {'leak %sh':>8} {'peter':>6} {'edge':>6} {'edge px':>7}"]
    for c in result["cases"]:
        pct = lambda x: "-" if x is None else f"{100 * x:.2f}"
        lines.append(f"{c['light']:6} {c['map_size']:>5} {c['cull_mode']:>5} {c['bias']:>5g} {c['judged']:>7} {c['shadowed_ours']:>11} {c['shadowed_peer']:>7} "
                     f"{100 * c['agree'] / max(c['judged'], 1):>8.2f} {c['acne']:>6} {pct(c['acne_frac']):>9} "
                     f"{c['leak']:>6} {pct(c['leak_frac']):>8} {c['peter_panning']:>6} {c['edge']:>6} "
                     f"{'-' if c['edge_px'] is None else format(c['edge_px'], '.2f'):>7}")
    t = result.get("timing")
    if t:
        lines.append("frame time, uint8 into NumPy, medians of interleaved rounds (wall / process CPU ms):")
        for k, v in t.items():
            lines.append(f"  {k:14} {v['wall_ms']:8.1f} / {v['cpu_ms']:8.1f}")
        lines.append(f"  shadow overhead: ours {t['ours shadows']['wall_ms'] / t['ours']['wall_ms']:.1f}x, pygfx "
                     f"{t['pygfx shadows']['wall_ms'] / t['pygfx']['wall_ms']:.1f}x; with shadows pygfx is "
                     f"{t['ours shadows']['wall_ms'] / t['pygfx shadows']['wall_ms']:.1f}x faster than ours")
    lines.append(f"load average {', '.join(f'{x:.2f}' for x in result['load_avg'])}")
    return "\n".join(lines)


def picture(result: dict, path) -> str:
    """Per light (rows): our mask, pygfx's at the first and default map size, and the difference
    (red acne, blue leak, yellow edge) at every map size; the two renderers' shadowed frames on top."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from wgpu_illum.images.color import linear_to_srgb
    masks, images = result["_masks"], result["_images"]
    settings = [tuple(x) for x in result["settings"]]
    n = 1 + max(k[0] for k in masks)
    cols = 2 + len(settings)
    fig, axes = plt.subplots(n + 1, cols, figsize=(2.6 * cols, 2.8 * (n + 1)), dpi=100, squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    top = [("ours: exact shadows, both lights", linear_to_srgb(np.clip(images["ours"][..., :3], 0, 1)))]
    top += [(f"{k}: shadow maps, both lights", v[..., :3]) for k, v in images.items() if k != "ours"]
    for ax, (title, img) in zip(axes[0], top):
        ax.imshow(img)
        ax.set_title(title, fontsize=8)
    sizes = result["map_sizes"]
    default = (1024 if 1024 in sizes else sizes[0], "front", 0.0)
    for i in range(n):
        m = masks[(i,) + default]
        name = LIGHT_NAMES[i] if i < len(LIGHT_NAMES) else f"light {i}"
        for ax, key, title in ((axes[i + 1][0], "ours", f"{name}: our shadow (exact)"),
                               (axes[i + 1][1], "peer", f"{name}: pygfx's ({default[0]} map)")):
            show = np.full(m["valid"].shape + (3,), 0.5)
            show[m["valid"]] = 1.0
            show[m[key]] = 0.0
            ax.imshow(show)
            ax.set_title(title, fontsize=8)
        for j, (ms, cull_mode, bias) in enumerate(settings):
            m = masks[(i, ms, cull_mode, bias)]
            show = np.full(m["valid"].shape + (3,), 0.5)
            show[m["valid"]] = 1.0
            show[m["valid"] & m["ours"]] = 0.8
            show[m["acne"]] = (0.9, 0.1, 0.1)
            show[m["leak"]] = (0.1, 0.3, 0.95)
            show[m["edge"]] = (0.95, 0.75, 0.0)
            c = next(c for c in result["cases"] if (c["map_size"], c["cull_mode"], c["bias"]) == (ms, cull_mode, bias)
                     and c["light"] == name)
            ax = axes[i + 1][2 + j]
            ax.imshow(show)
            what = f"{name}, map {ms}" + ("" if cull_mode == "front" else f", cull {cull_mode}") + (f", bias {bias:g}" if bias else "")
            ax.set_title(f"{what}:\nacne {c['acne']}, leak {c['leak']}, edge {c['edge_px']:.2f} px"
                         if c["edge_px"] is not None else what, fontsize=8)
    fig.suptitle("pygfx shadow maps vs exact ray-cast shadows (bench scene)\ndifference: red = false shadow "
                 "(acne), blue = missing shadow (leak), yellow = outline error within the band; light grey = shadowed "
                 "in ours, mid grey = not judged", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return save_figure(fig, path)


def jsonable(result: dict) -> dict:
    return {k: v for k, v in result.items() if not k.startswith("_")}


def write_json(result: dict, path) -> str:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(path).with_name(f".{Path(path).name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(jsonable(result), indent=1))
    os.replace(tmp, path)
    return str(path)


def run_cli(opts, renderer=None, out=None) -> int:
    """wgpu-illum bench --shadow-peer: the table, the JSON (next to --json) and the picture (next to --plot)."""
    import sys
    out = out or sys.stdout
    from wgpu_illum.bench.peers import PeerUnavailable
    from wgpu_illum.gpu.renderer import Renderer
    size = opts.size if tuple(opts.size) != (1024, 1024) else (512, 512)
    try:
        result = run(renderer or Renderer(), size=size, rounds=max(1, opts.rounds or opts.frames // 2),
                     density=opts.density, log=lambda s: print(s, file=sys.stderr, flush=True))
    except PeerUnavailable as e:
        print(f"shadow peer: pygfx unavailable: {e}", file=out)
        return 0
    print(table(result), file=out)
    folder = Path(opts.plot or opts.json or "out/bench.png").parent
    print(f"json: {write_json(result, folder / 'bench-shadow-peer.json')}", file=out)
    if opts.plot:
        print(f"picture: {picture(result, folder / 'bench-shadow-peer.png')}", file=out)
    return 0
