"""``wgpu-illum batch``: a sweep file's frames into a folder.

    wgpu-illum batch SWEEP -o DIR [--workers N] [--ray auto|ADDRESS] [--resume] [--video OUT.mp4]
                     [--fps F] [--contact-sheet OUT.png]

The sweep is read and every frame's scene checked first (a bad sweep: one line, status 2, nothing
rendered).  Then ``DIR/frame_000000.png`` (or .exr) ... and ``DIR/manifest.jsonl``, with a progress
line on stderr; at the end one summary line on stderr and, on stdout, the video and the contact
sheet (when asked for: batch/assemble.py), then the folder.  A frame that failed
on bad input fails the batch (status 2) naming it, with every other frame kept.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path


def register(sub) -> None:
    b = sub.add_parser("batch", help="render a sweep file's frames into a folder (local workers or a Ray cluster)")
    b.add_argument("sweep", help="sweep file (.toml or .json): a base scene and what varies, see README")
    b.add_argument("-o", "--output", required=True, help="the folder for frame_NNNNNN.png|exr and manifest.jsonl")
    b.add_argument("--workers", type=int, default=None,
                   help="worker processes, each with its own device (default 1: lavapipe uses every core "
                        "for one frame already); with --ray, the number of actors (default: one per GPU, "
                        "or per 4 CPUs, of the cluster)")
    b.add_argument("--ray", metavar="auto|ADDRESS", default=None,
                   help="run on a Ray cluster: 'auto' (the running one, else a local one) or its address "
                        "(needs the ray extra: pip install 'wgpu-illum[ray]')")
    b.add_argument("--resume", action="store_true",
                   help="keep the frames whose file matches its manifest line (hash and frame), render the rest")
    b.add_argument("--video", metavar="OUT.mp4", help="also an H.264 MP4 of the frames, in frame order "
                   "(needs the video extra: pip install 'wgpu-illum[video]')")
    b.add_argument("--fps", type=float, default=30.0, help="the video's frames per second (default 30)")
    b.add_argument("--contact-sheet", metavar="OUT.png", help="also the frames side by side in one PNG")
    b.add_argument("--quiet", action="store_true", help="no progress line, only the folder on stdout")
    b.add_argument("--restrict-paths", action="store_true",
                   help="refuse mesh and texture paths outside the scene file's folder")
    b.set_defaults(func=cmd_batch)


def cmd_batch(args) -> int:
    from wgpu_illum.batch.assemble import check_video_path, contact_sheet, write_video
    from wgpu_illum.batch.run import make_executor, run_batch
    from wgpu_illum.images.write import check_output_path
    from wgpu_illum.batch.sweep import load_sweep
    from wgpu_illum.core.errors import InputError

    if args.workers is not None and not 1 <= args.workers <= 256:
        raise InputError(None, "--workers", f"must be in [1, 256] (got {args.workers})")
    if args.video:
        check_video_path(args.video)                     # before any frame renders
    if args.contact_sheet:
        check_output_path(args.contact_sheet)
    sweep = load_sweep(args.sweep, restrict_paths=args.restrict_paths)
    t0 = time.perf_counter()
    executor = make_executor(args.workers if args.workers is not None or args.ray else 1, args.ray)
    start_s = time.perf_counter() - t0                   # joining or starting a Ray cluster
    report = run_batch(sweep, args.output, executor=executor, resume=args.resume, progress=not args.quiet)
    if not args.quiet:
        first = f", the first after {report.first_frame_s:.2f} s" if report.first_frame_s is not None else ""
        kept = f" ({len(report.resumed)} kept by --resume)" if report.resumed else ""
        retried = f"; {len(report.retried)} retried after a worker died" if report.retried else ""
        rate = report.rendered / report.wall_s if report.wall_s > 0 else 0.0
        print(f"{report.rendered} of {report.total} frames rendered{kept} in {report.wall_s:.1f} s, "
              f"{rate:.1f} frames/s{first}{retried} ({executor.name}"
              + (f", {start_s:.1f} s to join the cluster before that)" if args.ray else ")"), file=sys.stderr)
    report.check(args.sweep)
    frames = [Path(args.output) / sweep.file_name(f.index) for f in sweep.frames]
    if args.video:
        print(write_video(frames, args.video, args.fps))
    if args.contact_sheet:
        print(contact_sheet(frames, args.contact_sheet))
    print(args.output)
    return 0
