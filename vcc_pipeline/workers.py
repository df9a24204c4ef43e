"""Worker processes for backends that parallelise across processes.

Drake, PyBullet and FCL objects cannot be pickled, so workers rebuild their scene in an
initializer. :class:`WorkerPool` holds one such pool, started on first use, started anew
when its set-up changes, shut down at interpreter exit; its workers end when their
parent dies (after ``kill -9`` they would otherwise wait for work forever).

One executor abstraction, two places to run: local spawned processes, or, with
``[pipeline] executor = "ray"`` (the runner sets :func:`executor_scope`), Ray tasks on
a cluster (:class:`RayPool`, the same ``concurrent.futures`` interface), each worker
process running the same initializer once; the run's input files travel with the tasks
(:mod:`vcc_pipeline.inputs`). Ray is imported only then.
"""

from __future__ import annotations

import atexit
import contextlib
import contextvars
import ctypes
import ctypes.util
import importlib
import multiprocessing
import os
import re
import signal
import socket
import sys
import threading
import time
import weakref
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import InputError, VccError

if TYPE_CHECKING:
    from .inputs import InputBundle

__all__ = [
    "WorkerPool",
    "RayPool",
    "ClusterError",
    "connect_ray",
    "executor_scope",
    "exit_with_parent",
    "cluster_cpus",
    "sharded_visibility_graph",
]


class _Scope:
    """Where the pools started now run, and the run whose input files their tasks need."""

    def __init__(self, executor: str, address: str | None, config: Any = None, scene: Any = None) -> None:
        self.executor, self.address = executor, address
        self._config, self._scene = config, scene
        self._bundle: InputBundle | None = None

    def inputs(self, ray) -> InputBundle:
        """The files the run reads, packed once per run (none without a run)."""
        if self._bundle is None:
            from . import inputs

            files = [] if self._config is None else inputs.input_files(self._config, self._scene)
            self._bundle = inputs.pack(ray, files)
        return self._bundle


#: set by the runner for one run
_EXECUTOR: contextvars.ContextVar[_Scope | None] = contextvars.ContextVar("vcc_executor", default=None)


@contextlib.contextmanager
def executor_scope(
    executor: str, address: str | None = None, *, config: Any = None, scene: Any = None
) -> Iterator[None]:
    """Pools started inside run on ``executor`` ("local" or "ray", at ``address``). With
    Ray, the files the run of ``config`` reads (its ``scene`` object, if loaded, names
    those it refers to) travel with the tasks (:mod:`vcc_pipeline.inputs`)."""
    token = _EXECUTOR.set(_Scope(executor, address, config, scene))
    try:
        yield
    finally:
        _EXECUTOR.reset(token)


class ClusterError(VccError):
    """The Ray cluster cannot be reached (exit status 1)."""


def _probe(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast on a ``HOST:PORT`` (or ``ray://HOST:PORT``) nobody listens on: Ray
    itself retries for minutes before it gives up."""
    match = re.fullmatch(r"(?:ray://)?\[?([^\]]+?)\]?:(\d+)", address)
    if match is None:
        return  # "auto", "local", ...: Ray resolves those
    try:
        socket.create_connection((match[1], int(match[2])), timeout=timeout_s).close()
    except OSError as exc:
        raise ClusterError(
            f"cannot reach the Ray cluster at {address} ({exc.strerror or exc}); start it with "
            "`ray start --head` (docs/cluster.md) or check --address / RAY_ADDRESS"
        ) from None


def connect_ray(address: str | None = None, num_cpus: int | None = None):
    """The ``ray`` module, connected to the cluster at ``address`` (else ``RAY_ADDRESS``),
    or to a Ray started in this process with ``num_cpus`` CPUs when neither is given.
    Raises InputError when Ray is not installed, ClusterError when it cannot connect."""
    try:
        ray = importlib.import_module("ray")
    except ImportError:
        raise InputError(
            "the ray executor needs Ray, which is not installed: pip install 'vcc-pipeline[ray]' "
            "(or pip install 'ray>=2.9'); or use the local executor"
        ) from None
    if ray.is_initialized():
        return ray
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address is not None:
        _probe(address)
    kwargs = {} if address or num_cpus is None else {"num_cpus": num_cpus}
    try:
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False, **kwargs)
    except Exception as exc:  # Ray's own errors: connection, authentication, version
        raise ClusterError(
            f"cannot connect to the Ray cluster at {address or '(local)'}: {type(exc).__name__}: {exc}"
        ) from None
    return ray


_READY: dict[str, str] = {}  # in a Ray worker: initializer -> the pool it last ran for


def _ray_call(
    pool_id: str,
    bundle: InputBundle,
    initializer: Callable | None,
    initargs: tuple,
    fn: Callable,
    args: tuple,
    kwargs: dict,
):
    """One call of a :class:`RayPool`, in whichever Ray worker process runs it: the pool's
    initializer first, unless this process last ran it for this pool, with the paths of
    its arguments pointed at this node's copies of the run's input files."""
    if initializer is not None:
        name = f"{initializer.__module__}.{initializer.__qualname__}"
        if _READY.get(name) != pool_id:
            import ray

            from .inputs import active, localize, materialise

            root = materialise(ray, bundle)
            with active(bundle, root):
                initializer(*localize(initargs, bundle, root))
            _READY[name] = pool_id
    return fn(*args, **kwargs)


class RayPool(Executor):
    """A process pool's ``concurrent.futures`` interface over Ray tasks of one CPU each,
    at most ``workers`` at a time. Ray reuses its worker processes; each runs the
    initializer once per pool. Tasks (not actors) hold a CPU only while they run, so
    pools never wait for each other's idle workers; a task whose process dies is retried.
    ``inputs(ray)`` gives the run's input files (:mod:`vcc_pipeline.inputs`), which the
    initializer's arguments may name."""

    def __init__(
        self,
        workers: int,
        initializer: Callable | None,
        initargs: tuple,
        address: str | None = None,
        inputs: Callable[[Any], InputBundle] | None = None,
    ) -> None:
        import uuid

        from .inputs import InputBundle

        self._ray = connect_ray(address, num_cpus=workers)
        self._call = self._ray.remote(num_cpus=1, max_retries=3)(_ray_call)
        self._bundle = self._ray.put(inputs(self._ray) if inputs is not None else InputBundle(()))
        self._init = (uuid.uuid4().hex, initializer, self._ray.put(initargs))
        self._slots = threading.BoundedSemaphore(workers)

    def submit(self, fn, /, *args, **kwargs) -> Future:
        pool_id, initializer, initargs = self._init
        self._slots.acquire()  # released when a call ends: `workers` calls in flight at most
        future = self._call.remote(pool_id, self._bundle, initializer, initargs, fn, args, kwargs).future()
        future.add_done_callback(lambda _: self._slots.release())
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._init = (self._init[0], None, None)


def exit_with_parent(poll_s: float = 0.5) -> None:
    """Call in a worker process: it ends once its parent is gone. On Linux the kernel
    sends it SIGTERM then (``PR_SET_PDEATHSIG``), which also stops a worker busy in a
    native call that holds the GIL (a long IrisNp solve); elsewhere, and as a fallback,
    a daemon thread polls the parent's pid."""
    parent = os.getppid()
    _signal_on_parent_death(signal.SIGTERM)
    if os.getppid() != parent:  # the parent died before the kernel was told
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


#: prctl(2) option: the signal the kernel sends this process when its parent ends.
_PR_SET_PDEATHSIG = 1


def _signal_on_parent_death(signum: int) -> None:
    """Ask Linux to send ``signum`` to this process when its parent ends (a no-op
    elsewhere or when libc is not found)."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0)


def _bootstrap(initializer: Callable | None, initargs: tuple) -> None:
    exit_with_parent()
    if initializer is not None:
        initializer(*initargs)


class WorkerPool:
    """A lazily started pool of spawned worker processes (or Ray tasks, inside
    ``executor_scope("ray")``).

    ``get(workers, initializer, initargs)`` returns the running pool, or starts one
    (after stopping the old) when the arguments or the executor differ from those it
    was started with.
    """

    def __init__(self) -> None:
        self._pool: Executor | None = None
        self._key: tuple | None = None
        _LIVE.add(self)

    def get(self, workers: int, initializer: Callable | None = None, initargs: tuple = ()) -> Executor:
        scope = _EXECUTOR.get() or _Scope("local", None)
        executor, address = scope.executor, scope.address
        key = (executor, address, workers, initializer, initargs)
        if self._pool is not None and self._key != key:
            self.close()
        if self._pool is None and executor == "ray":
            self._pool = RayPool(workers, initializer, initargs, address, scope.inputs)
            self._key = key
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_bootstrap,
                initargs=(initializer, initargs),
            )
            self._key = key
        return self._pool

    @property
    def running(self) -> Executor | None:
        return self._pool

    def close(self, wait: bool = True) -> None:
        """Stop the workers (a broken pool is closed the same way before a retry)."""
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=True)
            self._pool = None
            self._key = None

    def __del__(self) -> None:  # pragma: no cover - garbage collection
        with contextlib.suppress(Exception):
            self.close(wait=False)


_LIVE: weakref.WeakSet[WorkerPool] = weakref.WeakSet()


@atexit.register
def _close_all() -> None:  # pragma: no cover - interpreter exit
    for pool in list(_LIVE):
        pool.close()


# -- the visibility graph's pairs, sharded over a pool --------------------------------------
_CHECKER = None  # the checker a worker rebuilt from the pipeline configuration


def _rebuild_checker(resolved: dict, source: str | None) -> None:
    """Worker initializer: the run's checker, built from its resolved configuration."""
    global _CHECKER
    from .config import load_pipeline_data
    from .scenes import load

    _CHECKER = load(load_pipeline_data(resolved, Path(source) if source else None)).checker


def _check_pairs(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    assert _CHECKER is not None, "worker initialiser did not run"
    return _CHECKER.check_segments(starts, ends)


def cluster_cpus(address: str | None = None) -> int:
    """The CPUs of the Ray cluster at ``address`` (connecting to it first)."""
    ray = connect_ray(address)
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def sharded_visibility_graph(ctx, points: np.ndarray, workers: int | None = None, shards_per_worker: int = 4):
    """The visibility graph of ``points`` with its pairs checked in ``workers`` workers of
    the run's executor (default: every CPU of the Ray cluster), ``shards_per_worker``
    shards each. Each worker rebuilds the checker from the pipeline configuration once.
    The same graph as ``ctx.checker.visibility_graph``: pairs keep their order."""
    from .checker import adjacency_from_pairs

    pts = np.asarray(points, dtype=float)
    k = pts.shape[0]
    iu, ju = np.triu_indices(k, 1)
    if workers is None:
        workers = cluster_cpus(ctx.config.pipeline.address)
    source = None if ctx.config.source is None else str(ctx.config.source)
    pool = ctx.memo(("vcc-visibility-pool",), WorkerPool).get(
        workers, _rebuild_checker, (ctx.config.resolved(), source)
    )
    shards = [c for c in np.array_split(np.arange(iu.shape[0]), shards_per_worker * workers) if c.size]
    futures = [pool.submit(_check_pairs, pts[iu[c]], pts[ju[c]]) for c in shards]
    visible = np.concatenate([f.result() for f in futures]) if futures else np.zeros(0, bool)
    return adjacency_from_pairs(k, iu[visible], ju[visible])
