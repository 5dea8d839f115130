"""Progress lines (sphsolid/io/progress.py): plain lines off a terminal, at most one per
interval and always the last, with rates and an ETA that count from the run's start (a
resumed run's too). A fake clock makes the figures exact."""
from __future__ import annotations

import io

import pytest

from sphsolid.io import progress as prog


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(prog.time, "perf_counter", c)
    return c


def test_plain_lines_at_most_one_per_interval_with_an_eta(clock):
    out = io.StringIO()  # not a terminal
    p = prog.Progress(10, 1.0, stream=out, interval=5.0)
    p.start(0.0, 0)
    for k in range(1, 11):
        clock.now += 2.0  # 2 s of wall time and 100 steps per 0.1 s simulated
        p.update(k, 0.1 * k, 1e-3, 100 * k, final=(k == 10))
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    # k = 1 (first), then every 5 s of wall time: k = 4, 7, 10 (the last always)
    assert [ln.split()[1] for ln in lines] == ["1/10", "4/10", "7/10", "10/10"]
    assert "50 steps/s" in lines[0]
    assert "ETA 00:18" in lines[0]  # 0.9 s left at 0.05 simulated s per wall s
    assert "ETA 00:00" in lines[-1]


def test_a_resumed_run_counts_its_rates_from_the_checkpoint(clock):
    """Resumed at t = 0.6 s after 6,000 steps: the first line gives the resumed run's own
    rate (100 steps in 2 s = 50 steps/s) and an ETA from it, not 6,100 steps in 2 s."""
    out = io.StringIO()
    p = prog.Progress(10, 1.0, stream=out)
    clock.now += 30.0  # set-up and restore
    p.start(0.6, 6000)
    clock.now += 2.0
    p.update(7, 0.7, 1e-3, 6100)
    line = out.getvalue().splitlines()[0]
    assert "50 steps/s" in line, line
    assert "ETA 00:06" in line, line  # 0.3 s left at 0.05 s per wall s


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_on_a_terminal_close_ends_the_open_line(clock):
    """On a terminal the line is redrawn in place with no newline until the last frame;
    ``close`` ends it so that an error written next starts a line of its own (not
    'ETA 00:09   sphsolid: error: ...' on one line)."""
    out = Terminal()
    p = prog.Progress(10, 1.0, stream=out)
    p.start(0.0, 0)
    clock.now += 1.0
    p.update(1, 0.1, 1e-3, 100)
    assert out.getvalue().startswith("\r") and not out.getvalue().endswith("\n")
    p.close()
    assert out.getvalue().endswith("\n")
    p.close()  # nothing open: nothing written
    assert out.getvalue().count("\n") == 1
    clock.now += 1.0
    p.update(10, 1.0, 1e-3, 1000, final=True)  # the last line ends itself
    p.close()
    assert out.getvalue().count("\n") == 2


def test_a_pass_whose_kernels_are_not_in_numba_s_cache_is_found(tmp_path, monkeypatch):
    """run says "compiling the kernels" before a first run's long silence: a pass module
    none of whose cached kernels has an entry in Numba's cache yet compiles at its first
    call; once called, its entry exists and the module is no longer listed."""
    import importlib
    import sys

    from sphsolid.simulation import modules_to_compile

    (tmp_path / "fresh_effect.py").write_text(
        "from numba import njit\n\n"
        "@njit(cache=True)\n"
        "def twice(x):\n"
        "    return 2.0 * x\n\n"
        "class Twice:\n"
        "    name = 'twice'\n"
        "    stage = 'forces'\n",
        encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("fresh_effect")
    try:
        assert modules_to_compile([mod.Twice()]) == ["fresh_effect"]
        assert mod.twice(1.5) == 3.0  # compiles and writes the cache entry
        assert modules_to_compile([mod.Twice()]) == []
    finally:
        sys.modules.pop("fresh_effect", None)
