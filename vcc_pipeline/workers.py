"""Helpers for backends that run work in child processes."""

from __future__ import annotations

import os
import threading
import time

__all__ = ["exit_with_parent"]


def exit_with_parent(poll_s: float = 0.5) -> None:
    """Call in a worker process's initializer: the worker ends when its parent dies.

    A pool's workers otherwise wait forever for work when the run is killed with
    ``kill -9`` (the parent cannot tell them to stop). A daemon thread polls the parent
    id and leaves with ``os._exit`` once the worker has been re-parented.
    """
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
