"""Stopping a command (sphsolid/io/interrupt.py): Ctrl-C and SIGTERM stop every command
the same way from its first moment, and a stop that a library swallowed is raised again
at the next safe point."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from sphsolid.errors import ExitCode
from sphsolid.io import interrupt

from _signals import after, stop_process


def test_a_swallowed_stop_is_raised_again_at_the_next_check():
    """As trimesh's optional imports do: a handler that catches BaseException eats the
    KeyboardInterrupt; check() raises it again. Outside ``handled`` the handlers are the
    caller's again and nothing is latched."""
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with interrupt.handled():
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                os.kill(os.getpid(), sig)
                time.sleep(0.5)  # the handler runs here
            except BaseException:  # noqa: B036 - the library's swallowing, on purpose
                pass
            with pytest.raises(KeyboardInterrupt):
                interrupt.check()
            interrupt._caught.clear()
        interrupt.check()  # nothing latched: no raise
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    interrupt.check()



def test_a_stop_while_the_final_record_is_written_waits_for_it():
    """``deferred``: inside, SIGINT and SIGTERM are latched, not raised (``run`` writes its
    last record there, so that a second Ctrl-C cannot leave run.json at status
    "running"); the next ``check`` raises them."""
    with interrupt.handled():
        with interrupt.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.3)  # the handler runs here and must not raise
            done = True
        assert done
        with pytest.raises(KeyboardInterrupt):
            interrupt.check()



def test_a_stop_while_the_handlers_are_restored_still_exits_130(monkeypatch, capsys):
    """A stop whose handler runs as ``handled`` restores the caller's handlers, after the
    command has finished, would leave ``cli.main`` as a KeyboardInterrupt and Python would
    end the process by SIGINT (-2) instead of 130 (a race that heavy load makes likely).
    ``main`` takes it: exit 130 and one line."""
    from contextlib import contextmanager

    from sphsolid import cli

    @contextmanager
    def late_stop():
        yield
        raise KeyboardInterrupt

    monkeypatch.setattr(interrupt, "handled", late_stop)
    assert cli.main(["keys"]) == ExitCode.INTERRUPTED
    err = capsys.readouterr().err
    assert err.strip().splitlines() == ["sphsolid: error: interrupted"]



def test_a_stop_inside_a_callback_from_c_is_latched_quietly(capsys, monkeypatch):
    """A stop whose handler runs inside a ctypes callback (as llvmlite's object-cache
    callback while Numba compiles): Python cannot raise it there and reports it through
    ``sys.unraisablehook`` ("Exception ignored ... Traceback"); within ``handled`` that
    report is dropped, and ``check`` raises the latched stop (the traceback would break
    the one-line rule of test_stopped_during_start_up)."""
    import ctypes

    @ctypes.CFUNCTYPE(None)
    def callback():
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(1000):  # the handler runs between these bytecodes
            time.sleep(0.0005)

    # Python's own hook, as in a plain process (pytest puts in one of its own)
    monkeypatch.setattr(sys, "unraisablehook", sys.__unraisablehook__)
    with interrupt.handled():
        callback()
        with pytest.raises(KeyboardInterrupt):
            interrupt.check()
    assert sys.unraisablehook is sys.__unraisablehook__  # the caller's again
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Exception ignored" not in err, err


def test_a_half_made_object_s_finalizer_is_quiet_after_a_stop(capsys, monkeypatch):
    """A stop that lands while a library builds an object (llvmlite, compiling) leaves it
    half made, and its ``__del__`` fails when it is collected: after a stop that report is
    dropped; without a stop it is Python's, as ever."""
    class HalfMade:
        def __del__(self):
            del self._as_parameter_  # never set: AttributeError, as llvmlite's ObjectRef

    monkeypatch.setattr(sys, "unraisablehook", sys.__unraisablehook__)
    with interrupt.handled():
        HalfMade()  # collected at once: its finalizer fails, no stop latched
        assert "AttributeError" in capsys.readouterr().err
        interrupt._caught.append(signal.SIGTERM)  # as the handler does
        HalfMade()
        assert capsys.readouterr().err == ""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_stopped_during_start_up(tmp_path, sig):
    """A signal during ``sphsolid run``'s start-up (duck_stream's, the duck mesh sampled,
    takes about 2.5 s with a warm cache): exit 130 with one line and no traceback, not
    numba's or trimesh's traceback, not a stop that is lost (the run finishing, exit 0),
    and not SIGTERM's silent 143. The signal goes 0.8 s after the start (inside the
    imports on an idle machine), and never before the command's handlers are armed
    (``_signals.stop_process`` waits for them: on a busy machine Python's own start-up
    can take longer than that, and a signal then is Python's, not the command's)."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "sphsolid", "run", "scenes/duck_stream.toml", "--out",
           str(out), "--threads", "1", "--quiet", "--set", "simulation.end_time=0.1"]
    res = stop_process(cmd, sig, after(0.8))
    err = res.err
    assert res.returncode == ExitCode.INTERRUPTED, err
    assert "interrupted" in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err


def test_output_piped_into_a_reader_that_leaves_early():
    """``sphsolid keys | head -1``: the first line, then a quiet exit 0, not a
    BrokenPipeError traceback and exit 1. Three tries: where in the output the reader
    leaves is a matter of timing."""
    for _ in range(3):
        proc = subprocess.Popen([sys.executable, "-m", "sphsolid", "keys"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        first = proc.stdout.readline()
        proc.stdout.close()  # the reader leaves
        err = proc.stderr.read().decode()
        proc.wait(timeout=60)
        assert first.strip()
        assert proc.returncode == 0, err
        assert "Traceback" not in err and "Error" not in err, err
