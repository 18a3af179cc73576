"""The results dataset: a folder of Parquet part files, each written whole or not at all.

``--out RESULTS.parquet`` is a folder (a Parquet *dataset*: ``pandas.read_parquet``,
``pyarrow.dataset`` and DuckDB read it as one table). Each finished task becomes one part
file ``part-<run>-<n>.parquet``, written to a hidden temporary name, flushed to disk
(``fsync``) and renamed into place, so a reader, or a run killed at any instant, sees
whole parts only; temporary files (names starting with ``.``) are ignored by Parquet
readers and removed when the folder is opened again. Only the driver writes, and an
exclusive lock (``flock`` on ``.lock``, released by the kernel even on ``kill -9``) keeps
a second run from writing to the same folder at once.

Resuming: :meth:`ResultStore.done` reads the ids already written, and the runner plans
only the others, so each grasp is in the dataset exactly once.
"""

from __future__ import annotations

import fcntl
import os
import secrets
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..errors import InputError

_STRING_COLUMNS = ("job_id", "grasp_id", "kind", "job_digest", "source", "hand", "object",
                   "model", "objective")
_RESULT_STRINGS = ("status", "worst_contact")
_FLOAT_COLUMNS = ("max_alpha", "best_max_alpha", "min_margin", "slip_fraction", "solve_time_s",
                  "plan_time_s")
_TEXT_COLUMNS = ("object_file", "error", "worker")


def schema():
    """The Arrow schema of a result row (floats are null where a figure does not exist)."""
    import pyarrow as pa

    fields = [pa.field(n, pa.string()) for n in _STRING_COLUMNS]
    fields += [pa.field("samples", pa.int64()), pa.field("seed", pa.int64())]
    fields += [pa.field(n, pa.string()) for n in _RESULT_STRINGS]
    fields += [pa.field(n, pa.float64()) for n in _FLOAT_COLUMNS]
    fields += [pa.field(n, pa.string()) for n in _TEXT_COLUMNS]
    return pa.schema(fields)


#: The columns of a row, in order.
COLUMNS = (*_STRING_COLUMNS, "samples", "seed", *_RESULT_STRINGS, *_FLOAT_COLUMNS, *_TEXT_COLUMNS)


class ResultStore:
    """The dataset folder of one batch, opened for appending by one run at a time."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise InputError(f"--out: {self.path} exists and is not a results folder "
                             "(a batch writes a folder of Parquet parts); give a new name")
        if not self.path.parent.resolve().is_dir():
            raise InputError(f"--out: folder {self.path.parent.resolve()} does not exist")
        if self.path.is_dir() and any(p.suffix != ".parquet" for p in self._visible()):
            raise InputError(f"--out: {self.path} is a folder with other files than "
                             "Parquet parts; give a new name")
        self.path.mkdir(exist_ok=True)
        self._lock = open(self.path / ".lock", "a")  # noqa: SIM115 (held until close)
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise InputError(f"--out: {self.path} is being written by another batch "
                             "right now") from None
        for tmp in self.path.glob(".part-*"):
            tmp.unlink(missing_ok=True)  # a part that a killed run never finished
        self._run = f"{time.strftime('%Y%m%dT%H%M%S')}-{secrets.token_hex(3)}"
        self._count = 0

    def _visible(self) -> list[Path]:
        return [p for p in self.path.iterdir() if not p.name.startswith((".", "_"))]

    def parts(self) -> list[Path]:
        """The finished part files, sorted by name (so by run, then by order written)."""
        return sorted(p for p in self.path.glob("part-*.parquet"))

    def done(self) -> tuple[set[str], dict[str, str]]:
        """(grasp ids written, job id → the job digest it was written with)."""
        import pyarrow.parquet as pq

        ids: set[str] = set()
        digests: dict[str, str] = {}
        for part in self.parts():
            table = pq.read_table(part, columns=["grasp_id", "job_id", "job_digest"])
            ids.update(table.column("grasp_id").to_pylist())
            for job, digest in zip(table.column("job_id").to_pylist(),
                                   table.column("job_digest").to_pylist(), strict=True):
                digests.setdefault(job, digest)
        return ids, digests

    def write(self, rows: Iterable[dict[str, Any]]) -> Path:
        """Write rows as one new part file, atomically; returns its path."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist([{c: r.get(c) for c in COLUMNS} for r in rows],
                                     schema=schema())
        self._count += 1
        name = f"part-{self._run}-{self._count:06d}.parquet"
        tmp = self.path / f".{name}.tmp"
        try:
            with open(tmp, "wb") as handle:
                pq.write_table(table, handle, compression="zstd")
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(tmp, self.path / name)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(self.path)
        return self.path / name

    def read(self):
        """Every row written so far, as one Arrow table (in part order)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        parts = self.parts()
        if not parts:
            return schema().empty_table()
        return pa.concat_tables([pq.read_table(p, schema=schema()) for p in parts])

    def close(self) -> None:
        """Release the lock."""
        if not self._lock.closed:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _fsync_dir(path: Path) -> None:
    """Make the rename durable: the folder's entry is on disk, not only the file."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


__all__ = ["COLUMNS", "ResultStore", "schema"]
