"""Helpers shared by the benchmark scripts: machine record, result files, medians.

Not part of the ``sphsolid`` package: the scripts put this folder on ``sys.path``
(``python benchmarks/NAME.py`` does that by itself).
"""
from __future__ import annotations

import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

from numba import njit, prange

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCENES = ROOT / "scenes"
RESULTS = HERE / "results"

# The paper reports these per frame, hardware and frame rate unknown (README "Performance").
PAPER_S_PER_FRAME = {"duck_stream": 1.8, "duck_sink": 6.5}


def loadavg() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover - not on every platform
        return []


def _cpu_busy_s() -> float | None:
    """Seconds of CPU time every process on this machine has used since boot (all cores,
    from ``/proc/stat``: user + nice + system + irq + softirq + steal), or None."""
    try:
        f = Path("/proc/stat").read_text().splitlines()[0].split()
    except (OSError, IndexError):
        return None
    if f[0] != "cpu" or len(f) < 8:
        return None
    ticks = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    user, nice, system, _idle, _iowait, irq, softirq = (int(x) for x in f[1:8])
    steal = int(f[8]) if len(f) > 8 else 0
    return (user + nice + system + irq + softirq + steal) / ticks


def _own_cpu_s() -> float:
    """CPU seconds of this process and of its children that have been waited for."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def git_revision() -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--",
                                "sphsolid"], capture_output=True, text=True, timeout=10)
        rev = out.stdout.strip() or None
        if rev and dirty.stdout.strip():
            rev += "+dirty(sphsolid/)"
        return rev
    except (OSError, subprocess.SubprocessError):
        return None


# ----------------------------------------------------------------------------- speed probe
#: the probe's workload: a jittered simple cubic lattice of PROBE_SIDE^3 points, spacing 1,
#: support 2, and a density-like sum over each point's neighbours (gathers, a square root,
#: the cubic kernel): 379,574 pairs, the shape of a pair pass
PROBE_SIDE = 24
_PROBE = {}


@njit(cache=True, parallel=True)
def _probe_kernel(x, start, index, out):
    H = 2.0
    k = 8.0 / (math.pi * H ** 3)
    for i in prange(x.shape[0]):
        s = 0.0
        for m in range(start[i], start[i + 1]):
            j = index[m]
            ex = x[i, 0] - x[j, 0]
            ey = x[i, 1] - x[j, 1]
            ez = x[i, 2] - x[j, 2]
            q = math.sqrt(ex * ex + ey * ey + ez * ez) / H
            t = 1.0 - q
            s += k * (6.0 * q ** 3 - 6.0 * q * q + 1.0) if q <= 0.5 else 2.0 * k * t ** 3
        out[i] = s


def _probe_args():
    if not _PROBE:
        import numpy as np

        from sphsolid.neighbors import CellList

        rng = np.random.default_rng(0)
        n = PROBE_SIDE
        g = np.stack(np.meshgrid(*(np.arange(n, dtype=np.float64),) * 3, indexing="ij"), -1)
        x = g.reshape(-1, 3) + rng.uniform(-0.1, 0.1, (n ** 3, 3))
        start, index = CellList(x.min(0) - 2.0, x.max(0) + 2.0, 2.0).build(x, 0)
        _PROBE["args"] = (x, start.copy(), index.copy(), np.empty(n ** 3))
    return _PROBE["args"]


def speed_probe(threads: int | None = None, repeats: int = 15) -> float:
    """Milliseconds of a fixed pair-pass-shaped workload (``PROBE_SIDE``), median of
    ``repeats`` calls at ``threads`` Numba threads (default: the current count).

    The same code and data in every run of every revision, so it measures the machine: a
    shared VM can run the same step at very different speeds from one run to the next with
    no other process inside it. A report that gives the probe beside its timings says which
    phase of the machine they come from."""
    import numba

    args = _probe_args()
    before = numba.get_num_threads()
    if threads:
        numba.set_num_threads(min(int(threads), numba.config.NUMBA_NUM_THREADS))
    try:
        _probe_kernel(*args)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            _probe_kernel(*args)
            times.append(time.perf_counter() - t0)
    finally:
        numba.set_num_threads(before)
    return 1e3 * statistics.median(times)


def machine_info(threads: int | None = None) -> dict:
    """CPU count, Numba threads and threading layer, versions, load average, git revision."""
    import numba
    import numpy as np

    from sphsolid.simulation import versions

    info = {
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "cpu_model": _cpu_model(),
        "numba_threads": threads if threads is not None else numba.get_num_threads(),
        "numba_max_threads": numba.config.NUMBA_NUM_THREADS,
        "numba_threading_layer": numba.config.THREADING_LAYER,
        "versions": versions(),
        "numpy": np.__version__,
        "git": git_revision(),
        "loadavg_start": loadavg(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S %z"),
        "argv": sys.argv,
        "_cpu_start": (_cpu_busy_s(), _own_cpu_s(), time.monotonic()),
    }
    info["probe_ms_start"] = speed_probe(info["numba_threads"])
    return info


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def finish_machine(info: dict) -> dict:
    """End of the run: load average, and ``other_cores``, the CPU time that processes other
    than this run (this process and its reaped children) used per second of the run, in
    cores: 0 on an idle machine, whatever this run's own thread count."""
    info["loadavg_end"] = loadavg()
    info["probe_ms_end"] = speed_probe(info.get("numba_threads"))
    info["finished"] = time.strftime("%Y-%m-%d %H:%M:%S %z")
    busy0, own0, t0 = info.pop("_cpu_start", (None, None, None))
    busy1, own1, t1 = _cpu_busy_s(), _own_cpu_s(), time.monotonic()
    if busy0 is not None and busy1 is not None and t1 > t0:
        info["run_cpu_s"] = own1 - own0
        info["other_cores"] = max(0.0, (busy1 - busy0) - (own1 - own0)) / (t1 - t0)
    return info


#: other processes' average use, in cores, from which a report calls the machine busy
BUSY_OTHER_CORES = 0.25


def busy_warning(info: dict, cores: int | None = None) -> str:
    """A line for the report when something else ran beside the benchmark.

    With ``other_cores`` (``finish_machine``): busy when other processes used 0.25 cores or
    more on average over the run. A record without ``other_cores`` has only the load
    average; for it the rule is the 1-minute figure at the start or the end reaching 1,
    which over-reports because the end figure counts the run's own threads, and the line
    says so. Children
    that are not waited for count as other processes: that errs towards "busy"."""
    la = info.get("loadavg_start") or [0.0]
    la_end = info.get("loadavg_end") or [0.0]
    other = info.get("other_cores")
    if other is not None:
        if other >= BUSY_OTHER_CORES:
            return (f"**Machine was busy**: other processes (and the hypervisor's steal time) "
                    f"used {other:.2f} of {info['cpu_count']} cores on average during the "
                    f"run; timings are noisy.")
        return ""
    if max(la[0], la_end[0]) >= 1.0:
        return (f"**Machine was busy** (1-min load average {la[0]:.2f} at start, "
                f"{la_end[0]:.2f} at end, {info['cpu_count']} cores, this run's own threads "
                f"included): timings are noisy.")
    return ""


def median(xs):
    xs = [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return statistics.median(xs) if xs else None


def rel(path) -> str:
    """``path`` relative to the repository root where it lies inside it."""
    p = Path(path).resolve()
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)


def write_results(name: str, data: dict, markdown: str, out: Path | str | None = None) -> Path:
    out = Path(out) if out else RESULTS
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
    (out / f"{name}.md").write_text(markdown.rstrip() + "\n")
    return out


def publish(res: dict, info: dict, render, study: str, quick: bool, name: str | None,
            out) -> int:
    """The end of a study's ``main``: the machine record closed into ``res``, the table
    rendered, written as ``NAME.{md,json}`` (``NAME``: ``name``, else ``study`` with
    ``_quick`` for a quick run) under ``out`` (default :data:`RESULTS`) and printed.
    Returns 0, the exit status."""
    res["machine"] = finish_machine(info)
    md = render(res)
    name = name or (f"{study}_quick" if quick else study)
    out = write_results(name, res, md, out)
    print(md)
    print(f"\nwrote {out / name}.md and .json")
    return 0


def _json_default(o):
    import numpy as np

    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o)}")


def machine_md(info: dict) -> list[str]:
    v = info["versions"]
    lines = [f"Machine: {info['cpu_count']} CPUs ({info['cpu_model']}), "
             f"Numba {v['numba']} with {info['numba_threads']} threads "
             f"({info['numba_threading_layer']} layer), numpy {v['numpy']}, "
             f"Python {v['python']}, sphsolid {v['sphsolid']} (git {info['git']}). "
             f"Load average (1, 5, 15 min) {info['loadavg_start']} at start, "
             f"{info.get('loadavg_end')} at end; {info['started']}."
             + (f" Other processes (and the hypervisor's steal time) used "
                f"{info['other_cores']:.2f} cores on average during the run (CPU time of the "
                f"whole machine less this run's)."
                if info.get("other_cores") is not None else "")
             + (f" Speed probe (`_common.speed_probe`, {info['numba_threads']} threads): "
                f"{info['probe_ms_start']:.2f} ms at start, {info['probe_ms_end']:.2f} ms at "
                f"end." if info.get("probe_ms_start") is not None
                and info.get("probe_ms_end") is not None else "")]
    warn = busy_warning(info)
    if warn:
        lines += ["", warn]
    return lines


def md_table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        out.append("| " + " | ".join(_cell(x) for x in r) + " |")
    return out


def _cell(x) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        if x == 0:
            return "0"
        a = abs(x)
        if a >= 1000:
            return f"{x:,.0f}"
        if a >= 100:
            return f"{x:.1f}"
        if a >= 1:
            return f"{x:.2f}"
        if a >= 0.01:
            return f"{x:.3f}"
        return f"{x:.2e}"
    return str(x)


def peak_rss_bytes() -> int:
    """Peak resident set size of this process (Linux: ru_maxrss is in KiB)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(r * 1024) if sys.platform != "darwin" else int(r)


def current_rss_bytes() -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


# ------------------------------------------------------------------------- side by side
def restored(scene_path: str, out: str):
    """The simulation of ``scene_path`` restored from ``OUT``'s checkpoint (a run's last
    frame), with no frame start inside the next simulated second, so that timed steps are
    plain steps. ``sphsolid`` is imported here, at the call: in ``ab.py revision``'s timed
    process that is the revision's package, first on ``PYTHONPATH``."""
    from sphsolid import api, checkpoint
    from sphsolid.simulation import frame_times

    sim = api.simulation(scene_path)
    ck = checkpoint.read(f"{out}/{checkpoint.NAME}")
    # the checkpoint's own fingerprint: two revisions whose scene schemas differ (a key
    # added) fingerprint the same scene differently, and a timing needs the same state only
    t = float.fromhex(ck["meta"]["t_hex"])
    sc = sim.scene.simulation
    times = frame_times(max(sc.end_time, t + 1.0), sc.fps)  # through the checkpoint's frame
    checkpoint.restore(sim, ck, ck["meta"]["fingerprint"], times, out)
    sim.t_next_frame = sim.t + 1.0
    return sim


def timed(fn) -> tuple[float, float]:
    """(wall, CPU) seconds of one call of ``fn``: ``perf_counter`` and this process's
    ``process_time``, which the hypervisor's steal time on a shared machine disturbs less."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


def alternate(sides: dict, repeats: int) -> dict:
    """Each callable of ``sides`` called ``repeats`` times, in turn, the order reversed
    every other round (A B, B A, ...), so that a change of the machine's load falls on
    every side alike: ``{name: [(wall s, CPU s), ...]}``."""
    names = list(sides)
    out = {k: [] for k in names}
    for r in range(repeats):
        for k in (names if r % 2 == 0 else names[::-1]):
            out[k].append(timed(sides[k]))
    return out


def steps(sim, n: int):
    """A callable that advances ``sim`` by ``n`` steps."""
    def run():
        for _ in range(n):
            sim.step()
    return run
