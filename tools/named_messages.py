"""The one-line message of every named bad input of the fuzzer (testing/fuzz/named.py named_cases), for a
before/after comparison of a change to the scene reader or validation.

    python tools/named_messages.py --write out/messages-before.json
    python tools/named_messages.py --compare out/messages-before.json   # prints every message that changed

Temporary folder names in the messages are replaced by <tmp>, so two runs compare.
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import sys
from pathlib import Path


def collect() -> dict[str, dict]:
    try:        # the fuzzer's package; before it, the module testing/fuzz.py, and before that wgpu_illum/fuzz.py
        named = importlib.import_module("wgpu_illum.testing.fuzz.named")
        named_cases, run_case = named.named_cases, named.run_case
    except ModuleNotFoundError:
        try:
            fuzz = importlib.import_module("wgpu_illum.testing.fuzz")
        except ModuleNotFoundError:
            fuzz = importlib.import_module("wgpu_illum.fuzz")
        named_cases, run_case = fuzz.named_cases, fuzz.run_case
    out = {}
    for what, case, expected in named_cases():
        o = run_case(case)
        msg = re.sub(r"/\S*wgpu-illum-fuzz-[^/\s]+", "<tmp>", o.stderr.strip())
        out[what] = {"status": o.status, "ok": o.ok, "message": msg, "expected": expected}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", type=Path)
    g.add_argument("--compare", type=Path)
    args = ap.parse_args(argv)
    got = collect()
    if args.write:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text(json.dumps(got, indent=1) + "\n")
        print(f"{len(got)} named cases written to {args.write}")
        return 0
    want = json.loads(args.compare.read_text())
    changed = 0
    for k in want:
        a, b = want[k], got.get(k)
        if b is None:
            print(f"MISSING {k}")
            changed += 1
        elif (a["status"], a["message"]) != (b["status"], b["message"]):
            changed += 1
            print(f"CHANGED {k}\n  before [{a['status']}]: {a['message']}\n  after  [{b['status']}]: {b['message']}")
    new = [k for k in got if k not in want]
    for k in new:
        print(f"NEW     {k}: [{got[k]['status']}] {got[k]['message']}")
    print(f"{len(want) - changed} unchanged, {changed} changed or missing, {len(new)} new")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
