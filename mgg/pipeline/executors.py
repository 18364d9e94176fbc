"""Executors: map per-pair tasks over a local process pool or a Ray cluster.

A :class:`Task` is a picklable ``(function, args)`` whose result is one output file (normally a
shard). Both executors have the same interface: :meth:`Executor.submit` a task, then
:meth:`Executor.next_done` returns finished tasks in completion order. Tasks that fail with an
unexpected exception (or whose worker dies) are retried up to ``retries`` times; an
:class:`~mgg.errors.MggError` (a deterministic, explained failure) and a full disk are not
retried. :func:`map_tasks` runs a batch, skipping tasks whose output shard is already complete.

The executors only move tasks: results depend on the task's arguments alone (every stage derives
its randomness from the run seed and the pair), so a Ray run equals a local run for the same seed.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import errno
import heapq
import logging
import multiprocessing
import os
import signal
import socket
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mgg.errors import DiskFull, MggError, NotAllowed, WorkerLost

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(*args)``, writing ``output`` (a shard path, or None if it writes none).

    ``fn`` must be a module-level function and ``args`` picklable, so the task can run in another
    process or on another machine.
    """

    stage: str
    key: str  # the pair, e.g. "franka/mug", for logs and the manifest
    fn: Callable[..., Any]
    args: tuple = ()
    output: Path | None = None
    priority: int = 0  # lower runs first among queued tasks; equal: in submission order


@dataclass
class TaskResult:
    """What became of one task."""

    task: Task
    value: Any = None  # fn's return value
    error: str = ""  # one line; empty if the task succeeded
    exception: BaseException | None = field(default=None, repr=False)
    duration: float = 0.0  # [s] spent in the worker on the last try
    tries: int = 0
    skipped: bool = False  # the output was complete before the task ran
    worker: str = ""  # host:pid of the worker that ran the last try

    @property
    def ok(self) -> bool:
        return not self.error


_DISK_FULL_TEXT = (os.strerror(errno.ENOSPC), os.strerror(errno.EDQUOT), f"errno = {errno.ENOSPC}")


def is_disk_full(exc: BaseException | None) -> bool:
    """True if ``exc`` (or what it wraps) says the disk is full (ENOSPC) or over quota (EDQUOT).

    HDF5 reports a failed write from deep inside h5py, sometimes as a RuntimeError whose text
    carries the errno, so the message is checked as well as ``OSError.errno``.
    """
    seen = 0
    while exc is not None and seen < 8:
        if isinstance(exc, DiskFull):
            return True
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
            return True
        if any(t in str(exc) for t in _DISK_FULL_TEXT):
            return True
        exc = getattr(exc, "cause", None) or exc.__cause__ or exc.__context__
        seen += 1
    return False


def _retryable(exc: BaseException) -> bool:
    return not isinstance(exc, (MggError, WorkerLost)) and not is_disk_full(exc)


def _one_line(exc: BaseException) -> str:
    msg = str(exc).strip().splitlines()
    text = msg[0] if msg else ""
    return text if isinstance(exc, MggError) else f"{type(exc).__name__}: {text}"


def call_task(fn: Callable[..., Any], args: tuple) -> tuple[Any, float, str]:
    """Run ``fn(*args)`` in a worker; returns (value, duration [s], "host:pid")."""
    t0 = time.perf_counter()
    try:
        value = fn(*args)
    except MggError:
        raise  # an explained failure: its one-line message says it all
    except Exception:
        # the driver only sees the exception; keep the traceback in the worker's log (run.log)
        log.warning("%s failed:\n%s", getattr(fn, "__name__", fn), traceback.format_exc())
        raise
    return value, time.perf_counter() - t0, f"{socket.gethostname()}:{os.getpid()}"


class Executor:
    """Common part: a priority queue, tries and retries. Subclasses implement the transport.

    Only about two tasks per worker are handed to the transport at a time; the rest wait here,
    so a task submitted later with a lower ``priority`` (e.g. labelling a pair whose candidates
    are ready) overtakes queued ones, and stopping drops the queue at once.
    """

    name = "base"

    def __init__(self, retries: int = 2) -> None:
        self.retries = int(retries)
        self._done: collections.deque[TaskResult] = collections.deque()
        self._tries: dict[int, int] = {}
        self._queue: list[tuple[int, int, Task]] = []
        self._seq = 0

    # -- transport, per subclass
    def _launch(self, task: Task) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _wait(self) -> list[tuple[Task, Any, BaseException | None]]:  # pragma: no cover
        """Block until at least one launched task ends: [(task, (value, dur, worker) | None, exc)]."""
        raise NotImplementedError

    @property
    def in_flight(self) -> int:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self, cancel: bool = False) -> None:
        """Release workers; ``cancel`` drops queued tasks and stops running ones."""

    @property
    def workers(self) -> int:
        return 1

    @property
    def capacity(self) -> int:
        """Tasks handed to the transport at once: two per worker keeps every worker busy."""
        return 2 * self.workers

    # -- public
    def submit(self, task: Task) -> None:
        self._tries[id(task)] = 0
        heapq.heappush(self._queue, (task.priority, self._seq, task))
        self._seq += 1
        self._fill()

    def _fill(self) -> None:
        while self._queue and self.in_flight < self.capacity:
            self._start(heapq.heappop(self._queue)[2])

    def _start(self, task: Task) -> None:
        self._tries[id(task)] += 1
        self._launch(task)

    def _drop_queue(self) -> None:
        for _, _, task in self._queue:
            self._tries.pop(id(task), None)
        self._queue.clear()

    @property
    def pending(self) -> int:
        """Tasks submitted whose final result has not been returned yet."""
        return self.in_flight + len(self._queue) + len(self._done)

    def next_done(self) -> TaskResult:
        """The next finished task (success or final failure), blocking until there is one."""
        while not self._done:
            self._fill()
            if self.in_flight == 0:
                raise RuntimeError("next_done() called with no task pending")
            for task, out, exc in self._wait():
                tries = self._tries[id(task)]
                if exc is None:
                    value, duration, worker = out
                    self._tries.pop(id(task))
                    self._done.append(TaskResult(task, value=value, duration=duration,
                                                 tries=tries, worker=worker))
                    continue
                if _retryable(exc) and tries <= self.retries:
                    log.warning("%s %s failed (try %d of %d), retrying: %s", task.stage, task.key,
                                tries, self.retries + 1, _one_line(exc))
                    self._start(task)
                    continue
                self._tries.pop(id(task))
                self._done.append(TaskResult(task, error=_one_line(exc), exception=exc,
                                             tries=tries))
        self._fill()
        return self._done.popleft()

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(cancel=exc_type is not None)


# ---------------------------------------------------------------------------------------- local


def _set_parent_death_signal() -> None:
    """Linux: die with the driver (the parent under spawn), so a SIGKILLed run leaves no worker
    writing into its folder."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - no prctl
        pass
    if os.getppid() == 1:  # the parent died before prctl took effect
        os._exit(1)


def _watch_driver(driver_pid: int) -> None:
    """Exit as soon as the driver process is gone (any platform, any start method)."""
    import threading

    def watch() -> None:
        while True:
            time.sleep(1.0)
            try:
                os.kill(driver_pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # pragma: no cover - pid reused by another user's process
                os._exit(1)

    threading.Thread(target=watch, name="mgg-driver-watch", daemon=True).start()


def _log_unraisable(u) -> None:
    log.debug("ignored in %r: %s", u.object, u.exc_value)


def _init_worker(log_file: str, level: int, driver_pid: int) -> None:
    # Ctrl-C is the driver's business: it stops the workers itself
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _set_parent_death_signal()
    _watch_driver(driver_pid)
    # one process per core already; keep numerical libraries from adding threads of their own
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    # a worker's errors reach the driver as task results; its stderr is the user's terminal:
    # a log write on a full disk, or h5py failing to flush a file it is closing, stays quiet
    logging.raiseExceptions = False
    sys.unraisablehook = _log_unraisable
    root = logging.getLogger()
    root.setLevel(level)
    if log_file:
        # whatever a worker prints (h5py, MuJoCo, C libraries) goes to the run's log, not over the
        # driver's progress bar
        try:
            fd = os.open(log_file, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            sys.stderr.flush()
            os.dup2(fd, 2)
            os.close(fd)
        except OSError:
            pass
        h = logging.FileHandler(log_file, encoding="utf-8")
        h.setFormatter(logging.Formatter(
            "%(asctime)s %(levelname)s [worker %(process)d] %(name)s: %(message)s"))
        root.addHandler(h)


def _mp_context() -> multiprocessing.context.BaseContext:
    # spawn, never fork: MuJoCo, BLAS and the driver's threads do not survive a fork. (Not
    # forkserver either: its workers are children of the server, which outlives a SIGKILLed
    # driver, so they would go on writing into the run folder.)
    return multiprocessing.get_context("spawn")


class LocalExecutor(Executor):
    """A pool of worker processes on this machine (spawn start method, never fork).

    ``jobs`` = number of processes; 0 = one per core. A worker that dies (segfault, OOM kill)
    breaks the pool: it is rebuilt and the tasks that were in it are tried again.
    """

    name = "local"

    def __init__(self, jobs: int = 0, retries: int = 2, log_file: str | os.PathLike = "",
                 log_level: int = logging.INFO) -> None:
        super().__init__(retries)
        self.jobs = int(jobs) or (os.cpu_count() or 1)
        self._log_file = str(log_file)
        self._log_level = log_level
        self._pool: cf.ProcessPoolExecutor | None = None
        self._futures: dict[cf.Future, Task] = {}

    @property
    def workers(self) -> int:
        return self.jobs

    def _ensure_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(
                max_workers=self.jobs, mp_context=_mp_context(), initializer=_init_worker,
                initargs=(self._log_file, self._log_level, os.getpid()))
        return self._pool

    def _launch(self, task: Task) -> None:
        pool = self._ensure_pool()
        try:
            fut = pool.submit(call_task, task.fn, task.args)
        except cf.process.BrokenProcessPool:
            self._discard_pool()
            fut = self._ensure_pool().submit(call_task, task.fn, task.args)
        self._futures[fut] = task

    @property
    def in_flight(self) -> int:
        return len(self._futures)

    def _discard_pool(self) -> None:
        if self._pool is not None:
            self._kill_workers()
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def _kill_workers(self) -> None:
        # ProcessPoolExecutor has no public terminate(); its worker table is the only handle
        procs = getattr(self._pool, "_processes", None) or {}
        for p in list(procs.values()):
            if p.is_alive():
                p.kill()
        for p in list(procs.values()):
            p.join(timeout=5)

    def _wait(self) -> list[tuple[Task, Any, BaseException | None]]:
        done, _ = cf.wait(list(self._futures), return_when=cf.FIRST_COMPLETED)
        out = []
        broken = False
        for fut in done:
            task = self._futures.pop(fut)
            exc = fut.exception()
            if isinstance(exc, cf.process.BrokenProcessPool):
                broken = True
                exc = RuntimeError("worker process died (killed or crashed)")
            out.append((task, None if exc else fut.result(), exc))
        if broken:
            # every other task of the broken pool fails the same way: collect them now, so they
            # are tried again in a fresh pool
            for fut in list(self._futures):
                task = self._futures.pop(fut)
                out.append((task, None, RuntimeError("worker process died (killed or crashed)")))
            self._discard_pool()
        return out

    def close(self, cancel: bool = False) -> None:
        if cancel:
            self._drop_queue()
        if self._pool is None:
            return
        if cancel:
            self._discard_pool()
        else:
            self._pool.shutdown(wait=True)
            self._pool = None
        self._futures.clear()


# ------------------------------------------------------------------------------------------ ray


class RayExecutor(Executor):
    """Tasks as Ray remote functions, on a cluster (``address``) or a local Ray instance.

    Ray is imported here only. If Ray is already initialised in this process that instance is
    used; otherwise ``ray.init(address=address or None)`` connects to a cluster or starts a
    local one (shut down again by :meth:`close`). Worker deaths are retried by Ray itself
    (``max_retries``), task exceptions by :class:`Executor`. Workers must be able to import
    ``mgg`` and to read and write the output folder (shared storage on a cluster).
    """

    name = "ray"

    def __init__(self, address: str = "", retries: int = 2, num_cpus: int | None = None) -> None:
        super().__init__(retries)
        try:
            import ray
        except ImportError:
            raise MggError("the Ray executor needs Ray: pip install 'mgg[ray]' "
                           "(or use --executor local)") from None
        self._ray = ray
        self._owns = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                      "configure_logging": False}
            if address:
                kwargs["address"] = address
            elif num_cpus:
                kwargs["num_cpus"] = num_cpus
            try:
                ray.init(**kwargs)
            except (ConnectionError, RuntimeError, ValueError) as e:
                where = address or "a local instance"
                raise MggError(f"cannot start Ray ({where}): {str(e).splitlines()[0]}; check "
                               "--address (e.g. 'auto' on a cluster node, or ray://HOST:10001)"
                               ) from None
            self._owns = True
        self._remote = ray.remote(call_task).options(num_cpus=1, max_retries=self.retries)
        self._cpus, self._cpus_at = 1, -1e9
        self._refs: dict[Any, Task] = {}

    @property
    def workers(self) -> int:
        """CPUs of the cluster (looked up at most every 30 s: an autoscaler may add nodes)."""
        now = time.monotonic()
        if now - self._cpus_at > 30:
            try:
                self._cpus = max(1, int(self._ray.cluster_resources().get("CPU", 1)))
            except Exception:  # pragma: no cover - cluster gone; keep the last count
                pass
            self._cpus_at = now
        return self._cpus

    def _launch(self, task: Task) -> None:
        self._refs[self._remote.remote(task.fn, task.args)] = task

    @property
    def in_flight(self) -> int:
        return len(self._refs)

    def _wait(self) -> list[tuple[Task, Any, BaseException | None]]:
        ray = self._ray
        ready, _ = ray.wait(list(self._refs), num_returns=1)
        out = []
        for ref in ready:
            task = self._refs.pop(ref)
            try:
                out.append((task, ray.get(ref), None))
            except ray.exceptions.RayTaskError as e:
                cause = getattr(e, "cause", None)
                out.append((task, None, cause if isinstance(cause, BaseException) else e))
            except ray.exceptions.RayError as e:  # worker or node died on all of Ray's tries
                lines = str(e).strip().splitlines() or [type(e).__name__]
                out.append((task, None, WorkerLost(f"Ray: {lines[0]}")))
        return out

    def close(self, cancel: bool = False) -> None:
        if cancel:
            self._drop_queue()
            for ref in list(self._refs):
                try:
                    self._ray.cancel(ref, force=True)
                except Exception:  # already finished or gone
                    pass
        self._refs.clear()
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
            self._owns = False


def make_executor(kind: str = "local", *, jobs: int = 0, address: str = "", retries: int = 2,
                  log_file: str | os.PathLike = "", log_level: int = logging.INFO) -> Executor:
    """An executor by name: "local" (process pool of ``jobs``) or "ray" (cluster at ``address``)."""
    if kind == "local":
        return LocalExecutor(jobs, retries, log_file=log_file, log_level=log_level)
    if kind == "ray":
        return RayExecutor(address, retries, num_cpus=jobs or None)
    raise NotAllowed("executor.kind", kind, ("local", "ray"))


# ----------------------------------------------------------------------------------- map tasks


def output_complete(task: Task) -> bool:
    """True if the task's output shard exists and is complete (so the task need not run)."""
    from mgg.io.shards import is_complete

    return task.output is not None and is_complete(task.output)


def map_tasks(executor: Executor, tasks: Iterable[Task],
              skip_complete: bool = True) -> Iterator[TaskResult]:
    """Run ``tasks`` and yield their results in completion order.

    Tasks whose output shard is already complete are yielded first as ``skipped`` without running.
    An output file that exists but is not a complete shard (e.g. damaged by a copy) is moved
    aside (``<name>.corrupt``) so the stage writes it again.
    """
    todo = []
    for t in tasks:
        if skip_complete and t.output is not None:
            if output_complete(t):
                yield TaskResult(t, value=t.output, skipped=True)
                continue
            remove_incomplete(t.output)
        todo.append(t)
    for t in todo:
        executor.submit(t)
    while executor.pending:
        yield executor.next_done()


def remove_incomplete(path: Path) -> bool:
    """Move ``path`` aside (``<name>.corrupt``, never deleted) if it exists but is not a
    complete shard, so its task writes it again; True if it moved it."""
    from mgg.io.shards import shard_problem
    from mgg.pipeline.folder import move_aside

    p = Path(path)
    problem = shard_problem(p)
    if problem is None or problem == "missing":
        return False
    _refuse_other_version(p)
    move_aside(p, problem)
    return True


def _refuse_other_version(path: Path) -> None:
    """Never delete a readable shard written by another schema version: stop and say so."""
    from mgg.io import schema
    from mgg.io.shards import stored_schema_version

    version = stored_schema_version(path)  # None: unreadable (truncated or damaged)
    if version is not None and version not in schema.SUPPORTED_VERSIONS:
        raise MggError(f"{path}: shard of schema version {version}, which this mgg cannot "
                       "read; upgrade mgg or use another --out folder")
