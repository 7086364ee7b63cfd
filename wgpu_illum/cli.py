"""The ``wgpu-illum`` command.

    wgpu-illum render SCENE -o OUT.png|OUT.exr [--size WxH] [--shading MODE] [--samples N] [--camera C] [--method M]
    wgpu-illum batch SWEEP -o DIR [--workers N] [--ray auto|ADDRESS] [--resume]
    wgpu-illum export SCENE -o OUT.glb
    wgpu-illum bake SCENE -o DIR [--bounces N|converge] [--resolution TEXELS_PER_UNIT] [--time-limit S]
    wgpu-illum info

Bad input (missing file, unknown field, value out of range, unsupported format) prints one line
``wgpu-illum: error: FILE: FIELD: what is allowed`` and exits with status 2, before any GPU work.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from wgpu_illum.core.errors import GPUError, InputError, NoAdapterError
from wgpu_illum.core.text import size_argument
from wgpu_illum.scene.declaration import RENDER_METHODS, SHADING_MODES




def _bounces(text: str):
    if text == "converge":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 64] or 'converge' (got {text!r})") from None


class _Parser(argparse.ArgumentParser):
    def error(self, message):          # one line, status 2 (argparse's own usage text is noise here)
        self.exit(2, f"wgpu-illum: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="wgpu-illum", description="Classic illumination models on WGSL passes (wgpu, lavapipe).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("render", help="render a scene file to PNG or EXR")
    r.add_argument("scene", help="scene file (.toml or .json, see docs/scene-format.md; or .gltf / .glb, see docs/gltf.md)")
    r.add_argument("-o", "--output", required=True, help="output image (.png: 8-bit sRGB; .exr: linear float)")
    r.add_argument("--size", type=size_argument, help="override output size, WxH")
    r.add_argument("--shading", choices=SHADING_MODES, help="override every object's shading mode")
    r.add_argument("--samples", type=int, choices=(1, 4), help="MSAA samples")
    r.add_argument("--method", choices=RENDER_METHODS, help="override the scene's method: the rasteriser or the "
                   "Whitted ray tracer")
    r.add_argument("--quiet", action="store_true", help="print only the output path")
    r.add_argument("--restrict-paths", action="store_true",
                   help="refuse mesh and texture paths that resolve outside the scene file's folder "
                        "(for services rendering scenes they did not write)")
    r.add_argument("--camera", metavar="NAME|INDEX", help="a .gltf / .glb scene's camera (default: its first; "
                   "without cameras the view frames the scene)")
    x = sub.add_parser("export", help="write a scene as glTF (.glb): meshes, transforms, camera, lights, materials")
    x.add_argument("scene", help="scene file (.toml, .json, .gltf or .glb)")
    x.add_argument("-o", "--output", required=True, help="output .glb")
    x.add_argument("--restrict-paths", action="store_true", help="as for render")
    sub.add_parser("schema", help="print the JSON Schema of scene files (for editors), see docs/scene-format.md")
    b = sub.add_parser("bake", help="bake light maps by radiosity (the scene's lights and emissive surfaces) "
                       "into DIR, with DIR/baked.toml using them")
    b.add_argument("scene", help="scene file (.toml or .json); its [bake] table holds the defaults")
    b.add_argument("-o", "--output", required=True, help="output folder (light maps lightmap_NNN.exr, baked.toml)")
    b.add_argument("--bounces", type=_bounces, help="interreflection steps (0 to 64), or 'converge' (until the residual)")
    b.add_argument("--resolution", type=float, help="light-map texels per scene unit")
    b.add_argument("--rays", type=int, help="gathering rays per texel (16 to 4096)")
    b.add_argument("--time-limit", type=float, help="seconds: stop with the best maps so far")
    b.add_argument("--quiet", action="store_true", help="print only the baked scene's path")
    i = sub.add_parser("info", help="adapter, backend and limits")
    i.add_argument("--json", action="store_true", help="print as JSON")
    m = sub.add_parser("model-check", help="GPU model vs float64 twin on random shading points, per term")
    m.add_argument("--points", type=int, default=100_000, help="points per viewer mode (default 100000)")
    m.add_argument("--seed", type=int, default=0)
    c = sub.add_parser("check", help="render a scene and compare every pixel with the float64 image reference")
    c.add_argument("scene")
    c.add_argument("--size", type=size_argument)
    c.add_argument("--shading", choices=SHADING_MODES)
    c.add_argument("--heatmap", help="write err/bound per pixel as a PNG heat map here (log scale: "
                   "dark blue 1e-4, green 1e-2, red 1 = the bound, white above it)")
    k = sub.add_parser("conform", help="conformance report: terms, images, hard cases, precision vs distance")
    k.add_argument("scenes", nargs="*", help="scene files to check (default: the built-in suite)")
    k.add_argument("--suite", choices=("default", "hard", "raytrace", "radiosity", "all", "none"), default=None,
                   help="built-in suite: default (feature scenes x shading modes), hard (hard cases), raytrace "
                        "(ray casting against Embree and watertightness; the ray tracer: depth 0 against the "
                        "raster image, deeper against its twin), radiosity (the baker's twin against closed forms, the GPU "
                        "bake against the twin; on its own), all; "
                        "default: 'all' without scene files, 'none' with them")
    k.add_argument("--rays", type=int, default=1_000_000, help="random rays of the raytrace suite (default 10^6)")
    k.add_argument("--points", type=int, default=100_000, help="random shading points per viewer mode (0: skip)")
    k.add_argument("--precision", action=argparse.BooleanOptionalAction, default=None,
                   help="precision-vs-distance table and plot (default: on with the built-in suite)")
    k.add_argument("--size", type=size_argument, help="image size of the built-in and given scenes")
    k.add_argument("--out", default="out/conform", help="report folder (report.json, report.md, heatmaps/)")
    t = sub.add_parser("time", help="ms per frame (render + readback) per shading mode, median of N after warm-up")
    t.add_argument("scene")
    t.add_argument("--size", type=size_argument, default=(1024, 1024))
    t.add_argument("--frames", type=int, default=10)
    t.add_argument("--warmup", type=int, default=2)
    t.add_argument("--shading", choices=SHADING_MODES, action="append",
                   help="mode(s) to time (default: the scene as written, then each mode for every object)")
    from wgpu_illum.bench import run as bench
    bench.register(sub)
    from wgpu_illum.batch import command as batch
    batch.register(sub)
    return p


def cmd_model_check(args) -> int:
    from wgpu_illum.conform import modelcheck
    if args.points < 1:
        raise InputError("<command line>", "--points", f"must be >= 1 (got {args.points})")
    t0 = time.perf_counter()
    results, nonfinite = modelcheck.run(args.points, args.seed)
    print(modelcheck.format_table(results))
    bad = sum(s.violations for stats in results.values() for s in stats)
    print(f"\n{2 * args.points} points, {bad} over their bound, {nonfinite} NaN/Inf outputs "
          f"({time.perf_counter() - t0:.1f} s); bounds: wgpu_illum/reference/bounds.py")
    return 0 if bad == 0 and nonfinite == 0 else 1


def cmd_check(args) -> int:
    import numpy as np
    from wgpu_illum.images.write import write_image
    from wgpu_illum.reference.image import edge_mask, reshade
    from wgpu_illum.gpu.renderer import Renderer
    from wgpu_illum.scene.files import load_scene
    if args.heatmap:
        from wgpu_illum.images.write import check_output_path
        check_output_path(args.heatmap)
    scene = load_scene(args.scene)
    w, h = args.size if args.size else (None, None)
    scene = scene.with_overrides(width=w, height=h, shading=args.shading, samples=1)
    res = Renderer().render_frame(scene, visibility=True)
    ref, bound, covered = reshade(res.plan, res.visibility)
    err = np.abs(res.color[..., :3].astype(np.float64) - ref)
    ratio = np.where(covered[..., None], err / np.maximum(bound, 1e-300), 0.0)
    edges = edge_mask(res.visibility) & covered
    print(f"{'object':24} {'shading':8} {'pixels':>8} {'max abs err':>12} {'max rel err':>12} {'max err/bound':>14} {'over':>5}")
    worst_all = 0
    for obj in res.plan.objects:
        sel = res.visibility[..., 0] == obj.index + 1
        if not sel.any():
            continue
        e, r, q = err[sel], np.abs(ref[sel]), ratio[sel]
        rel = np.where(r > 1e-3 * r.max(), e / np.maximum(r, 1e-300), 0.0)
        worst_all = max(worst_all, q.max())
        print(f"{obj.name[:24]:24} {obj.shading:8} {int(sel.sum()):8d} {e.max():12.3e} {rel.max():12.3e} "
              f"{q.max():14.4f} {int((q > 1).any(-1).sum()):5d}")
    if res.plan.background_env is not None:       # the environment as background: against its twin
        bg_bad = int((err[~covered] > bound[~covered]).any(-1).sum())
    else:
        bg_bad = int((res.color[~covered][:, :3] != np.float32(res.plan.background[:3])).any(-1).sum())
    print(f"covered {int(covered.sum())} px, of which {int(edges.sum())} on face/object edges; "
          f"background pixels off: {bg_bad}")
    if args.heatmap:
        from wgpu_illum.conform.report import heatmap_rgba
        print(write_image(args.heatmap, heatmap_rgba(ratio.max(-1), covered)))
    ok = worst_all <= 1 and bg_bad == 0
    print(f"check: {'PASS' if ok else 'FAIL'}: worst err/bound {worst_all:.4g} (at most 1), "
          f"{bg_bad} background pixels off (none allowed)")
    return 0 if ok else 1


def cmd_conform(args) -> int:
    from pathlib import Path

    from wgpu_illum.conform import hardcases, precision
    from wgpu_illum.conform import report as R
    from wgpu_illum.conform import suites as C
    from wgpu_illum.gpu.renderer import Renderer
    if args.points < 0:
        raise InputError("<command line>", "--points", f"must be >= 0 (got {args.points})")
    suite = args.suite or ("none" if args.scenes else "all")
    out = Path(args.out)
    if suite == "radiosity":
        return _conform_radiosity(out)
    if suite in ("raytrace", "all") and args.rays < 1:
        raise InputError("<command line>", "--rays", f"must be >= 1 (got {args.rays})")
    cases = C.scene_cases(args.scenes, args.size)            # loads and validates before GPU work
    if suite in ("default", "all"):
        cases += C.default_suite(args.size or (128, 96))
    log = lambda m: print(m, file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    renderer = Renderer()
    out.mkdir(parents=True, exist_ok=True)
    report = C.run(cases, out, points=args.points, renderer=renderer, progress=log)
    if suite in ("hard", "all"):
        results, _ = hardcases.run(out / "hard-meshes", renderer=renderer, progress=log)
        report.extra["hard cases"] = hardcases.format_table(results)
        report.extra["hard_cases"] = [dict(vars(r), ok=r.ok) for r in results]
        n_bad = sum(not r.ok for r in results)
        nonfinite = sum(r.nonfinite for r in results)
        report.extra["hard case summary"] = (f"{len(results)} cases, {sum(r.values for r in results)} values, "
                                             f"{nonfinite} NaN/Inf, {n_bad} failed; worst err/bound "
                                             f"{max(r.worst_ratio for r in results):.3f} "
                                             f"({max(results, key=lambda r: r.worst_ratio).name})")
    if suite in ("raytrace", "all"):
        from wgpu_illum.conform import raycast
        from wgpu_illum.conform.raytrace import run as raytrace_run
        from wgpu_illum.gpu.context import Context
        casts = raycast.run(Context.default(), rays=args.rays, progress=log)
        report.extra["ray casting against Embree"] = raycast.format_table(casts)
        report.extra["ray_casting"] = [dict(vars(c), ok=c.ok) for c in casts]
        report.extra["raytrace"], rt_ok = raytrace_run(renderer, progress=log)
        from wgpu_illum.conform import rt_hard            # light on a surface, terminator, critical angle
        hard_lines, hard_ok = rt_hard.run(renderer, progress=log)
        report.extra["raytrace hard cases"] = "\n".join(hard_lines)
        report.extra["raytrace_ok"] = rt_ok and hard_ok and all(c.ok for c in casts)
    if args.precision or (args.precision is None and suite in ("default", "all")):
        rows = precision.run(renderer, progress=log)
        report.extra["precision vs distance"] = precision.format_table(rows)
        report.extra["precision"] = rows
        png = precision.plot(rows, out / "precision.png")
        report.extra["precision plot"] = png or "(matplotlib not installed: pip install matplotlib)"
    hard_ok = all(r["ok"] for r in report.extra.get("hard_cases", [])) and report.extra.get("raytrace_ok", True)
    report.extra["result"] = "conforms" if report.ok and hard_ok else "BOUND VIOLATED"
    R.write_report(report, out)
    if report.terms:
        print(R.format_terms(report))
    if report.images:
        print(R.format_images(report))
    for k, v in report.extra.items():
        if isinstance(v, str):
            print(f"\n{k}: {v}" if "\n" not in v else f"\n{k}:\n{v}")
    print(f"\n({time.perf_counter() - t0:.0f} s) report: {out / 'report.md'}, {out / 'report.json'}, "
          f"heat maps in {out / 'heatmaps'}")
    return 0 if report.ok and hard_ok else 1


def _conform_radiosity(out) -> int:
    from wgpu_illum.gpu.context import Context
    from wgpu_illum.radiosity import checks
    t0 = time.perf_counter()
    cases = checks.cases(Context.default(), progress=lambda m: print(m, file=sys.stderr, flush=True))
    table = "\n".join(f"{c['name']:52s} error {c['error']:10.3g}  bound {c['bound']:10.3g}  "
                      f"{'ok' if c['ok'] else 'FAILED'}" for c in cases)
    return _suite_report(out, "radiosity", "Radiosity conformance", table, cases, t0)


def _suite_report(out, stem: str, title: str, table: str, cases: list[dict], t0: float) -> int:
    """A suite's OUT/STEM.md and OUT/STEM.json (every case with its ok) and its table; status 1
    when a case failed."""
    import json
    ok = all(c["ok"] for c in cases)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.json").write_text(json.dumps(cases, indent=1))
    (out / f"{stem}.md").write_text(f"# {title}\n\n```\n{table}\n```\n\nresult: {'conforms' if ok else 'FAILED'}\n")
    print(table)
    print(f"\nresult: {'conforms' if ok else 'FAILED'} ({time.perf_counter() - t0:.0f} s) report: "
          f"{out / (stem + '.md')}, {out / (stem + '.json')}")
    return 0 if ok else 1


def cmd_time(args) -> int:
    import numpy as np
    from wgpu_illum.gpu.renderer import Renderer
    from wgpu_illum.scene.files import load_scene
    scene = load_scene(args.scene).with_overrides(width=args.size[0], height=args.size[1])
    r = Renderer()
    modes = args.shading or [None, "flat", "gouraud", "phong"]
    print(f"{scene.output.width}x{scene.output.height}, {args.frames} frames after {args.warmup} warm-up, "
          f"render + readback into NumPy, on {r.ctx.adapter.summary}")
    print(f"{'shading':10} {'median ms':>10} {'min':>8} {'max':>8}")
    for mode in modes:
        s = scene.with_overrides(shading=mode) if mode else scene
        for _ in range(args.warmup):
            r.render(s)
        ts = []
        for _ in range(args.frames):
            t0 = time.perf_counter()
            r.render(s)
            ts.append(1e3 * (time.perf_counter() - t0))
        print(f"{mode or 'as written':10} {np.median(ts):10.1f} {min(ts):8.1f} {max(ts):8.1f}")
    return 0


def cmd_render(args) -> int:
    from wgpu_illum.images.write import check_output_path, write_image
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    from wgpu_illum.gpu.renderer import Renderer
    from wgpu_illum.scene.files import load_scene

    t0 = time.perf_counter()
    check_output_path(args.output)                      # before any GPU work
    scene = load_scene(args.scene, restrict_paths=args.restrict_paths, camera=args.camera)
    for line in scene.warnings:                         # what a glTF import did not use, one line each
        print(f"wgpu-illum: warning: {line}", file=sys.stderr)
    if not scene.objects:                               # legal, and almost always a mistake: say so
        print(f"wgpu-illum: warning: {args.scene}: the scene has no objects; the image is the background only",
              file=sys.stderr)
    w, h = args.size if args.size else (None, None)
    scene = scene.with_overrides(width=w, height=h, shading=args.shading, samples=args.samples, method=args.method)
    assets = AssetCache()
    make_plan(scene, assets)                            # loads and checks every file before any GPU work
    renderer = Renderer(assets=assets)
    t1 = time.perf_counter()
    res = renderer.render_frame(scene)
    t2 = time.perf_counter()
    out = write_image(args.output, res.color)
    t3 = time.perf_counter()
    if not args.quiet:
        print(f"rendered {scene.output.width}x{scene.output.height} in {1e3 * (t2 - t1):.0f} ms "
              f"(device {1e3 * (t1 - t0):.0f} ms, write {1e3 * (t3 - t2):.0f} ms) on "
              f"{renderer.ctx.adapter.summary}", file=sys.stderr)
    print(out)
    return 0


def cmd_export(args) -> int:
    from wgpu_illum.plan.gltf_export import export_gltf
    from wgpu_illum.scene.files import load_scene

    if not args.output.lower().endswith(".glb"):
        raise InputError("<command line>", "-o", f"must name a .glb file (got {args.output!r})")
    scene = load_scene(args.scene, restrict_paths=args.restrict_paths)
    for line in scene.warnings + export_gltf(scene, args.output):
        print(f"wgpu-illum: warning: {line}", file=sys.stderr)
    print(args.output)
    return 0


def cmd_bake(args) -> int:
    from wgpu_illum.radiosity.run import bake
    from wgpu_illum.scene.files import load_scene

    scene = load_scene(args.scene)
    progress = None if args.quiet else _BakeProgress()
    report = bake(scene, args.output, bounces=args.bounces, resolution=args.resolution, rays=args.rays,
                  time_limit=args.time_limit, progress=progress)
    if not args.quiet:
        progress.done()
        print(report.summary(), file=sys.stderr)
    print(report.scene_path)
    return 0


class _BakeProgress:
    """One status line on stderr (rewritten in place on a terminal): rays cast, bounces, residual, time."""

    def __init__(self):
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.last = ""

    def __call__(self, stage, done, total, residual):
        res = f", residual {residual:.2e}" if residual is not None else ""
        what = "rays per texel" if stage == "rays" else "bounces"
        self.last = f"bake: {what} {done}/{total}{res}, {time.perf_counter() - self.t0:.1f} s"
        if self.tty:
            print("\r" + self.last.ljust(72), end="", file=sys.stderr, flush=True)
        elif stage == "bounce" or done == total:
            print(self.last, file=sys.stderr)

    def done(self):
        if self.tty and self.last:
            print(file=sys.stderr)


def cmd_info(args) -> int:
    from wgpu_illum.gpu.context import Context
    info = Context.default().info()
    if args.json:
        print(json.dumps(info, indent=2, default=str))
        return 0
    print(f"adapter:  {info['adapter']} ({info['adapter_type']})")
    print(f"backend:  {info['backend']}")
    print(f"vendor:   {info['vendor']}  {info['description']}")
    print(f"features: {', '.join(info['features'])}")
    print("limits:")
    for k in sorted(info["limits"]):
        print(f"  {k}: {info['limits'][k]}")
    return 0


def cmd_schema(args) -> int:
    from wgpu_illum.scene.schema import json_schema
    print(json.dumps(json_schema(), indent=2))
    return 0


# exit status per error kind (README: "Exit statuses")
EXIT_CODES = ((InputError, 2), (NoAdapterError, 3), (GPUError, 4), (OSError, 5))


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        if args.command in ("bench", "batch"):
            return args.func(args)
        return {"render": cmd_render, "info": cmd_info, "model-check": cmd_model_check, "check": cmd_check,
                "time": cmd_time, "conform": cmd_conform, "schema": cmd_schema, "export": cmd_export,
                "bake": cmd_bake}[args.command](args)
    except (InputError, NoAdapterError, GPUError, OSError) as e:
        status = next(code for kind, code in EXIT_CODES if isinstance(e, kind))
        print(f"wgpu-illum: error: {str(e).splitlines()[0] if str(e) else type(e).__name__}", file=sys.stderr)
        return status
    except KeyboardInterrupt:                # Ctrl-C: one line, the shell's status for SIGINT
        print("wgpu-illum: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
