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


def _ratio_line(what, ours_name, ours, peer_name, peer, target):
    """A ratio's line (ours against a peer, medians, and whether the target is met) and the ratio."""
    if ours is None or peer is None:
        return f"{what}: not measured ({ours_name if ours is None else peer_name} missing)", None
    ratio = peer / ours
    met = ratio >= target
    return (f"{what}: {ours_name} {ours:.1f} ms vs {peer_name} {peer:.1f} ms (medians) -> "
            f"{ratio:.2f}x {'faster' if ratio >= 1 else 'slower (' + f'{1 / ratio:.2f}x' + ')'}; "
            f"target >= {target}x: {'met' if met else 'MISSED'}", ratio)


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
}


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


def _add_ours(lineup: Lineup, bench: Bench, base: Config) -> None:
    """Our contestants: the bench frame per mode, 8-bit and float32 deliveries, 1 light specialised or not."""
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


def _add_pygfx(lineup: Lineup, scene, out: dict, log) -> None:
    """pygfx at our pixel count (interleaved), and at its defaults (timed apart, informative)."""
    from wgpu_illum.bench import peers
    for key, kw in (("pygfx", {"pixel_scale": 1, "ppaa": "none"}), ("pygfx (defaults)", {"pixel_scale": 2, "ppaa": "default"})):
        try:
            p = peers.PygfxPeer(scene, **kw)
        except Exception as e:   # noqa: BLE001 - a broken peer must not stop the bench
            _unavailable(out, key, e, log)
            break
        lineup.peers[key] = p
        (lineup.contestants if key == "pygfx" else lineup.side)[key] = p.frame
        lineup.meta[key] = {"settings": p.settings, "adapter": p.adapter,
                            "what": "MeshPhongMaterial, PointLight + SpotLight, offscreen, draw + readback (uint8)"}


def _add_mesa_gl(lineup: Lineup, scene, out: dict, log) -> None:
    """Mesa's fixed-function GL, drawing every face, and with GL_CULL_FACE where we cull."""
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
    except Exception as e:   # noqa: BLE001 - a broken peer must not stop the bench
        _unavailable(out, "Mesa GL", e, log)


def _time_groups(lineup: Lineup, opts, log) -> dict:
    """Wall ms per contestant: each group of :data:`PEER_GROUPS` in its own interleaved rounds, then
    the informative ones apart, briefly."""
    times = {}
    for group, names in PEER_GROUPS.items():
        members = {n: lineup.contestants[n] for n in names if n in lineup.contestants}
        if not members:
            continue
        log(f"head to head, {group}: {', '.join(members)}; {opts.rounds} interleaved rounds after {opts.warmup} warm-up")
        times.update(head_to_head(members, opts.rounds, opts.warmup, progress=log if opts.verbose else None,
                                  seed=opts.seed))
        for n in members:
            lineup.meta.setdefault(n, {})["group"] = group
    for name, fn in lineup.side.items():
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
    _add_ours(lineup, bench, base)
    floor = None
    if "floor" in which:
        floor = FillFloor(bench.ctx, base.scene(), base.format)
        lineup.contestants["fill floor"] = lambda: floor.frame()
        lineup.meta["fill floor"] = {"what": f"constant colour, same geometry, depth-tested, {base.format}, + readback"}
    if "pygfx" in which:
        _add_pygfx(lineup, bench.scene(base.replace(shading="phong")), out, log)
    if "gl" in which:
        _add_mesa_gl(lineup, bench.scene(base.replace(shading="gouraud")), out, log)
    for name, ms in _time_groups(lineup, o, log).items():
        out["contestants"][name] = dict(lineup.meta.get(name, {}), wall_ms=summarize(ms))
    if floor is not None and "timestamp-query" in bench.ctx.features:
        g = [floor.frame(gpu_timing=True)[1] for _ in range(o.gpu_frames)]
        out["contestants"]["fill floor"]["gpu_ms"] = float(np.median(g))
    if errors:
        _peer_errors(out, lineup, bench, base, which, gt.get(base))
    for p in lineup.peers.values():
        p.close()
    return out


def peer_ratios(peer_out: dict) -> tuple[list, dict]:
    """The ratios of the head-to-head against the issue's targets: printed lines and name -> ratio."""
    c = peer_out["contestants"]

    def med(name):
        return c[name]["wall_ms"]["median"] if name in c and c[name]["wall_ms"]["n"] else None

    lines, ratios = [], {}
    s, r = _ratio_line("Phong vs pygfx (same pixel count, both 8-bit readback into uint8)", "ours phong 8-bit",
                       med("ours phong 8-bit"), "pygfx", med("pygfx"), 3.0)
    lines.append(s)
    ratios["phong_vs_pygfx"] = r
    s, r = _ratio_line("Phong vs pygfx, ours reading back rgba32float", "ours phong", med("ours phong"), "pygfx",
                       med("pygfx"), 3.0)
    lines.append(s)
    ratios["phong_vs_pygfx_f32"] = r
    if med("ours phong 8-bit, uniform loads") is not None:
        s, r = _ratio_line("Phong vs pygfx, ours without flat varyings (uniform loads per fragment)",
                           "ours phong 8-bit, uniform loads", med("ours phong 8-bit, uniform loads"), "pygfx",
                           med("pygfx"), 3.0)
        lines.append(s + "  [informative]")
        ratios["phong_vs_pygfx_uniform_loads"] = r
    if med("pygfx (defaults)") is not None:
        s, r = _ratio_line("Phong vs pygfx defaults (2x2 SSAA + DDAA)", "ours phong", med("ours phong"),
                           "pygfx (defaults)", med("pygfx (defaults)"), 3.0)
        lines.append(s + "  [informative: pygfx shades 4x the pixels]")
        ratios["phong_vs_pygfx_defaults"] = r
    s, r = _ratio_line("Gouraud vs Mesa GL fixed-function", "ours gouraud", med("ours gouraud"), "Mesa GL",
                       med("Mesa GL"), 1.5)
    lines.append(s + "  [ours reads back rgba32float, 4x GL's bytes]")
    ratios["gouraud_vs_mesa_gl_f32"] = r
    s, r = _ratio_line("Gouraud vs Mesa GL, both 8-bit readback into uint8", "ours gouraud 8-bit",
                       med("ours gouraud 8-bit"), "Mesa GL", med("Mesa GL"), 1.5)
    lines.append(s)
    ratios["gouraud_vs_mesa_gl"] = r
    if med("ours gouraud 8-bit as float32") is not None:
        s, r = _ratio_line("Gouraud vs Mesa GL, ours 8-bit delivered as float32", "ours gouraud 8-bit as float32",
                           med("ours gouraud 8-bit as float32"), "Mesa GL", med("Mesa GL"), 1.5)
        lines.append(s + "  [informative: GL's frame stays uint8]")
        ratios["gouraud_vs_mesa_gl_8bit_float32"] = r
    if med("Mesa GL (cull)") is not None:
        s, r = _ratio_line("Gouraud vs Mesa GL with GL_CULL_FACE (the same triangles), 8-bit", "ours gouraud 8-bit",
                           med("ours gouraud 8-bit"), "Mesa GL (cull)", med("Mesa GL (cull)"), 1.5)
        lines.append(s + "  [informative: GL culls nothing unless asked]")
        ratios["gouraud_vs_mesa_gl_cull"] = r
    ours1, fl = med("ours phong 1 light"), med("fill floor")
    if ours1 is not None and fl is not None:
        q = ours1 / fl
        lines.append(f"1-light Phong vs fill-rate floor (constant colour + readback): {ours1:.1f} ms vs {fl:.1f} ms "
                     f"-> {q:.2f}x the floor; target <= 2x: {'met' if q <= 2 else 'MISSED'}")
        ratios["phong1_over_fill_floor"] = q
    else:
        lines.append("1-light Phong vs fill-rate floor: not measured")
        ratios["phong1_over_fill_floor"] = None
    spec, allf = med("ours phong 1 light specialised"), med("ours phong 1 light all-features")
    if spec is not None and allf is not None:
        g = allf / spec
        lines.append(f"specialisation gain, 1 point light, Phong: all-features {allf:.1f} ms vs specialised {spec:.1f} ms "
                     f"-> {g:.2f}x ({100 * (1 - spec / allf):+.1f} % time saved)")
        ratios["specialisation_gain"] = g
    npr = med("NumPy float64 reference")
    if npr is not None and med("ours phong") is not None:
        ratios["numpy_reference_over_ours_phong"] = npr / med("ours phong")
        lines.append(f"NumPy float64 reference (reshade, 1 run): {npr / 1e3:.2f} s per frame = "
                     f"{npr / med('ours phong'):.0f}x our Phong frame")
    return lines, ratios
