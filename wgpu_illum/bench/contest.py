"""The peers' head-to-head: ours against pygfx, Mesa GL, the NumPy float64 reference and the
fill-rate floor on the bench scene, in one interleaved group per comparison
(:data:`PEER_GROUPS`), their errors and images, and the ratios against the issue's targets."""

from __future__ import annotations

import dataclasses

import numpy as np

from wgpu_illum.bench.accuracy import GroundTruth, clamp01, error_between, error_vs_gt
from wgpu_illum.bench.configs import Config
from wgpu_illum.bench.floor import FillFloor
from wgpu_illum.bench.timing import Bench, head_to_head, summarize


def _ratio_line(what, ours_name, ours, peer_name, peer):
    """A ratio's line (ours against a peer, medians) and the ratio (peer / ours: > 1 is ours faster)."""
    if ours is None or peer is None:
        return f"{what}: not measured ({ours_name if ours is None else peer_name} missing)", None
    ratio = peer / ours
    return (f"{what}: {ours_name} {ours:.1f} ms vs {peer_name} {peer:.1f} ms (medians) -> "
            f"{ratio:.2f}x {'faster' if ratio >= 1 else 'slower (' + f'{1 / ratio:.2f}x' + ')'}", ratio)


# The head-to-head runs in groups, one per comparison the issue names: each ratio's contestants
# are interleaved with each other (shuffled rounds) and with nothing else, so that an unrelated
# heavy frame (pygfx: 150 ms, its own device) cannot land before one member more often than the
# other.  A choice of method more than a measured correction: Mesa GL's median was 32 ms in the
# mixed group and 23-29 ms in Gouraud-only runs, but those were different runs, and GL's frame
# ranged 23-47 ms over the session.
PEER_GROUPS = {
    "Phong vs pygfx": ("ours phong 8-bit", "ours phong", "ours phong 8-bit, uniform loads", "pygfx"),
    "Gouraud vs Mesa GL": ("ours gouraud 8-bit", "ours gouraud 8-bit as float32", "ours gouraud", "Mesa GL",
                           "Mesa GL (cull)"),
    "1-light Phong vs the floor": ("ours phong 1 light", "fill floor"),
    # the same specialised frame again, timed beside the all-features one (one group per ratio)
    "specialisation": ("ours phong 1 light specialised", "ours phong 1 light all-features"),
    # the targets at the big mesh (--big-density, 1.3M triangles by default), same size and lights
    "Phong vs pygfx, big mesh": ("ours phong 8-bit, big mesh", "pygfx, big mesh"),
    "Gouraud vs Mesa GL culled, big mesh": ("ours gouraud 8-bit, big mesh", "Mesa GL (cull), big mesh"),
}
# the groups whose ratios are the targets: the ones --repeat times again
HEADLINE_GROUPS = ("Phong vs pygfx", "Gouraud vs Mesa GL", "1-light Phong vs the floor", "Phong vs pygfx, big mesh",
                   "Gouraud vs Mesa GL culled, big mesh")


# our 8-bit contestants timed with the frame delivered as float32 (k/255), informative
FLOAT32_DELIVERY = {"ours gouraud 8-bit as float32"}


@dataclasses.dataclass
class Lineup:
    """What the head-to-head times: the contestants (name -> a no-argument frame function) and what
    the JSON says of each, the informative ones timed apart, and the peer objects to close."""
    contestants: dict = dataclasses.field(default_factory=dict)
    meta: dict = dataclasses.field(default_factory=dict)
    side: dict = dataclasses.field(default_factory=dict)
    peers: dict = dataclasses.field(default_factory=dict)


def _add_ours(lineup: Lineup, bench: Bench, base: Config, big: dict | None = None) -> None:
    """Our contestants: the bench frame per mode, 8-bit and float32 deliveries, 1 light specialised or
    not; ``big``: {"phong" or "gouraud": density}, our 8-bit frame of that mode on that mesh."""
    ours = {
        "ours phong": base.replace(shading="phong"),
        "ours gouraud": base.replace(shading="gouraud"),
        # the peers read back 8 bits per channel into a uint8 array: the same readback and the same
        # delivery (render_frame(dtype="uint8")), for like-for-like ratios
        "ours phong 8-bit": base.replace(shading="phong", format="rgba8unorm"),
        # ... without the flat varyings that carry lights and material to the fragment stage on a
        # CPU adapter (Renderer(flat_varyings=False)), informative
        "ours phong 8-bit, uniform loads": base.replace(shading="phong", format="rgba8unorm", flat_varyings=False),
        "ours gouraud 8-bit": base.replace(shading="gouraud", format="rgba8unorm"),
        # ... and the same frames delivered as float32 (k/255), informative
        "ours gouraud 8-bit as float32": base.replace(shading="gouraud", format="rgba8unorm"),
        "ours phong 1 light": base.replace(shading="phong", lights=1),
        "ours phong 1 light specialised": base.replace(shading="phong", lights=1),
        "ours phong 1 light all-features": base.replace(shading="phong", lights=1, specialise=False),
    }
    big = big or {}
    if "phong" in big:
        ours["ours phong 8-bit, big mesh"] = base.replace(shading="phong", format="rgba8unorm", density=big["phong"])
    if "gouraud" in big:
        ours["ours gouraud 8-bit, big mesh"] = base.replace(shading="gouraud", format="rgba8unorm",
                                                            density=big["gouraud"])
    for name, cfg in ours.items():
        # 8-bit frames come back as uint8, as the peers' do, except the one timed as float32 on purpose
        dtype = "uint8" if cfg.format == "rgba8unorm" and name not in FLOAT32_DELIVERY else "float32"
        lineup.contestants[name] = bench.frame_fn(cfg, dtype)
        lineup.meta[name] = {"config": dataclasses.asdict(cfg), "dtype": dtype}


def _unavailable(out: dict, key: str, e: Exception, log) -> None:
    """Note why a peer is not in the line-up: unavailable here (PeerUnavailable), or failed."""
    from wgpu_illum.bench import peers
    if isinstance(e, peers.PeerUnavailable):
        out["unavailable"][key] = str(e)
        log(f"peer {key}: unavailable - {e}")
    else:
        out["unavailable"][key] = f"failed: {type(e).__name__}: {e}"
        log(f"peer {key}: failed - {type(e).__name__}: {e}")


def _add_pygfx(lineup: Lineup, scene, out: dict, log, big_scene=None) -> None:
    """pygfx at our pixel count (interleaved), and at its defaults (timed apart, informative);
    with ``big_scene``, at our pixel count on the big mesh too."""
    from wgpu_illum.bench import peers
    runs = [("pygfx", {"pixel_scale": 1, "ppaa": "none"}, scene),
            ("pygfx (defaults)", {"pixel_scale": 2, "ppaa": "default"}, scene)]
    if big_scene is not None:
        runs.append(("pygfx, big mesh", {"pixel_scale": 1, "ppaa": "none"}, big_scene))
    for key, kw, sc in runs:
        try:
            p = peers.PygfxPeer(sc, **kw)
        except Exception as e:   # noqa: BLE001 - a broken peer must not stop the bench
            _unavailable(out, key, e, log)
            break
        lineup.peers[key] = p
        (lineup.side if key == "pygfx (defaults)" else lineup.contestants)[key] = p.frame
        lineup.meta[key] = {"settings": p.settings, "adapter": p.adapter,
                            "what": "MeshPhongMaterial, PointLight + SpotLight, offscreen, draw + readback (uint8)"}


def _add_mesa_gl(lineup: Lineup, scene, out: dict, log, big_scene=None) -> None:
    """Mesa's fixed-function GL, drawing every face, and with GL_CULL_FACE where we cull (and so
    on the big mesh, with ``big_scene``)."""
    from wgpu_illum.bench import peers
    try:
        p = peers.MesaGLPeer(scene)
        lineup.peers["Mesa GL"] = p
        lineup.contestants["Mesa GL"] = p.frame
        lineup.meta["Mesa GL"] = {"renderer": p.renderer_name, "version": p.version,
                                  "what": "fixed-function glLight/glMaterial, GL_SMOOTH, client vertex arrays, "
                                          "glReadPixels (uint8)"}
        pc = peers.MesaGLPeer(scene, cull_faces=True)    # its own context: GL_CULL_FACE as we cull
        lineup.peers["Mesa GL (cull)"] = pc
        lineup.contestants["Mesa GL (cull)"] = pc.frame
        lineup.meta["Mesa GL (cull)"] = dict(lineup.meta["Mesa GL"], what=lineup.meta["Mesa GL"]["what"]
                                             + ", GL_CULL_FACE on the objects we cull (the same triangles drawn)")
        if big_scene is not None:
            pb = peers.MesaGLPeer(big_scene, cull_faces=True)
            lineup.peers["Mesa GL (cull), big mesh"] = pb
            lineup.contestants["Mesa GL (cull), big mesh"] = pb.frame
            lineup.meta["Mesa GL (cull), big mesh"] = dict(lineup.meta["Mesa GL (cull)"])
    except Exception as e:   # noqa: BLE001 - a broken peer must not stop the bench
        _unavailable(out, "Mesa GL", e, log)


def _time_groups(lineup: Lineup, opts, log, groups=None, side: bool = True, seed: int | None = None) -> dict:
    """Wall ms per contestant: each group of :data:`PEER_GROUPS` (or of ``groups``, names of it) in its
    own interleaved rounds, then (``side``) the informative ones apart, briefly."""
    times = {}
    for group in groups or PEER_GROUPS:
        names = PEER_GROUPS[group]
        members = {n: lineup.contestants[n] for n in names if n in lineup.contestants}
        if not members:
            continue
        log(f"head to head, {group}: {', '.join(members)}; {opts.rounds} interleaved rounds after {opts.warmup} warm-up")
        times.update(head_to_head(members, opts.rounds, opts.warmup, progress=log if opts.verbose else None,
                                  seed=opts.seed if seed is None else seed))
        for n in members:
            lineup.meta.setdefault(n, {})["group"] = group
    for name, fn in (lineup.side.items() if side else ()):
        n = min(3, opts.rounds)
        log(f"{name}: {n} frames after 1 warm-up (informative, not interleaved)")
        times[name] = head_to_head({name: fn}, n, min(1, opts.warmup), settle=0)[name]
    return times


def _peer_errors(out: dict, lineup: Lineup, bench: Bench, base: Config, which: set, gt_base: dict) -> None:
    """Errors and images of the peers whose model is ours: Mesa GL (Gouraud) and the NumPy reference."""
    from wgpu_illum.bench import peers
    if "Mesa GL" in lineup.peers:
        gl_img = lineup.peers["Mesa GL"].frame().astype(np.float32) / np.float32(255)
        cfg = base.replace(shading="gouraud")
        res = bench.renderer_for(cfg).render_frame(bench.scene(cfg), visibility=True)
        cov = res.visibility[..., 0] > 0
        out["errors"]["Mesa GL"] = {"vs_gt": error_vs_gt(gl_img, cov, gt_base),
                                    "vs_ours_gouraud": error_between(gl_img[..., :3][cov],
                                                                     clamp01(res.color[..., :3][cov]))}
        out["images"]["Mesa GL (Gouraud)"] = gl_img[..., :3]
        out["images"]["ours Gouraud"] = clamp01(res.color[..., :3])
    if "pygfx" in lineup.peers:
        out["images"]["pygfx (its own light model)"] = lineup.peers["pygfx"].frame()[..., :3]
    if "numpy" in which:
        cfg = base.replace(shading="phong")
        res = bench.renderer_for(cfg).render_frame(bench.scene(cfg), visibility=True)
        ref, bound, cov, secs = peers.numpy_reference(res.plan, res.visibility)
        c = res.color[..., :3].astype(np.float64)
        out["contestants"]["NumPy float64 reference"] = {
            "what": "reference.image.reshade of the visibility buffer (phong, every covered pixel), 1 run",
            "wall_ms": summarize([1e3 * secs]), "pixels": int(cov.sum())}
        out["errors"]["NumPy float64 reference"] = {"vs_gt": error_vs_gt(ref, cov, gt_base),
                                                    "ours_phong_vs_it": error_between(clamp01(c[cov]),
                                                                                      clamp01(ref[cov]))}
        out["images"]["ours Phong"] = clamp01(c)
        out["images"]["ground truth (Phong, SS)"] = gt_base["color"]


def run_peers(bench: Bench, base: Config, which: set, gt: GroundTruth, log, errors: bool = True) -> dict:
    """Head-to-head timing of ours against the peers on the bench scene, interleaved rounds."""
    o = bench.opts
    out = {"contestants": {}, "unavailable": {}, "errors": {}, "images": {}}
    lineup = Lineup()
    big_density = getattr(o, "big_density", None)
    big = {m: big_density for m, peer in (("phong", "pygfx"), ("gouraud", "gl")) if big_density and peer in which}
    out["big_density"] = big_density if big else None
    _add_ours(lineup, bench, base, big)
    floor = None
    if "floor" in which:
        floor = FillFloor(bench.ctx, base.scene(), base.format)
        lineup.contestants["fill floor"] = lambda: floor.frame()
        lineup.meta["fill floor"] = {"what": f"constant colour, same geometry, depth-tested, {base.format}, + readback"}
    if "pygfx" in which:
        _add_pygfx(lineup, bench.scene(base.replace(shading="phong")), out, log,
                   bench.scene(base.replace(shading="phong", density=big["phong"])) if "phong" in big else None)
    if "gl" in which:
        _add_mesa_gl(lineup, bench.scene(base.replace(shading="gouraud")), out, log,
                     bench.scene(base.replace(shading="gouraud", density=big["gouraud"])) if "gouraud" in big else None)
    for name, ms in _time_groups(lineup, o, log).items():
        out["contestants"][name] = dict(lineup.meta.get(name, {}), wall_ms=summarize(ms))
    # --repeat N: the headline groups N more times, each time a new shuffle, for the ratios' spread
    out["repeats"] = []
    for k in range(getattr(o, "repeat", 0)):
        log(f"repeat {k + 1}/{o.repeat} of the head-to-head groups of the targets")
        times = _time_groups(lineup, o, log, groups=HEADLINE_GROUPS, side=False, seed=o.seed + 1 + k)
        out["repeats"].append(peer_ratios({"contestants": {n: {"wall_ms": summarize(ms)} for n, ms in times.items()}})[1])
    if floor is not None and "timestamp-query" in bench.ctx.features:
        g = [floor.frame(gpu_timing=True)[1] for _ in range(o.gpu_frames)]
        out["contestants"]["fill floor"]["gpu_ms"] = float(np.median(g))
    if errors:
        _peer_errors(out, lineup, bench, base, which, gt.get(base))
    for p in lineup.peers.values():
        p.close()
    return out


def peer_ratios(peer_out: dict) -> tuple[list, dict]:
    """The ratios of the head-to-head: printed lines and name -> ratio.  The headline lines come
    first and compare equal work (the same triangles, the same pixels, the same delivered format:
    uint8 from rgba8unorm against the peers' uint8, or rgba32float against the floor's
    rgba32float); the rest follow, each marked informative.  The targets' verdicts are
    bench/targets.py's."""
    c = peer_out["contestants"]
    big = peer_out.get("big_density") or "big mesh"

    def med(name):
        return c[name]["wall_ms"]["median"] if name in c and c[name]["wall_ms"]["n"] else None

    head, info, ratios = [], [], {}

    def ratio(key, what, ours_name, peer_name, lines, note=""):
        s, r = _ratio_line(what, ours_name, med(ours_name), peer_name, med(peer_name))
        lines.append(s + (f"  [informative: {note}]" if lines is info else ""))
        ratios[key] = r

    ratio("gouraud_vs_mesa_gl_cull", "Gouraud vs Mesa GL with GL_CULL_FACE (the same triangles), both rgba8 into "
          "uint8", "ours gouraud 8-bit", "Mesa GL (cull)", head)
    ratio("gouraud_vs_mesa_gl_cull_big", f"Gouraud vs Mesa GL with GL_CULL_FACE, {big} triangles, both rgba8 into "
          "uint8", "ours gouraud 8-bit, big mesh", "Mesa GL (cull), big mesh", head)
    ratio("phong_vs_pygfx", "Phong vs pygfx (the same pixels, no AA), both rgba8 into uint8", "ours phong 8-bit",
          "pygfx", head)
    ratio("phong_vs_pygfx_big", f"Phong vs pygfx, {big} triangles, both rgba8 into uint8",
          "ours phong 8-bit, big mesh", "pygfx, big mesh", head)
    ours1, fl = med("ours phong 1 light"), med("fill floor")
    if ours1 is not None and fl is not None:
        q = ours1 / fl
        head.append(f"1-light Phong vs the fill-rate floor (constant colour, the same geometry, format and readback): "
                    f"{ours1:.1f} ms vs {fl:.1f} ms -> {q:.2f}x the floor")
        ratios["phong1_over_fill_floor"] = q
    else:
        head.append("1-light Phong vs the fill-rate floor: not measured")
        ratios["phong1_over_fill_floor"] = None
    ratio("gouraud_vs_mesa_gl", "Gouraud vs Mesa GL without face culling, both rgba8 into uint8", "ours gouraud 8-bit",
          "Mesa GL", info, "GL draws every back face, twice our triangles")
    ratio("gouraud_vs_mesa_gl_f32", "Gouraud vs Mesa GL without face culling, ours reading back rgba32float",
          "ours gouraud", "Mesa GL", info, "4x GL's bytes, and GL draws the back faces")
    if med("ours gouraud 8-bit as float32") is not None:
        ratio("gouraud_vs_mesa_gl_8bit_float32", "Gouraud vs Mesa GL without face culling, ours 8-bit delivered as "
              "float32", "ours gouraud 8-bit as float32", "Mesa GL", info, "GL's frame stays uint8")
    ratio("phong_vs_pygfx_f32", "Phong vs pygfx, ours reading back rgba32float", "ours phong", "pygfx", info,
          "4x pygfx's bytes")
    if med("ours phong 8-bit, uniform loads") is not None:
        ratio("phong_vs_pygfx_uniform_loads", "Phong vs pygfx, ours without flat varyings (uniform loads per "
              "fragment)", "ours phong 8-bit, uniform loads", "pygfx", info, "a slower variant of ours")
    if med("pygfx (defaults)") is not None:
        ratio("phong_vs_pygfx_defaults", "Phong vs pygfx defaults (2x2 SSAA + DDAA)", "ours phong", "pygfx (defaults)",
              info, "pygfx shades 4x the pixels")
    spec, allf = med("ours phong 1 light specialised"), med("ours phong 1 light all-features")
    if spec is not None and allf is not None:
        g = allf / spec
        info.append(f"specialisation gain, 1 point light, Phong: all-features {allf:.1f} ms vs specialised {spec:.1f} ms "
                    f"-> {g:.2f}x ({100 * (1 - spec / allf):+.1f} % time saved)  [informative]")
        ratios["specialisation_gain"] = g
    npr = med("NumPy float64 reference")
    if npr is not None and med("ours phong") is not None:
        ratios["numpy_reference_over_ours_phong"] = npr / med("ours phong")
        info.append(f"NumPy float64 reference (reshade, 1 run): {npr / 1e3:.2f} s per frame = "
                    f"{npr / med('ours phong'):.0f}x our Phong frame  [informative]")
    lines = ["headline (equal work: the same triangles, pixels and delivered format):"] + ["  " + x for x in head]
    lines += ["informative (unequal work or variants of ours):"] + ["  " + x for x in info]
    return lines, ratios
