"""Stopping studies cleanly: SIGTERM as an exception, worker pools that never outlive their parent.

A study (sweep, zoo, paper) runs its work in worker processes. When the user
presses Ctrl-C (SIGINT to the whole process group) or a scheduler sends SIGTERM
to the main process, the main process alone decides what happens: it cancels
the pending work, kills its workers at once, keeps what finished and raises
:class:`~smnn_pin.exceptions.Interrupted`, which the CLI turns into one line
and exit code 130 or 143.

* :func:`sigterm_raises`: while active, SIGTERM raises ``Interrupted(SIGTERM)``
  in the main thread (SIGINT already raises :class:`KeyboardInterrupt`).
* :func:`as_interrupted`: the signal behind a :class:`KeyboardInterrupt`.
* :func:`shielded`: while the kept results are written, further SIGINT/SIGTERM
  are noted, not raised (a second Ctrl-C cannot cut the table in half).
* :func:`worker_pool`: a ``spawn`` process pool whose workers ignore SIGINT
  (from their first instruction: the disposition is inherited through exec)
  and get SIGKILL when the parent dies (Linux ``PR_SET_PDEATHSIG``); when the
  block is left by an exception (an interrupt, an error), pending work is
  cancelled and every worker is killed before the exception goes on.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any, Callable, Iterator

from ..exceptions import Interrupted


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_sigterm(signum: int, frame: Any) -> None:
    raise Interrupted(signal.SIGTERM)


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """While active, SIGTERM raises :class:`~smnn_pin.exceptions.Interrupted` (main thread only).

    A handler the caller installed (not the default) is left alone.
    """
    if not _main_thread() or signal.getsignal(signal.SIGTERM) not in (signal.SIG_DFL, None):
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def as_interrupted(err: BaseException) -> Interrupted:
    """The :class:`Interrupted` of a KeyboardInterrupt (a plain one is SIGINT)."""
    return err if isinstance(err, Interrupted) else Interrupted(signal.SIGINT)


@contextlib.contextmanager
def shielded() -> Iterator[list[int]]:
    """While active, SIGINT and SIGTERM are recorded (in the yielded list), not raised."""
    if not _main_thread():
        yield []
        return
    seen: list[int] = []

    def note(signum: int, frame: Any) -> None:
        seen.append(signum)

    saved = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield seen
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)


def _worker_init(parent: int, init: Callable[..., None] | None, args: tuple[Any, ...]) -> None:
    """In each worker: ignore SIGINT, die with the parent, then the study's own initializer."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # no prctl: the parent still kills us on exit
            pass
    if os.getppid() != parent:  # the parent died before the line above took effect
        os._exit(1)
    if init is not None:
        init(*args)


class WorkerPool:
    """A ``spawn`` process pool whose workers leave SIGINT to the parent; see :func:`worker_pool`."""

    def __init__(self, workers: int, initializer: Callable[..., None] | None = None, initargs: tuple = ()):
        ctx = multiprocessing.get_context("spawn")  # no fork of a process with OpenMP threads
        self.workers = workers
        self.pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=ctx,
            initializer=_worker_init,
            initargs=(os.getpid(), initializer, initargs),
        )

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        """Submit a call; while workers are still being started, SIGINT is ignored in the parent.

        A worker starts with the parent's signal dispositions, so it ignores
        SIGINT from its first instruction; the parent ignores it only for the
        fork/exec of a new worker.
        """
        starting = len(getattr(self.pool, "_processes", None) or ()) < self.workers
        if not (starting and _main_thread()):
            return self.pool.submit(fn, *args)
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            return self.pool.submit(fn, *args)
        finally:
            signal.signal(signal.SIGINT, previous)

    def kill(self) -> None:
        """Cancel pending work and kill every worker now (SIGKILL), then wait for them."""
        processes = list((getattr(self.pool, "_processes", None) or {}).values())
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.kill()
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.join(2.0)
        self.pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        """Normal end: wait for the workers to exit."""
        self.pool.shutdown(wait=True)


@contextlib.contextmanager
def worker_pool(
    workers: int, initializer: Callable[..., None] | None = None, initargs: tuple = ()
) -> Iterator[WorkerPool]:
    """A :class:`WorkerPool`; leaving the block by an exception kills the workers first."""
    pool = WorkerPool(workers, initializer, initargs)
    try:
        yield pool
    except BaseException:
        with shielded():
            pool.kill()
        raise
    pool.close()


def mark_interrupted(text: str, stop: dict[str, Any] | None, what: str) -> str:
    """``text`` with the banner of an interrupted study in front (``stop``: finished and runs), else as is.

    Args:
        text: The study's markdown.
        stop: The report's ``interrupted`` entry (``finished``, ``runs``), or None.
        what: What the banner says holds only the finished runs (``this report``, ``this table``).
    """
    if not stop:
        return text
    banner = f"**Interrupted**: {stop['finished']} of {stop['runs']} runs finished; {what} has only those."
    return banner + "\n\n" + text
