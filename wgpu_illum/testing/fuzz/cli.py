"""The fuzzer's command line: ``python -m wgpu_illum.testing.fuzz --cases N [--seed S]`` (in worker
processes unless ``--no-isolate``; ``--worker`` is what the parent starts), or ``--table`` (the
named bad inputs' messages), or ``--longrun FRAMES``."""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from pathlib import Path

import wgpu_illum.testing.fuzz as package
from wgpu_illum.testing.fuzz.campaign import Stats, run
from wgpu_illum.testing.fuzz.isolate import MEMORY_LIMIT, supervise, work
from wgpu_illum.testing.fuzz.longrun import longrun
from wgpu_illum.testing.fuzz.named import bad_input_table
from wgpu_illum.testing.fuzz.runner import CASE_TIME_LIMIT
from wgpu_illum.testing.fuzz.shares import SHARES

__all__ = ["main"]


def build_parser() -> argparse.ArgumentParser:
    """The fuzzer's arguments."""
    p = argparse.ArgumentParser(prog="python -m wgpu_illum.testing.fuzz", description=package.__doc__.split("\n\n")[0])
    p.add_argument("--cases", type=int, default=1000, help="number of fuzz cases (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="hypothesis seed (default 0)")
    p.add_argument("--time-limit", type=float, default=CASE_TIME_LIMIT, help="seconds per case")
    p.add_argument("--save", help="write every crashing case into this folder (with --isolate: the cases "
                                        "that killed their worker, as they were laid out)")
    p.add_argument("--messages", type=int, default=0, metavar="K",
                   help="also print the K most frequent error messages (abstracted)")
    p.add_argument("--table", action="store_true",
                   help="instead of fuzzing: run the named bad inputs and print the message each gets")
    p.add_argument("--isolate", action=argparse.BooleanOptionalAction, default=True,
                   help="run the cases in worker processes, so a segfault, a native hang or a runaway "
                        "allocation is a recorded crash (default; --no-isolate: in this process)")
    p.add_argument("--memory-limit", type=float, default=MEMORY_LIMIT / 2**30, metavar="GIB",
                   help="with --isolate: a worker whose resident set passes this is killed and its case "
                        f"is a crash (default {MEMORY_LIMIT / 2**30:g})")
    p.add_argument("--families", help="comma-separated families to draw from (default all: "
                                      + ", ".join(f"{k} {v}%" for k, v in SHARES.items()) + ")")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--skip", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--workdir", help=argparse.SUPPRESS)
    p.add_argument("--draw-only", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--longrun", type=int, metavar="FRAMES",
                   help="instead of fuzzing: draw FRAMES frames with one Renderer, printing memory and "
                        "GPU object counts every 100 frames")
    return p


def print_table() -> int:
    """The named bad inputs and the message each gets, as a Markdown table; 1 where one crashed."""
    rows = bad_input_table()
    print("| input | outcome |\n|---|---|")
    for what, status, line in rows:
        print(f"| {what} | `{line.replace('|', '&#124;')}` |")
    return 0 if all(status in ("rendered", "rejected") for _, status, _ in rows) else 1


def print_longrun(frames: int) -> int:
    """Draw ``frames`` frames with one Renderer, then what grew after the warm-up."""
    samples = longrun(frames, out=lambda s: print(s, flush=True))
    first = next(s for s in samples if s["frame"] >= 50)
    last = samples[-1]
    print(f"rss growth after warm-up (frame {first['frame']} -> {last['frame']}): "
          f"{(last['rss'] - first['rss']) / 2**20:+.2f} MiB")
    changed = {k: (first["stats"][k], last["stats"][k]) for k in first["stats"]
               if k != "frames" and first["stats"][k] != last["stats"][k]}
    print("renderer.stats() changed after warm-up: " + (str(changed) if changed else "none"))
    nchanged = {k: (first["native"][k], last["native"][k]) for k in first["native"]
                if first["native"][k] != last["native"][k]}
    print("wgpu-native live objects changed after warm-up: " + (str(nchanged) if nchanged else "none"))
    return 0


def progress_printer(total: int, t0: float):
    """A ``progress(stats)`` for :func:`run`: each new crash on stderr as it happens, and a
    progress line at most once a second."""
    last = [0.0]
    reported = [0]

    def progress(stats: Stats):
        while reported[0] < len(stats.crashes):
            case, outcome = stats.crashes[reported[0]]
            reported[0] += 1
            print(f"\ncrash {reported[0]} at case {stats.tried}: {outcome.kind}: "
                  f"{outcome.detail.strip().splitlines()[-1][:300] if outcome.detail.strip() else ''}\n"
                  f"  case: {case.describe()[:400]}", file=sys.stderr, flush=True)
        now = time.perf_counter()
        if now - last[0] > 1.0 or stats.tried == total:
            last[0] = now
            rate = stats.tried / max(now - t0, 1e-9)
            print(f"\r[{stats.tried}/{total}] rendered {stats.rendered}  rejected "
                  f"{sum(stats.rejected.values())}  crashes {len(stats.crashes)}  ({rate:.1f} cases/s)   ",
                  end="", file=sys.stderr, flush=True)
    return progress


def save_crash(folder: Path, case, outcome) -> None:
    """A crashing case's scene, files and outcome into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"scene.{case.fmt}").write_bytes(case.text)
    for name, data in case.files.items():
        q = folder / name
        q.parent.mkdir(parents=True, exist_ok=True)
        q.write_bytes(data)
    (folder / "outcome.txt").write_text(f"{outcome}\n{case.describe()}\n")


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
    logging.getLogger("trimesh").setLevel(logging.ERROR)
    if args.table:
        return print_table()
    if args.longrun:
        return print_longrun(args.longrun)
    families = tuple(args.families.split(",")) if args.families else None
    if families and not set(families) <= set(SHARES):
        print(f"fuzz: --families: unknown {sorted(set(families) - set(SHARES))} (known: {', '.join(SHARES)})",
              file=sys.stderr)
        return 2
    if args.worker:
        return work(args.cases, args.seed, args.skip, time_limit=args.time_limit, workdir=args.workdir,
                    families=families, draw_only=args.draw_only)

    t0 = time.perf_counter()
    progress = progress_printer(args.cases, t0)
    if args.isolate:
        stats = supervise(args.cases, args.seed, time_limit=args.time_limit, families=families,
                          memory_limit=int(args.memory_limit * 2**30), progress=progress, save=args.save)
    else:
        stats = run(args.cases, args.seed, time_limit=args.time_limit, progress=progress, families=families)
    print(file=sys.stderr)
    print(stats.summary())
    print(f"wall:        {time.perf_counter() - t0:.1f} s  (seed {args.seed})")
    if args.messages:
        print(f"most frequent error messages ({len(stats.messages)} distinct):")
        for m, n in stats.messages.most_common(args.messages):
            print(f"    {n:7d}  {m}")
    for k, (case, outcome) in enumerate(stats.crashes):
        print(f"\nCRASH {k}: {outcome.kind} (exit {outcome.rc})\n  case: {case.describe()}\n  "
              + outcome.detail.replace("\n", "\n  "))
        if args.save and not args.isolate:
            save_crash(Path(args.save) / f"crash-{k}", case, outcome)
    return 1 if stats.crashes else 0


if __name__ == "__main__":
    sys.exit(main())
