"""Start a real ``sphsolid`` process, stop it with a signal once it is ready, and report
how it ended: the one block that the Ctrl-C/SIGTERM/SIGKILL tests of ``run`` and ``mesh``
share (``test_interrupt.py``, ``test_resume.py``, ``test_mesh.py``)."""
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


def after(seconds: float):
    """A ``ready`` that turns true ``seconds`` after it was made."""
    t0 = time.monotonic()
    return lambda: time.monotonic() - t0 >= seconds


def stop_process(cmd, sig, ready, *, group=False, ready_timeout=120.0, exit_timeout=120.0,
                 poll=0.01) -> Stopped:
    """Run ``cmd``; poll ``ready()`` until it returns something true (at most
    ``ready_timeout`` s), then send ``sig`` to the process (to its whole process group with
    ``group``, which starts it in a session of its own) and wait for it to exit. A process
    that is still there after ``exit_timeout`` s, or when the test fails, is killed."""
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, start_new_session=group)
    try:
        deadline = time.monotonic() + ready_timeout
        state = None
        while time.monotonic() < deadline and proc.poll() is None:
            state = ready()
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
