"""How a campaign's cases are shared among the fuzzer's families: :data:`SHARES` (percent) and
:func:`blocks` (which case indices each family draws)."""

from __future__ import annotations

__all__ = ["SHARES", "blocks"]

#: Each family's share of the cases, in percent (see :func:`blocks`): the classic flavours
#: (hypothesis picks among valid, mutated, bytes, mesh and junk from 2:5:2:1:1 slots) and the
#: hostile-file families of families.py.
SHARES = {"classic": 70, "sidefile": 8, "image": 6, "texels": 6, "unwrap": 4, "output": 6}


def blocks(n: int, families=tuple(SHARES)) -> list[tuple[str, int, int]]:
    """(family, first index, count): ``n`` cases split among ``families`` by their shares
    (largest remainders), one block after another.  Each block is its own seeded hypothesis run:
    exact shares (hypothesis' own choice among strategies is far from uniform: ``sampled_from`` in
    a 1000-case run gave unwrap 1.4 % for 4 %), and a worker restarted at case K draws only K's
    block from its start."""
    total = sum(SHARES[f] for f in families)
    exact = [(n * SHARES[f] / total, f) for f in families]
    counts = {f: int(x) for x, f in exact}
    for _, f in sorted(exact, key=lambda t: -(t[0] - int(t[0])))[:n - sum(counts.values())]:
        counts[f] += 1
    out, start = [], 0
    for f in families:
        out.append((f, start, counts[f]))
        start += counts[f]
    return out
