"""Frames in parallel: a process pool over frames, with progress lines and an ETA.

Each frame is independent, so ``--jobs N`` worker processes (``spawn``ed: the GNU OpenMP
threading layer of Numba is not fork-safe) take frames from a queue; each worker uses
``max(1, cores // N)`` Numba threads, so N workers together use every core once. With
one job (or one frame) the frames run in this process, with every core's thread.

With ``--scheduler ADDRESS`` the frames go to a Dask cluster instead
(``dask.distributed``, ``pip install 'sphsolid[dask]'``): one task per frame, each run by
:func:`dask_call` on a worker with every Numba thread of its process (run the workers
with one thread each, ``dask worker ADDRESS --nthreads 1``, so they share the cores as the
local pool does). The workers must have sphsolid installed and see the run's folder at
the same path (a shared file system); each writes its frame's files there, so the
results are those of a local job.

Progress reuses :class:`sphsolid.io.progress.Progress`: one line redrawn in place on a
terminal, plain lines at most every 5 s otherwise; the ETA is the frames left over an
exponentially smoothed rate of frames per wall second. Frames found finished (skipped)
count as done but not in the rate.
"""
from __future__ import annotations

import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context

from ..io import interrupt
from ..io.progress import Progress, _fmt_eta


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class FrameProgress(Progress):
    """``<what> frame k: done/total (skipped s)  x.xx s/frame  ETA mm:ss``."""

    def __init__(self, what: str, total: int, quiet: bool = False, stream=None):
        super().__init__(total, float(total), stream=stream, quiet=quiet)
        self.what = what
        self.done = 0
        self.skipped = 0
        self.worked = 0
        self.frame_rate = None  # frames per wall second, smoothed
        self.t_last = time.perf_counter()

    def frame_done(self, k: int, skipped: bool) -> None:
        now = time.perf_counter()
        self.done += 1
        if skipped:
            self.skipped += 1
        else:
            self.worked += 1
            if now > self.t_last:
                r = 1.0 / (now - self.t_last)
                self.frame_rate = r if self.frame_rate is None else 0.7 * self.frame_rate + 0.3 * r
            self.t_last = now
        if self.quiet:
            return
        final = self.done == self.n
        left = self.n - self.done
        eta = left / self.frame_rate if self.frame_rate else (0.0 if final else float("nan"))
        spf = f"{1.0 / self.frame_rate:.2f} s/frame" if self.frame_rate else "-- s/frame"
        line = (f"{self.what} frame {k}: {self.done}/{self.n} "
                f"({self.skipped} already done)  {spf}  ETA {_fmt_eta(eta)}")
        if self.tty:
            self.stream.write("\r" + line.ljust(90) + ("\n" if final else ""))
            self.stream.flush()
        elif final or now - self.last_print >= self.interval:
            self.stream.write(line + "\n")
            self.stream.flush()
            self.last_print = now


_IN_FRAME = False  # in a pool worker: a frame is being made


def _stop(signum, frame):
    """SIGTERM in a pool worker. Between frames, or while the worker starts: end at once,
    silently (raising there prints 'Exception in initializer' tracebacks). In a frame:
    unwind it, so that its atomic writes remove their temporary files; :func:`worker_call`
    then ends the process (an exit raised into the frame would be caught by the pool as
    the frame's failure, and the worker would go on to the next frame queued to it)."""
    if not _IN_FRAME:
        os._exit(128 + signum)
    # once only: a second SIGTERM (the parent's, after the terminal's) must not cut short
    # the unwinding, which kills and reaps the frame's POV-Ray (left running otherwise)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise SystemExit(128 + signum)


def worker_call(fn, k, **kwargs):
    """One frame in a pool worker: ``fn(k, **kwargs)``; a stop ends the worker once the
    frame in hand has unwound."""
    global _IN_FRAME
    _IN_FRAME = True
    try:
        return fn(k, **kwargs)
    except SystemExit as exc:
        os._exit(exc.code if isinstance(exc.code, int) else 1)
    finally:
        _IN_FRAME = False


def set_threads(threads: int) -> None:
    """Numba threads for this process: ``threads`` clamped to 1 … the cores Numba has, 0
    for all of them (``sphsolid run --threads``, the mesh and render workers)."""
    import numba

    n = threads or numba.config.NUMBA_NUM_THREADS
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))


def _init_worker(threads: int) -> None:
    """A pool worker's set-up. Never call it in the command's own process: Ctrl-C would
    then be ignored there (``--jobs 1`` runs the frames in-process with
    :func:`set_threads` only).

    Ctrl-C reaches every process of the terminal's group: only the parent acts on it (it
    stops the workers, :func:`_stop_workers`); SIGTERM from the parent unwinds the frame in
    hand. A Ctrl-C in a worker's first moments, before this runs, ends that worker; the
    parent, which takes the same signal, then stops the others."""
    signal.signal(signal.SIGTERM, _stop)  # first: a stop while numba imports ends quietly
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    set_threads(threads)


def _stop_workers(pool, grace: float = 10.0) -> None:
    """Cancel the frames not started and end the workers now: SIGTERM (the frame in hand
    unwinds and removes its temporary file; finished files are complete, every write
    being a rename), then SIGKILL after ``grace`` seconds. ``shutdown(wait=False)``
    alone leaves the pool's exit handler waiting on workers that took the same Ctrl-C
    (a hang)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + grace
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)


def dask_call(fn, k, **kwargs):
    """One frame on a Dask worker: ``fn(k, threads=all of them, **kwargs)``."""
    import numba

    set_threads(0)
    return fn(k, threads=numba.get_num_threads(), **kwargs)


def connect(scheduler: str):
    """A ``dask.distributed`` client of the scheduler at ``scheduler``; a missing Dask or
    an unreachable scheduler is a :class:`~sphsolid.errors.ToolError` (exit 7)."""
    from ..errors import ToolError

    try:
        from dask.distributed import Client
    except ImportError:
        raise ToolError("--scheduler needs Dask: python -m pip install 'dask[distributed]' "
                        "(or sphsolid's [dask] extra)") from None
    try:  # waits up to Dask's distributed.comm.timeouts.connect (30 s unless configured)
        return Client(scheduler)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ToolError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there "
                        f"({type(exc).__name__}: {exc})") from None


def _run_on_dask(fn, frames, kwargs: dict, scheduler: str, progress) -> dict:
    from dask.distributed import as_completed

    results = {}
    client = connect(scheduler)
    futures = []
    try:
        futures = [client.submit(dask_call, fn, k, key=f"sphsolid-frame-{k}-{time.time_ns()}",
                                 pure=False, **kwargs) for k in frames]
        order = {f.key: k for f, k in zip(futures, frames)}
        for fut in as_completed(futures):
            k = order[fut.key]
            r = fut.result()  # re-raises the worker's exception
            results[k] = r
            progress.frame_done(k, r.get("skipped", False))
            interrupt.check()
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        client.close()
    return results


def run_frames(fn, frames, kwargs: dict, jobs: int, progress: FrameProgress,
               scheduler: str | None = None) -> list[dict]:
    """``fn(k, threads=..., **kwargs)`` for every frame k; results in frame order.

    ``fn`` must be a module-level function (it is pickled to the workers). The first
    exception from any frame cancels the frames not yet started and is raised here. With
    ``scheduler`` the frames run on that Dask cluster, not in local processes.
    """
    frames = list(frames)
    if scheduler and frames:
        results = _run_on_dask(fn, frames, kwargs, scheduler, progress)
        return [results[k] for k in frames]
    jobs = max(1, min(jobs, len(frames)))
    results = {}
    if jobs == 1:
        threads = cores()
        set_threads(threads)
        for k in frames:
            r = fn(k, threads=threads, **kwargs)
            results[k] = r
            progress.frame_done(k, r.get("skipped", False))
            interrupt.check()
        return [results[k] for k in frames]
    threads = max(1, cores() // jobs)
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn"),
                               initializer=_init_worker, initargs=(threads,))
    try:
        pending = {pool.submit(worker_call, fn, k, threads=threads, **kwargs): k
                   for k in frames}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                k = pending.pop(fut)
                r = fut.result()  # re-raises the worker's exception
                results[k] = r
                progress.frame_done(k, r.get("skipped", False))
            interrupt.check()
    except BaseException:
        _stop_workers(pool)
        raise
    pool.shutdown(wait=True)
    return [results[k] for k in frames]
