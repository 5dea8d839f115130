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
    # a record without other_cores: the load-average rule
    assert "busy" in C.busy_warning(base)
    assert C.busy_warning(dict(base, loadavg_end=[0.5, 0.5, 0.5])) == ""


def test_speed_probe_is_a_fixed_workload_timed_at_start_and_end(C):
    """The probe runs the same pair-pass-shaped sum on the same points every time: its
    result does not depend on the thread count (so neither does its work), and every
    report states its time at the start and the end of the run."""
    import numpy as np

    x, start, index, out = C._probe_args()
    assert x.shape == (C.PROBE_SIDE ** 3, 3) and 3.5e5 < index.shape[0] < 4e5
    ms2 = C.speed_probe(2, repeats=3)
    s2 = out.copy()
    ms1 = C.speed_probe(1, repeats=3)
    assert np.array_equal(out, s2)  # strict sums, one row per thread: same bits
    # the sum is the density of a lattice of unit spacing: sum_j W(r_ij) ~ 1 in the bulk
    bulk = np.all((x > 3.0) & (x < C.PROBE_SIDE - 4.0), axis=1)
    assert abs(np.median(out[bulk]) - 1.0) < 0.02
    assert ms1 > 0.0 and ms2 > 0.0
    info = C.finish_machine(C.machine_info(1))
    assert info["probe_ms_start"] > 0.0 and info["probe_ms_end"] > 0.0
    info.update(versions={"numba": "x", "numpy": "x", "python": "x", "sphsolid": "x"})
    assert "Speed probe" in " ".join(C.machine_md(info))
