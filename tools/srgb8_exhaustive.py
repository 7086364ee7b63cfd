"""Every float32 in [0, 1] through both 8-bit sRGB encoders: images.color.linear_to_srgb8 (the
table PNG output uses) against srgb8_code (float64 round(linear_to_srgb(v) * 255)), in chunks of
consecutive bit patterns (0x00000000 .. 0x3f800000: 1,065,353,217 values).  Prints the number of
values that differ (0 is required) and the time taken.

    .venv/bin/python tools/srgb8_exhaustive.py [--chunk 4194304]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from wgpu_illum.images.color import linear_to_srgb8, srgb8_code

LAST = 0x3F800000           # the bits of 1.0


def compare(start: int, stop: int, chunk: int) -> tuple[int, int]:
    """(values checked, values that differ) for bit patterns in [start, stop)."""
    checked = differ = 0
    for a in range(start, stop, chunk):
        x = np.arange(a, min(a + chunk, stop), dtype=np.uint32).view(np.float32)
        bad = np.count_nonzero(linear_to_srgb8(x) != srgb8_code(x))
        if bad:
            first = x[np.argmax(linear_to_srgb8(x) != srgb8_code(x))]
            print(f"  {bad} differ in 0x{a:08x}.., first at {first!r}", file=sys.stderr)
        checked, differ = checked + len(x), differ + bad
    return checked, differ


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--chunk", type=int, default=1 << 22)
    a = p.parse_args(argv)
    t0 = time.perf_counter()
    checked, differ = compare(0, LAST + 1, a.chunk)
    print(f"{checked} float32 values in [0, 1]: {differ} differ ({time.perf_counter() - t0:.0f} s)")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
