"""Start a real ``sphsolid`` process, stop it with a signal once it is ready, and report
how it ended: the one block that the Ctrl-C/SIGTERM/SIGKILL tests of ``run`` and ``mesh``
share (``test_interrupt.py``, ``test_resume.py``, ``test_mesh.py``).

A signal goes only to a process whose stop handlers are armed: one that catches SIGTERM,
as ``interrupt.handled`` makes it (``SigCgt`` in ``/proc/PID/status``; Python itself
leaves SIGTERM at its default). Before that a SIGTERM kills the process with no word and
a SIGINT is Python's own traceback, whatever the command does; a fixed delay cannot tell
when that is on a busy machine."""
from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass


@dataclass
class Stopped:
    returncode: int
    err: str  # the process's standard error
    at_signal: object  # what ``ready()`` returned when the signal was sent
    waited: float  # s from the signal to the process's exit


def catches(pid: int, sig: int) -> bool | None:
    """Whether process ``pid`` has a handler of its own for ``sig`` (``SigCgt`` in
    ``/proc/PID/status``); None where that cannot be read (no ``/proc``, or the process
    has gone)."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("SigCgt:"):
                    return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    except OSError:
        pass
    return None


def after(seconds: float):
    """A ``ready`` that turns true ``seconds`` after it was made."""
    t0 = time.monotonic()
    return lambda: time.monotonic() - t0 >= seconds


def stop_process(cmd, sig, ready, *, group=False, ready_timeout=120.0, exit_timeout=120.0,
                 poll=0.01) -> Stopped:
    """Run ``cmd``; poll until it catches SIGTERM (:func:`catches`; where that cannot be
    read, it counts as armed) and ``ready()`` returns something true (at most
    ``ready_timeout`` s in all), then send ``sig`` to the process (to its whole process
    group with ``group``, which starts it in a session of its own) and wait for it to
    exit. A process that is still there after ``exit_timeout`` s, or when the test fails,
    is killed."""
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, start_new_session=group)
    try:
        deadline = time.monotonic() + ready_timeout
        state = None
        armed = False
        while time.monotonic() < deadline and proc.poll() is None:
            armed = armed or catches(proc.pid, signal.SIGTERM) is not False
            state = armed and ready()
            if state:
                break
            time.sleep(poll)
        assert proc.poll() is None, "the process ended before it could be stopped"
        if group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=exit_timeout)
        waited = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            if group:
                os.killpg(proc.pid, signal.SIGKILL)
            else:
                proc.kill()
            proc.wait()
    return Stopped(proc.returncode, err, state, waited)
