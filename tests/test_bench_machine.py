"""The benchmark reports' machine record (benchmarks/_common.py): a run's own CPU time,
children included, is told apart from other processes', so a multi-threaded benchmark on an
idle machine is not reported busy, and one beside another job is."""
from __future__ import annotations

import subprocess
import sys

import pytest

from _bench import bench_modules


@pytest.fixture(scope="module")
def C():
    (_common,) = bench_modules("_common")
    return _common


def test_a_childs_cpu_time_counts_as_the_runs_own(C):
    if C._cpu_busy_s() is None:
        pytest.skip("no /proc/stat on this platform")
    info = C.machine_info(1)
    # 0.6 s of CPU in a child process that is waited for (as the benchmarks' subprocesses are)
    subprocess.run([sys.executable, "-c",
                    "import time\nt = time.process_time()\n"
                    "while time.process_time() - t < 0.6: pass"], check=True)
    info = C.finish_machine(info)
    assert info["run_cpu_s"] >= 0.55
    assert info["other_cores"] >= 0.0
    assert "_cpu_start" not in info  # not written into the result files


def test_busy_warning_uses_other_processes_not_the_load_average(C):
    base = {"cpu_count": 2, "loadavg_start": [0.1, 0.1, 0.1], "loadavg_end": [1.9, 1.0, 0.5]}
    # a 2-thread benchmark alone: the load average reads ~2 at its end, other processes ~0
    assert C.busy_warning(dict(base, other_cores=0.05)) == ""
    msg = C.busy_warning(dict(base, other_cores=0.8))
    assert "busy" in msg and "used 0.80 of 2 cores" in msg
    # older records (no other_cores): the load average, as before
    assert "busy" in C.busy_warning(base)
    assert C.busy_warning(dict(base, loadavg_end=[0.5, 0.5, 0.5])) == ""
