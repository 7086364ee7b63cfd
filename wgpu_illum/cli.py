"""The ``wgpu-illum`` command.

    wgpu-illum render SCENE -o OUT.png|OUT.exr [--size WxH] [--shading MODE] [--samples N]
    wgpu-illum info

Bad input (missing file, unknown field, value out of range, unsupported format) prints one line
``wgpu-illum: error: FILE: FIELD: what is allowed`` and exits with status 2, before any GPU work.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

from .errors import GPUError, InputError, NoAdapterError
from .scene import SHADING_MODES


def _size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"([0-9]+)x([0-9]+)", text.strip().lower())
    if not m:
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 800x600 (got {text!r})")
    w, h = int(m.group(1)), int(m.group(2))
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise argparse.ArgumentTypeError(f"width and height must be in [1, 16384] (got {text!r})")
    return w, h


class _Parser(argparse.ArgumentParser):
    def error(self, message):          # one line, status 2 (argparse's own usage text is noise here)
        self.exit(2, f"wgpu-illum: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="wgpu-illum", description="Classic illumination models on WGSL passes (wgpu, lavapipe).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("render", help="render a scene file to PNG or EXR")
    r.add_argument("scene", help="scene file (.toml or .json), see docs/scene-format.md")
    r.add_argument("-o", "--output", required=True, help="output image (.png: 8-bit sRGB; .exr: linear float)")
    r.add_argument("--size", type=_size, help="override output size, WxH")
    r.add_argument("--shading", choices=SHADING_MODES, help="override every object's shading mode")
    r.add_argument("--samples", type=int, choices=(1, 4), help="MSAA samples")
    r.add_argument("--quiet", action="store_true", help="print only the output path")
    i = sub.add_parser("info", help="adapter, backend and limits")
    i.add_argument("--json", action="store_true", help="print as JSON")
    return p


def cmd_render(args) -> int:
    from .output import check_output_path, write_image
    from .plan import MeshCache, make_plan
    from .renderer import Renderer
    from .scene import load_scene

    t0 = time.perf_counter()
    check_output_path(args.output)                      # before any GPU work
    scene = load_scene(args.scene)
    w, h = args.size if args.size else (None, None)
    scene = scene.with_overrides(width=w, height=h, shading=args.shading, samples=args.samples)
    meshes = MeshCache()
    make_plan(scene, meshes)                            # loads and checks every mesh before any GPU work
    renderer = Renderer(meshes=meshes)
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


def cmd_info(args) -> int:
    from .gpu import Context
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


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return {"render": cmd_render, "info": cmd_info}[args.command](args)
    except InputError as e:
        print(f"wgpu-illum: error: {e}", file=sys.stderr)
        return 2
    except NoAdapterError as e:
        print(f"wgpu-illum: error: {e}", file=sys.stderr)
        return 3
    except GPUError as e:
        print(f"wgpu-illum: error: {str(e).splitlines()[0]}", file=sys.stderr)
        return 4
    except OSError as e:
        print(f"wgpu-illum: error: {e}", file=sys.stderr)
        return 5


if __name__ == "__main__":
    sys.exit(main())
