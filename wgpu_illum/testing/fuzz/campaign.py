"""Many fuzz cases: :func:`run` draws ``n`` seeded hypothesis cases and runs each; :class:`Stats`
counts their outcomes (rendered, rejected by kind and message, crashes, warnings, time)."""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field

from wgpu_illum.testing.fuzz.files import Case
from wgpu_illum.testing.fuzz.runner import CASE_TIME_LIMIT, Outcome, run_case
from wgpu_illum.testing.fuzz.shares import SHARES, blocks

__all__ = ["run", "Stats"]

@dataclass
class Stats:
    tried: int = 0
    rendered: int = 0
    drawn: int = 0                                        # reported by a draw-only worker, not run
    rejected: Counter = field(default_factory=Counter)
    crashes: list = field(default_factory=list)          # (case, outcome)
    flavours: Counter = field(default_factory=Counter)
    formats: Counter = field(default_factory=Counter)
    sized: Counter = field(default_factory=Counter)
    messages: Counter = field(default_factory=Counter)   # fine-grained: field pattern + message head
    seconds: float = 0.0
    slowest: list = field(default_factory=list)     # the ten slowest: (seconds, index, description)
    largest: list = field(default_factory=list)     # the ten largest peak RSS: (bytes, index, description)
    warnings: Counter = field(default_factory=Counter)   # "file:line: Category: msg" -> cases
    warned_cases: int = 0

    def add(self, case: Case, outcome: Outcome):
        self.tried += 1
        self.flavours[case.flavour] += 1
        self.formats[case.fmt] += 1
        self.sized["--size 16x12" if case.use_size else "the file's size"] += 1
        self.seconds += outcome.seconds
        if outcome.warnings:
            self.warned_cases += 1
            self.warnings.update(set(outcome.warnings))
        index = getattr(case, "index", self.tried - 1)
        _keep_top(self.slowest, (outcome.seconds, index, case.describe()[:200]))
        if outcome.peak_rss:
            _keep_top(self.largest, (outcome.peak_rss, index, case.describe()[:200]))
        if outcome.status == "rendered":
            self.rendered += 1
        elif outcome.status == "drawn":
            self.drawn += 1
        elif outcome.status == "rejected":
            self.rejected[outcome.kind] += 1
            self.messages[_message_pattern(outcome.stderr)] += 1
        else:
            self.crashes.append((case, outcome))

    def summary(self) -> str:
        lines = [f"cases tried: {self.tried}  ({_fmt_counter(self.flavours)}; {_fmt_counter(self.formats)}; "
                 f"{_fmt_counter(self.sized)})",
                 f"rendered:    {self.rendered}",
                 f"rejected:    {sum(self.rejected.values())}  (exit 2, one line 'wgpu-illum: error: ...')"]
        for k, n in self.rejected.most_common():
            lines.append(f"    {n:7d}  {k}")
        kinds = Counter(o.kind for _, o in self.crashes)
        hangs = sum(n for k, n in kinds.items() if k.startswith("hang") or k == "timeout")
        lines.append(f"crashes:     {len(self.crashes)}  (hangs {hangs})")
        for k, n in kinds.most_common():
            lines.append(f"    {n:7d}  {k}")
        lines.append(f"warnings:    {self.warned_cases} cases printed Python warnings before their outcome"
                     + (":" if self.warnings else ""))
        for k, n in self.warnings.most_common(12):
            lines.append(f"    {n:7d}  {k}")
        lines.append(f"time:        {self.seconds:.1f} s in cases; the slowest ten:")
        lines += [f"    {t:7.2f} s  case {i}: {d[:150]}" for t, i, d in self.slowest]
        lines.append("peak RSS:    the largest ten (VmHWM during the case, the process's baseline included):")
        lines += [f"    {b / 2**20:7.0f} MiB  case {i}: {d[:150]}" for b, i, d in self.largest]
        return "\n".join(lines)


def _keep_top(top: list, item: tuple, k: int = 10) -> None:
    """Keep ``top`` the ``k`` largest items (by their first element), largest first."""
    top.append(item)
    top.sort(key=lambda t: -t[0])
    del top[k:]


def _fmt_counter(c: Counter) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(c.items(), key=lambda kv: -kv[1]))


def _message_pattern(stderr: str) -> str:
    """'FIELD: message' with the file, indices, quoted names and numbers abstracted."""
    line = stderr.split("\n")[0][len("wgpu-illum: error: "):]
    line = re.sub(r"^\S*?/case/[^:]*: ", "", line)                      # the scene file
    line = re.sub(r"\[\d+\]", "[i]", line)
    line = re.sub(r"\(got .*$", "(got ...)", line)
    line = re.sub(r"'[^']*'|\"[^\"]*\"", "'...'", line)
    line = re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "N", line)
    return line[:140]


def run(n: int, seed: int | None = 0, *, time_limit: float = CASE_TIME_LIMIT, progress=None,
        shrink: bool = False, derandomize: bool = False, stats: Stats | None = None, families=None) -> Stats:
    """Run ``n`` hypothesis-generated cases; returns their :class:`Stats`.

    ``shrink``: raise on the first failing case (hypothesis then shrinks it and reports the minimal
    one: for tests); else every case is run and failures are collected in ``stats.crashes``.
    ``progress(stats)`` is called after each case; ``families``: keys of strategies.SHARES (all by
    default).  In-process: a segfault or a native hang ends the process - see isolate.py."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed

    from wgpu_illum.testing.fuzz.strategies import family_strategies

    stats = stats if stats is not None else Stats()
    phases = [Phase.generate, Phase.shrink] if shrink else [Phase.generate]

    strategies = family_strategies()
    for family, _, count in blocks(n, tuple(families or SHARES)):
        if count == 0:
            continue

        @settings(max_examples=count, deadline=None, database=None, derandomize=derandomize,
                  suppress_health_check=list(HealthCheck), phases=phases, print_blob=shrink)
        @given(strategies[family])
        def one(case):
            outcome = run_case(case, time_limit=time_limit)
            stats.add(case, outcome)
            if progress is not None:
                progress(stats)
            if shrink and not outcome.ok:
                raise AssertionError(f"{outcome.kind}: {outcome.detail}\ncase: {case.describe()}")

        if seed is not None and not derandomize:
            one = hseed(seed)(one)
        one()
    return stats
