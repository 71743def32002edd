"""A run's per-sample arrays written to disk as it goes: :class:`Recorder`, and :func:`read_parts`.

The recorder holds one buffer of ``chunk`` rows per named array. When the buffers are full
(and on :meth:`Recorder.flush` / :meth:`Recorder.close`) their rows go to the sinks (e.g.
the metrics computed on the fly, at the full rate), then every ``every``-th row is appended
to ``<folder>/trajectory.parts/<name>.npy``. The bytes held in memory are the buffers' —
``chunk`` rows, whatever the horizon.

The files are plain ``.npy`` files (``numpy.lib.format``): a header that numpy writes with
room for the row count to grow, then the rows. After each flush the header is rewritten in
place with the rows written so far, so a process killed between two flushes leaves files
that :func:`read_parts` (and ``numpy.load``) read up to the last flush. The rows are
written with ``write()``, not through a memory map: pages of a mapped file count in the
process's resident memory until the kernel writes them back and drops them, and a long run
would grow that; written pages only sit in the kernel's page cache.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import IO, Any, Callable, Iterator, Mapping, Sequence

import numpy as np
from numpy.lib import format as npy_format

from ..exceptions import ConfigurationError

__all__ = ["PARTS", "Recorder", "Sink", "npy_header", "part_blocks", "read_parts"]

#: The folder of a recorder's files, inside the run's folder.
PARTS = "trajectory.parts"

#: ``sink(block, row0)``: the rows ``row0 .. row0 + m`` of every array (name -> (m, ...)), at
#: the full rate, before they are written. The arrays are views of the buffers, valid for
#: the call only.
Sink = Callable[[Mapping[str, np.ndarray], int], None]


def npy_header(fp: IO[bytes]) -> tuple[tuple[int, ...], np.dtype[Any], bool]:
    """Read the magic and header of an ``.npy`` stream: (shape, dtype, fortran order).

    The stream is left at the first byte of the data.
    """
    version = npy_format.read_magic(fp)
    read = npy_format.read_array_header_1_0 if version == (1, 0) else npy_format.read_array_header_2_0
    shape, fortran, dtype = read(fp)
    return tuple(shape), dtype, bool(fortran)


class _PartFile:
    """One growing ``.npy`` file: header, rows appended, header rewritten with the row count."""

    def __init__(self, path: Path, tail: tuple[int, ...], dtype: np.dtype[Any]):
        self.path, self.tail, self.dtype = path, tail, dtype
        self.rows = 0
        self.fp: IO[bytes] | None = open(path, "wb")  # noqa: SIM115 (closed by close())
        self._header()

    def _header(self) -> None:
        assert self.fp is not None
        header = {"descr": npy_format.dtype_to_descr(self.dtype), "fortran_order": False}
        npy_format.write_array_header_1_0(self.fp, {**header, "shape": (self.rows, *self.tail)})

    def append(self, rows: np.ndarray) -> None:
        assert self.fp is not None
        self.fp.write(np.ascontiguousarray(rows, dtype=self.dtype).tobytes())
        self.rows += rows.shape[0]

    def commit(self) -> None:
        """Rewrite the header with the rows written (same length: numpy leaves room for it)."""
        assert self.fp is not None
        end = self.fp.tell()
        self.fp.seek(0)
        self._header()
        self.fp.seek(end)
        self.fp.flush()

    def close(self) -> None:
        if self.fp is not None:
            self.commit()
            self.fp.close()
            self.fp = None


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM wait for the end of the block (in the main thread, where they act)."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


class Recorder:
    """Named per-sample arrays, written to ``<folder>/trajectory.parts/`` in chunks as they come.

    Feed it either with :meth:`append` (a block of rows of every array), or by writing rows
    into :attr:`buffers` from :attr:`filled` on and calling :meth:`advance`; rows not written
    stay NaN (for float arrays).

    Args:
        folder: The run's output folder (created if needed).
        fields: Name -> shape of one row (``()`` for a scalar per sample), in file order.
        chunk: Rows held in memory per array.
        every: Keep one row in ``every`` in the files (rows 0, every, 2 every, ...); the
            sinks still see every row.
        sinks: Called with each chunk before it is written (see :data:`Sink`).
        dtypes: Name -> dtype for arrays that are not float64.
        write_behind: Hand each full chunk (a copy) to a thread of its own, which runs the sinks
            and writes it, so :meth:`advance` only copies (for a loop with a deadline per sample);
            one chunk at a time: a flush waits for the one before. :meth:`close` waits for it,
            and an error of the thread is raised by the next flush or by close.

    Attributes:
        buffers: Name -> (chunk, ...) array, the rows not yet written.
        filled: Rows of the buffers in use.
        rows: Rows handed to the recorder so far (full rate).
        kept: Rows written to the files so far.
        folder: The ``trajectory.parts`` folder.

    Raises:
        ConfigurationError: ``chunk`` or ``every`` not a positive integer, or no field.
    """

    def __init__(
        self,
        folder: Path | str,
        fields: Mapping[str, Sequence[int]],
        *,
        chunk: int = 4096,
        every: int = 1,
        sinks: Sequence[Sink] = (),
        dtypes: Mapping[str, Any] | None = None,
        write_behind: bool = False,
    ):
        for what, val in (("chunk", chunk), ("every", every)):
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 1:
                raise ConfigurationError(f"The recorder's {what} must be a positive integer, got {val!r}")
        if not fields:
            raise ConfigurationError("A recorder needs at least one field to record")
        self.folder = Path(folder) / PARTS
        self.folder.mkdir(parents=True, exist_ok=True)
        self.chunk, self.every = int(chunk), int(every)
        self.sinks = list(sinks)
        kinds = {name: np.dtype((dtypes or {}).get(name, np.float64)) for name in fields}
        self.buffers: dict[str, np.ndarray] = {}
        self._files: dict[str, _PartFile] = {}
        for name, tail in fields.items():
            shape = tuple(int(s) for s in tail)
            self.buffers[name] = self._blank((self.chunk, *shape), kinds[name])
            self._files[name] = _PartFile(self.folder / f"{name}.npy", shape, kinds[name])
        self.filled = 0
        self.rows = 0
        self.kept = 0
        self._writer = ThreadPoolExecutor(1, thread_name_prefix="recorder") if write_behind else None
        self._pending: Future[None] | None = None
        self.closed = False

    @staticmethod
    def _blank(shape: tuple[int, ...], dtype: np.dtype[Any]) -> np.ndarray:
        return np.full(shape, np.nan, dtype) if dtype.kind in "fc" else np.zeros(shape, dtype)

    @property
    def nbytes(self) -> int:
        """Bytes of array data the recorder holds (its buffers)."""
        return sum(buf.nbytes for buf in self.buffers.values())

    def append(self, block: Mapping[str, np.ndarray]) -> None:
        """Record the rows of ``block`` (name -> (m, ...) for every field, the same m).

        Raises:
            ConfigurationError: A field missing or unknown, or the blocks' row counts differ.
        """
        if set(block) != set(self.buffers):
            expected = sorted(self.buffers)
            raise ConfigurationError(
                f"A block must hold every recorded field: expected {expected}, got {sorted(block)}"
            )
        sizes = {np.shape(a)[0] for a in block.values()}
        if len(sizes) != 1:
            raise ConfigurationError(f"The arrays of a block have different row counts: {sorted(sizes)}")
        m, done = sizes.pop(), 0
        while done < m:
            take = min(m - done, self.chunk - self.filled)
            for name, buf in self.buffers.items():
                buf[self.filled : self.filled + take] = block[name][done : done + take]
            done += take
            self.advance(take)

    def advance(self, rows: int = 1) -> None:
        """Mark ``rows`` more rows of the buffers as written; flush when they are full."""
        self.filled += rows
        if self.filled > self.chunk:
            raise ConfigurationError(f"{self.filled} rows written into buffers of {self.chunk}")
        if self.filled == self.chunk:
            self.flush()

    def flush(self) -> None:
        """Hand the filled rows to the sinks, write the kept ones, and empty the buffers.

        A chunk is written whole, once: SIGINT and SIGTERM that arrive meanwhile act when it is
        done (an interrupt between the files' writes and the emptied buffers had the close that
        follows it write the chunk a second time).
        """
        m = self.filled
        if m == 0 or self.closed:
            return
        with _signals_deferred():
            view = {name: buf[:m] for name, buf in self.buffers.items()}
            if self._writer is None:
                self._write(view, self.rows)
            else:
                view = {name: arr.copy() for name, arr in view.items()}
                self._wait()
                self._pending = self._writer.submit(self._write, view, self.rows)
            self.rows += m
            for name, buf in self.buffers.items():
                buf[:m] = self._blank((), buf.dtype)
            self.filled = 0

    def _write(self, view: Mapping[str, np.ndarray], row0: int) -> None:
        """The sinks on a chunk from row ``row0`` on, then its kept rows to the files."""
        for sink in self.sinks:
            sink(view, row0)
        first = (-row0) % self.every  # the first row of this chunk that is kept
        for name, part in self._files.items():
            part.append(view[name][first :: self.every])
            part.commit()
        self.kept = next(iter(self._files.values())).rows

    def _wait(self) -> None:
        """Wait for the chunk being written behind (its error, raised here)."""
        pending, self._pending = self._pending, None
        if pending is not None:
            pending.result()

    def close(self) -> int:
        """Flush and close the files (again: nothing); the rows written."""
        if not self.closed:
            self.flush()
            try:
                self._wait()
            finally:
                if self._writer is not None:
                    self._writer.shutdown()
            for part in self._files.values():
                part.close()
            self.closed = True
        return self.kept

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _parts_folder(folder: Path | str) -> Path:
    folder = Path(folder)
    return folder if folder.name == PARTS else folder / PARTS


def read_parts(folder: Path | str, *, mmap: bool = False) -> dict[str, np.ndarray]:
    """The arrays a :class:`Recorder` wrote (name -> array), from the run's folder or its parts folder.

    Args:
        folder: The run's folder (or its ``trajectory.parts``).
        mmap: Map the files read-only instead of reading them (bounded resident memory).

    Raises:
        FileNotFoundError: No recorder's files there.
    """
    parts = _parts_folder(folder)
    files = sorted(parts.glob("*.npy"))
    if not files:
        raise FileNotFoundError(f"No recorded arrays (*.npy) in {parts}")
    return {f.stem: np.load(f, mmap_mode="r" if mmap else None) for f in files}


def part_blocks(path: Path | str, rows: int = 4096) -> Iterator[np.ndarray]:
    """The rows of one ``.npy`` file (a part, or any C-order file), ``rows`` at a time."""
    with open(path, "rb") as fp:
        yield from npy_blocks(fp, rows)


def npy_blocks(fp: IO[bytes], rows: int = 4096) -> Iterator[np.ndarray]:
    """The rows of an ``.npy`` stream (at its start), ``rows`` at a time, in bounded memory."""
    shape, dtype, fortran = npy_header(fp)
    if fortran and len(shape) > 1:
        raise ConfigurationError("A Fortran-order array cannot be read by rows")
    tail = shape[1:]
    row_bytes = int(np.prod(tail, dtype=np.int64)) * dtype.itemsize
    left = shape[0] if shape else 1
    while left > 0:
        take = min(rows, left)
        data = fp.read(take * row_bytes)
        if len(data) != take * row_bytes:
            raise ConfigurationError(f"The array ends early: {len(data)} of {take * row_bytes} bytes")
        yield np.frombuffer(data, dtype=dtype).reshape(take, *tail)
        left -= take
