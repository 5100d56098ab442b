"""The server's child processes: one forkserver, with the modules its children need
imported once.

Children fork from a clean single-threaded server (not from a threaded web worker). A
module whose code runs in children names itself with :func:`preload` when it is imported;
the forkserver, started by :func:`start` (or the first :func:`context`), imports them all.
A module named after the forkserver started is imported by each child that needs it.
"""

from __future__ import annotations

import multiprocessing as mp
import multiprocessing.forkserver

_PRELOAD: list[str] = []


def preload(*modules: str) -> None:
    """Have the forkserver import ``modules`` (dotted names) when it starts."""
    _PRELOAD.extend(m for m in modules if m not in _PRELOAD)


def context() -> mp.context.BaseContext:
    """The context for the server's child processes."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(_PRELOAD))
    return ctx


def start() -> None:
    """Start the forkserver now (its imports and compiled kernels take ~2 s), so that the
    first upload does not wait for them."""
    context()
    multiprocessing.forkserver.ensure_running()
