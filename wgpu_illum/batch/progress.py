"""The batch's progress line: frames done of the total, frames per second, and the time left.

    [##########--------------------]   40/120 frames   3.1 frames/s   26 s left

On a terminal the line is redrawn in place (at most 5 times a second); otherwise (a log, CI) one line
is printed at each tenth of the batch.  The rate counts only the frames rendered in this run (not
those --resume kept), over the time since the run started, so it includes the workers' start-up.
"""

from __future__ import annotations

import sys
import time

_REDRAW_S = 0.2


def progress_line(done: int, total: int, rendered: int, elapsed: float, width: int = 30) -> str:
    """The line for ``done`` of ``total`` frames, ``rendered`` of them in ``elapsed`` seconds of this run."""
    filled = width * done // total if total else width
    bar = "#" * filled + "-" * (width - filled)
    rate = rendered / elapsed if elapsed > 0 and rendered else 0.0
    if done >= total:
        left = "done"
    elif rate > 0:
        left = f"{fmt_seconds((total - done) / rate)} left"
    else:
        left = "time left: after the first frame"
    digits = len(str(total))
    return f"[{bar}] {done:>{digits}}/{total} frames  {rate:5.1f} frames/s  {left}"


def fmt_seconds(s: float) -> str:
    s = int(round(s))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class Progress:
    def __init__(self, total: int, done: int = 0, stream=None, enabled: bool = True):
        self.total, self.done, self.rendered = total, done, 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self._last = 0.0
        self._tenth = 10 * done // total if total else 10

    def update(self, n: int = 1) -> None:
        self.done += n
        self.rendered += n
        if not self.enabled:
            return
        now = time.perf_counter()
        if self.tty:
            if now - self._last >= _REDRAW_S or self.done >= self.total:
                self._last = now
                self.stream.write("\r" + self.line())
                self.stream.flush()
        else:
            tenth = 10 * self.done // self.total
            if tenth > self._tenth:
                self._tenth = tenth
                self.stream.write(self.line() + "\n")
                self.stream.flush()

    def line(self) -> str:
        return progress_line(self.done, self.total, self.rendered, time.perf_counter() - self.t0)

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()
