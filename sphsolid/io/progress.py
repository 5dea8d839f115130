"""Progress lines: frame k/N, simulated time, dt, steps/s and an ETA.

On a terminal one line is redrawn in place; otherwise plain lines are printed, at most
one every ``interval`` seconds (and always the last). The ETA uses an exponentially
smoothed rate of simulated seconds per wall second.
"""
from __future__ import annotations

import sys
import time


def _fmt_eta(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--"
    seconds = int(seconds + 0.5)
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    def __init__(self, n_frames: int, end_time: float, stream=None, quiet: bool = False,
                 interval: float = 5.0):
        self.n = n_frames
        self.end = end_time
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.interval = interval
        self.t0 = time.perf_counter()
        self.last_print = -1e9
        self.rate = None  # simulated s per wall s, smoothed
        self.last = (self.t0, 0.0, 0)
        self.open_line = False  # a redrawn line not yet ended (terminal only)
        self.width = 90  # the longest line drawn so far (terminal only)

    def start(self, t: float, steps: int) -> None:
        """Rates count from here: simulated time ``t`` and ``steps`` done now. A resumed
        run starts at its checkpoint, and the steps before it are not counted as done in
        the resumed run's wall time (its first line would show several times its real
        steps per second)."""
        self.last = (time.perf_counter(), t, steps)

    def update(self, frame: int, t: float, dt: float, steps: int, final: bool = False,
               note: str = "") -> None:
        now = time.perf_counter()
        wall0, t_prev, steps_prev = self.last
        if now > wall0 and t > t_prev:
            r = (t - t_prev) / (now - wall0)
            self.rate = r if self.rate is None else 0.7 * self.rate + 0.3 * r
        sps = (steps - steps_prev) / (now - wall0) if now > wall0 else 0.0
        self.last = (now, t, steps)
        if self.quiet:
            return
        eta = (self.end - t) / self.rate if self.rate else float("nan")
        line = (f"frame {frame}/{self.n}  t={t:.4f}/{self.end:g} s  dt={dt:.2e} s  "
                f"{sps:.0f} steps/s  ETA {_fmt_eta(eta)}" + (f"  {note}" if note else ""))
        if self.tty:
            self.width = max(self.width, len(line))
            self.stream.write("\r" + line.ljust(self.width) + ("\n" if final else ""))
            self.stream.flush()
            self.open_line = not final
        elif final or now - self.last_print >= self.interval:
            self.stream.write(line + "\n")
            self.stream.flush()
            self.last_print = now

    def message(self, text: str) -> None:
        if not self.quiet:
            if self.tty:
                self.stream.write("\r" + " " * self.width + "\r")
                self.open_line = False
            self.stream.write(text + "\n")
            self.stream.flush()

    def close(self) -> None:
        """End a progress line left open on a terminal, so that what is written next (an
        error) starts a line of its own instead of being glued to the end of the progress
        line."""
        if self.open_line:
            self.stream.write("\n")
            self.stream.flush()
            self.open_line = False
