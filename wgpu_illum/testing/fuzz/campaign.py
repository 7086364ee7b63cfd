"""Many fuzz cases: :func:`run` draws ``n`` seeded hypothesis cases and runs each; :class:`Stats`
counts their outcomes (rendered, rejected by kind and message, crashes, warnings, time)."""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field

from wgpu_illum.testing.fuzz.files import Case
from wgpu_illum.testing.fuzz.runner import CASE_TIME_LIMIT, Outcome, run_case

__all__ = ["run"]


@dataclass
class Stats:
    tried: int = 0
    rendered: int = 0
    rejected: Counter = field(default_factory=Counter)
    crashes: list = field(default_factory=list)          # (case, outcome)
    flavours: Counter = field(default_factory=Counter)
    formats: Counter = field(default_factory=Counter)
    sized: Counter = field(default_factory=Counter)
    messages: Counter = field(default_factory=Counter)   # fine-grained: field pattern + message head
    seconds: float = 0.0
    slowest: tuple = (0.0, "")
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
        if outcome.seconds > self.slowest[0]:
            self.slowest = (outcome.seconds, case.describe()[:200])
        if outcome.status == "rendered":
            self.rendered += 1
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
        lines.append(f"crashes:     {len(self.crashes)}" + (f"  ({_fmt_counter(kinds)})" if kinds else ""))
        lines.append(f"warnings:    {self.warned_cases} cases printed Python warnings before their outcome"
                     + (":" if self.warnings else ""))
        for k, n in self.warnings.most_common(12):
            lines.append(f"    {n:7d}  {k}")
        lines.append(f"time:        {self.seconds:.1f} s in cases, slowest {self.slowest[0]:.2f} s")
        return "\n".join(lines)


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
        shrink: bool = False, derandomize: bool = False, stats: Stats | None = None) -> Stats:
    """Run ``n`` hypothesis-generated cases; returns their :class:`Stats`.

    ``shrink``: raise on the first failing case (hypothesis then shrinks it and reports the minimal
    one: for tests); else every case is run and failures are collected in ``stats.crashes``.
    ``progress(stats)`` is called after each case."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed

    from wgpu_illum.testing.fuzz.strategies import cases

    stats = stats if stats is not None else Stats()
    phases = [Phase.generate, Phase.shrink] if shrink else [Phase.generate]

    @settings(max_examples=n, deadline=None, database=None, derandomize=derandomize,
              suppress_health_check=list(HealthCheck), phases=phases, print_blob=shrink)
    @given(cases())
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

