"""Executors: where the chunks of a campaign are flown.

* :class:`LocalExecutor` (the default): a ``ProcessPoolExecutor`` of ``workers`` processes
  (default: every core), started with ``spawn`` and single-threaded numerical libraries.
  Each process loads the compiled loop from Numba's on-disk cache once.
* :class:`DaskExecutor`: a ``distributed.Client`` on a scheduler address
  (``tcp://host:8786``), or on a ``LocalCluster`` of ``workers`` single-threaded processes
  when the address is ``local``.

Both yield ``(chunk_number, rows)`` as chunks finish; the caller stores them and the final
results are sorted by run index, so the outcome does not depend on the executor, on the
number of workers or on the order in which chunks finish.

A stage kind registered at run time in this process (:func:`octoftc.sim.registry.added_kinds`)
is registered in every worker before it warms up; its module must be importable there (a
local worker is spawned with this process's ``sys.path``).
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager

from ..errors import ConfigError
from .runner import SINGLE_THREAD_ENV, run_chunk, warm_up


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def make_chunks(indices: list[int], workers: int, chunk_size: int | None = None) -> list[list[int]]:
    """Split run indices into chunks (tasks), in order.

    Default: *guided* sizes, each a quarter of the remaining runs' share per worker (at
    most 32, at least 1): big chunks first to amortise the per-task overhead, small ones at
    the end so that no worker idles long while another finishes (runs that diverge stop
    early, so chunk durations vary). ``chunk_size``: fixed size instead.
    """
    n = len(indices)
    if chunk_size is not None:
        return [indices[i:i + chunk_size] for i in range(0, n, chunk_size)]
    out, i, w = [], 0, max(1, workers)
    while i < n:
        size = max(1, min(32, -(-(n - i) // (4 * w))))
        out.append(indices[i:i + size])
        i += size
    return out


@contextmanager
def _single_thread_env():
    """Set the single-thread variables while worker processes start (they inherit them)."""
    old = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


_BARRIER = None
_PR_SET_PDEATHSIG = 1


def exit_with_parent(parent_pid: int, poll_s: float = 0.5) -> str:
    """Make this (worker) process end when its parent ``parent_pid`` dies, even by SIGKILL.

    On Linux the kernel delivers SIGKILL to this process when its parent exits
    (``prctl(PR_SET_PDEATHSIG)``), which works even while the worker runs compiled code that
    holds the GIL. A daemon thread polling ``os.getppid()`` every ``poll_s`` seconds backs it
    up (and is the mechanism elsewhere). Returns the mechanism(s) in force.
    """
    how = []
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
                how.append("pdeathsig")
        except (OSError, AttributeError):  # pragma: no cover
            pass
    if os.getppid() != parent_pid:  # the parent died before we asked
        os._exit(1)

    def watch():
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(poll_s)

    threading.Thread(target=watch, name="octoftc-parent-watchdog", daemon=True).start()
    how.append("watchdog")
    return "+".join(how)


def _init_worker(barrier=None, parent_pid: int | None = None, kinds: dict | None = None) -> None:
    global _BARRIER
    _BARRIER = barrier
    if parent_pid is not None:
        exit_with_parent(parent_pid)
    if kinds:
        _add_kinds(kinds)
    warm_up()


def _added_kinds() -> dict:
    """The stage kinds registered at run time in this process (:func:`octoftc.sim.registry.added_kinds`),
    handed to every worker: a spawned process starts from the shipped tables."""
    from ..sim.registry import added_kinds

    return added_kinds()


def _add_kinds(kinds: dict) -> None:
    from ..sim.registry import add_kinds

    add_kinds(kinds)


def _ready() -> int:
    """Start-up handshake: each worker takes exactly one of these (they wait for each other)."""
    if _BARRIER is not None:
        _BARRIER.wait(timeout=300)
    return os.getpid()


def capped_workers(workers: int | None, oversubscribe: bool = False) -> tuple[int, str | None]:
    """``(workers to start, warning or None)``: the default is every core; more than the
    cores is capped at the core count (with a warning) unless ``oversubscribe``."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"invalid sweep option --workers = {workers!r}: must be an integer >= 1",
                          field="--workers", value=workers)
    cores = default_workers()
    if workers is None:
        return cores, None
    if workers > cores and not oversubscribe:
        return cores, (f"--workers {workers} is more than the {cores} core(s) available: using {cores} "
                       "(give --oversubscribe to start more)")
    return workers, None


class InlineExecutor:
    """Flies the chunks one after another in this process: the same :func:`run_chunk` as the
    pools, without their start-up (tests, debugging with breakpoints, a single core)."""

    name = "inline"
    workers = 1
    warning = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map_chunks(self, spec_json: str, chunks: list[list[int]]) -> Iterator[tuple[int, list[dict]]]:
        for k, ch in enumerate(chunks):
            yield k, run_chunk(spec_json, ch)


class LocalExecutor:
    """Flies chunks on ``workers`` local processes (default: every core; more than the cores
    only with ``oversubscribe``). Workers end when this process dies (:func:`exit_with_parent`)."""

    name = "local"

    def __init__(self, workers: int | None = None, oversubscribe: bool = False):
        self.workers, self.warning = capped_workers(workers, oversubscribe)
        self._pool: ProcessPoolExecutor | None = None
        self._env = None

    def __enter__(self):
        self._env = _single_thread_env()
        self._env.__enter__()
        ctx = mp.get_context("spawn")
        barrier = ctx.Barrier(self.workers)
        self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=_init_worker,
                                         initargs=(barrier, os.getpid(), _added_kinds()))
        try:
            # start every worker now (each loads the compiled loop once), so that the
            # campaign starts on all cores at once and start-up failures show here
            pids = [f.result() for f in [self._pool.submit(_ready) for _ in range(self.workers)]]
            self.pids = sorted(set(pids))
        except BaseException:
            self.__exit__(*sys.exc_info())
            raise
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            procs = list((getattr(self._pool, "_processes", None) or {}).values())
            if exc[0] is not None:  # interrupted: do not leave workers flying
                for p in procs:
                    if p.is_alive():
                        p.terminate()
            self._pool.shutdown(wait=exc[0] is None, cancel_futures=True)
            self._pool = None
        self._env.__exit__(*exc)
        return False

    def map_chunks(self, spec_json: str, chunks: list[list[int]]) -> Iterator[tuple[int, list[dict]]]:
        pool = self._pool
        # keep at most 2 chunks per worker in flight: a kill loses little, and submission
        # order (run index order) is kept roughly in the finishing order
        pending = {}
        it = iter(enumerate(chunks))
        limit = 2 * self.workers

        def fill():
            while len(pending) < limit:
                try:
                    k, ch = next(it)
                except StopIteration:
                    return
                pending[pool.submit(run_chunk, spec_json, ch)] = k

        fill()
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=lambda f: pending[f]):
                k = pending.pop(fut)
                yield k, fut.result()
            fill()


class DaskExecutor:
    """Flies chunks on a Dask cluster: ``address`` ``tcp://...`` or ``local`` (LocalCluster)."""

    name = "dask"

    def __init__(self, address: str, workers: int | None = None, oversubscribe: bool = False):
        if not isinstance(address, str) or not (address == "local" or "://" in address or ":" in address):
            raise ConfigError(f"invalid sweep option --scheduler = {address!r}: give 'local' (a LocalCluster) or "
                              "a scheduler address like tcp://host:8786", field="--scheduler", value=address)
        self.address = address
        self.requested_workers = workers
        if address == "local":
            self.workers, self.warning = capped_workers(workers, oversubscribe)
        else:
            self.workers, self.warning = capped_workers(workers, True)
        self.client = None
        self.cluster = None
        self._env = None

    def __enter__(self):
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover
            raise ConfigError(f"--scheduler needs the 'distributed' package: {exc}", field="--scheduler",
                              value=self.address) from None
        self._env = _single_thread_env()
        self._env.__enter__()
        if self.address == "local":
            self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=40)
            self.client = Client(self.cluster)
            self.client.wait_for_workers(self.workers, timeout=120)
        else:
            try:
                self.client = Client(self.address, timeout="20s")
            except (OSError, TimeoutError) as exc:
                self._env.__exit__(None, None, None)
                raise ConfigError(f"invalid sweep option --scheduler = {self.address!r}: cannot connect ({exc})",
                                  field="--scheduler", value=self.address) from None
            n = len(self.client.scheduler_info().get("workers", {}))
            self.workers = max(1, n)
        kinds = _added_kinds()
        if kinds:  # the workers import the kinds' modules by path: they must be importable there
            self.client.run(_add_kinds, kinds)
        self.client.run(warm_up)
        return self

    def __exit__(self, *exc):
        try:
            if self.client is not None:
                self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            self._env.__exit__(*exc)
        return False

    def map_chunks(self, spec_json: str, chunks: list[list[int]]) -> Iterator[tuple[int, list[dict]]]:
        from distributed import as_completed

        futs = {}
        for k, ch in enumerate(chunks):
            f = self.client.submit(run_chunk, spec_json, ch, pure=False)
            futs[f] = k
        for fut in as_completed(futs):
            yield futs[fut], fut.result()


def make_executor(scheduler: str | None = None, workers: int | None = None, oversubscribe: bool = False):
    """The executor for ``--scheduler`` (None = local processes) and ``--workers``
    (capped at the core count unless ``oversubscribe``; see :func:`capped_workers`)."""
    if scheduler is None or scheduler == "":
        return LocalExecutor(workers, oversubscribe)
    return DaskExecutor(scheduler, workers, oversubscribe)
