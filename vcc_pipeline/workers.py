"""Worker processes for backends that parallelise across processes.

Drake, PyBullet and FCL objects cannot be pickled, so workers rebuild their scene in an
initializer. :class:`WorkerPool` holds one such pool, started on first use, started anew
when its set-up changes, shut down at interpreter exit; its workers end when their
parent dies (after ``kill -9`` they would otherwise wait for work forever).
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import threading
import time
import weakref
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

__all__ = ["WorkerPool", "exit_with_parent"]


def exit_with_parent(poll_s: float = 0.5) -> None:
    """Call in a worker process: a daemon thread ends the worker once its parent is gone."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _bootstrap(initializer: Callable | None, initargs: tuple) -> None:
    exit_with_parent()
    if initializer is not None:
        initializer(*initargs)


class WorkerPool:
    """A lazily started pool of spawned worker processes.

    ``get(workers, initializer, initargs)`` returns the running pool, or starts one
    (after stopping the old) when the arguments differ from those it was started with.
    """

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None
        self._key: tuple | None = None
        _LIVE.add(self)

    def get(self, workers: int, initializer: Callable | None = None,
            initargs: tuple = ()) -> ProcessPoolExecutor:
        key = (workers, initializer, initargs)
        if self._pool is not None and self._key != key:
            self.close()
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
    def running(self) -> ProcessPoolExecutor | None:
        return self._pool

    def close(self, wait: bool = True) -> None:
        """Stop the workers (a broken pool is closed the same way before a retry)."""
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=True)
            self._pool = None
            self._key = None

    def __del__(self) -> None:  # pragma: no cover - garbage collection
        try:
            self.close(wait=False)
        except Exception:
            pass


_LIVE: "weakref.WeakSet[WorkerPool]" = weakref.WeakSet()


@atexit.register
def _close_all() -> None:  # pragma: no cover - interpreter exit
    for pool in list(_LIVE):
        pool.close()
