"""The results dataset: a folder of Parquet part files, each written whole or not at all.

``--out RESULTS.parquet`` is a folder (a Parquet *dataset*: ``pandas.read_parquet``,
``pyarrow.dataset`` and DuckDB read it as one table). Each finished task becomes one part
file ``part-<run>-<n>.parquet``, written to a hidden temporary name, flushed to disk
(``fsync``) and renamed into place, so a reader, or a run killed at any instant, sees
whole parts only; temporary files (names starting with ``.``) are ignored by Parquet
readers and removed when the folder is opened again. Only the driver writes, and an
exclusive lock (``flock`` on ``.lock``, released by the kernel even on ``kill -9``) keeps
a second run from writing to the same folder at once. A folder that a failed run created
and left without parts is removed again (no empty folder nor lone ``.lock``), and so is
the ``.lock`` a run made in a folder it wrote nothing to.

The folder holds this tool's parts only: a file that is not a part (a ``foreign.parquet``
would become part of the table that readers see), a part that cannot be read (empty,
truncated, corrupted) or one with other columns is refused, naming the file, before
anything runs (names starting with ``.`` or ``_`` are ignored, as Parquet readers do).

Resuming: :meth:`ResultStore.done` tells the grasps already written, and the runner plans
only the others. Error rows (status ``error``) are not done: a re-run plans their grasps
again, and the new row *supersedes* the old one — :meth:`ResultStore.supersede` rewrites
the parts that hold superseded error rows without them (each part replaced atomically),
so each grasp is in the dataset exactly once. Should a run be killed between writing the
new row and removing the old one, :meth:`read` hides the old row and the next run
removes it.
"""

from __future__ import annotations

import fcntl
import os
import secrets
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grasp_planner.errors import GraspPlannerError, InputError, printable

_STRING_COLUMNS = ("job_id", "grasp_id", "kind", "job_digest", "source", "hand", "object",
                   "model", "objective")
_RESULT_STRINGS = ("status", "level", "worst_contact")
_FLOAT_COLUMNS = ("max_alpha", "best_max_alpha", "min_margin", "slip_fraction", "solve_time_s",
                  "plan_time_s")
_TEXT_COLUMNS = ("object_file", "error", "worker")
#: The columns read to resume (the rest, e.g. the object files' YAML, stays on disk).
_INDEX_COLUMNS = ["grasp_id", "job_id", "job_digest", "status"]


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


@dataclass(frozen=True)
class Written:
    """What a results folder holds, for resuming.

    ``ids``: grasp ids that have a row other than an error (done: not planned again);
    ``digests``: job id → the job digest of those rows; ``jobs``: every job id with a row.
    """

    ids: set[str] = field(default_factory=set)
    digests: dict[str, str] = field(default_factory=dict)
    jobs: set[str] = field(default_factory=set)


@dataclass
class _Part:
    """One part file and its index columns (one entry per row)."""

    path: Path
    ours: bool  # written by this store (this run): its rows supersede older ones
    grasp_ids: list[str]
    job_ids: list[str]
    digests: list[str]
    statuses: list[str | None]


class ResultStore:
    """The dataset folder of one batch, opened for appending by one run at a time."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.shown = printable(os.fspath(path))
        if self.path.is_symlink() and not self.path.exists():
            raise InputError(f"--out: {self.shown} is a symbolic link to "
                             f"{printable(os.readlink(self.path))}, which does not exist; "
                             "give a new name or make the folder it points to")
        if self.path.exists() and not self.path.is_dir():
            raise InputError(f"--out: {self.shown} exists and is not a results folder "
                             "(a batch writes a folder of Parquet parts); give a new name")
        parent = self.path.absolute().parent
        if not parent.is_dir():
            raise InputError(f"--out: folder {printable(str(parent))} does not exist")
        if self.path.is_dir():
            self._check_names()
        self._made_folder = not self.path.is_dir()
        self._made_lock = not (self.path / ".lock").exists()
        try:
            self.path.mkdir(exist_ok=True)
            self._lock = open(self.path / ".lock", "a")  # noqa: SIM115 (held until close)
        except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
            self._remove_if_empty()
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise InputError(f"--out: cannot create the results folder {self.shown} "
                             f"({printable(reason)})") from None
        self._run = f"{time.strftime('%Y%m%dT%H%M%S')}-{secrets.token_hex(3)}"
        self._count = 0
        self._index: list[_Part] | None = None
        try:
            self._take_lock()
            for tmp in self.path.glob(".part-*"):
                tmp.unlink(missing_ok=True)  # a part that a killed run never finished
            self._check_names()  # again, now that no other run writes here
            for part in self.parts():
                self._check_schema(part)
        except BaseException:
            self.close()
            raise

    def _take_lock(self) -> None:
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            # A run that ends removes the .lock of a folder it leaves empty: had it done so
            # between our open and our flock, we would hold a lock on a file no one sees.
            same = os.stat(self.path / ".lock").st_ino == os.fstat(self._lock.fileno()).st_ino
        except (BlockingIOError, FileNotFoundError):
            same = False
        if not same:
            self._made_folder = self._made_lock = False  # another run's: none of it is ours
            raise InputError(f"--out: {self.shown} is being written by another batch "
                             "right now")

    def _check_names(self) -> None:
        """Every visible entry is a regular file named like a part; else InputError."""
        for entry in sorted(self._visible()):
            if not (entry.name.startswith("part-") and entry.name.endswith(".parquet")
                    and entry.is_file()):
                kind = "folder" if entry.is_dir() else "file"
                raise InputError(
                    f"--out: {self.shown} holds the {kind} {printable(entry.name)}, which is not "
                    "a results part of plan-grasp batch (Parquet readers would read it as part "
                    "of the results); move it away or give a new --out")

    def _check_schema(self, part: Path) -> None:
        """The part's Parquet footer can be read and has the columns of :func:`schema`."""
        import pyarrow.parquet as pq

        try:
            found = pq.read_schema(part)
        except Exception as exc:  # noqa: BLE001 (pyarrow raises ArrowInvalid, OSError, ...)
            raise self._unreadable(part, exc) from None
        want = schema()
        if found.names != want.names and {"job_id", "grasp_id"} <= set(found.names):
            missing = [n for n in want.names if n not in found.names]
            extra = [n for n in found.names if n not in want.names]
            raise InputError(
                f"--out: {printable(str(part))}: a results part of another version of "
                f"plan-grasp batch (columns missing: {', '.join(missing) or 'none'}; extra: "
                f"{printable(', '.join(extra[:8])) or 'none'}); give a new --out")
        if found.names != want.names:
            raise InputError(
                f"--out: {printable(str(part))}: not a results part of plan-grasp batch (its "
                f"columns: {printable(', '.join(found.names[:8]))}"
                f"{', ...' if len(found.names) > 8 else ''}); move it away or give a new --out")
        for got, expected in zip(found, want, strict=True):
            if got.type != expected.type:
                raise InputError(
                    f"--out: {printable(str(part))}: column {got.name} is {got.type}, not "
                    f"{expected.type}: not a results part of plan-grasp batch; move it away "
                    "or give a new --out")

    def _unreadable(self, part: Path, exc: BaseException) -> InputError:
        message = " ".join(str(exc).split())[:200] or type(exc).__name__
        return InputError(f"--out: {printable(str(part))}: cannot be read as a results part "
                          f"({printable(message)}); remove it to plan its grasps again, or "
                          "give a new --out")

    def _visible(self) -> list[Path]:
        try:
            return [p for p in self.path.iterdir() if not p.name.startswith((".", "_"))]
        except OSError as exc:
            raise InputError(f"--out: cannot read the folder {self.shown} "
                             f"({exc.strerror or exc})") from None

    def parts(self) -> list[Path]:
        """The finished part files, sorted by name (so by run, then by order written)."""
        return sorted(p for p in self.path.glob("part-*.parquet"))

    def _read(self, part: Path, columns: Sequence[str] | None = None):
        import pyarrow.parquet as pq

        try:
            return pq.read_table(part, columns=None if columns is None else list(columns))
        except Exception as exc:  # noqa: BLE001 (corrupted pages: ArrowInvalid, OSError, ...)
            raise self._unreadable(part, exc) from None

    def _parts_index(self) -> list[_Part]:
        """The index columns of every part, read once per store (writes keep it current)."""
        if self._index is None:
            self._index = []
            for part in self.parts():
                table = self._read(part, _INDEX_COLUMNS)
                self._index.append(_Part(part, False, *(table.column(c).to_pylist()
                                                         for c in _INDEX_COLUMNS)))
        return self._index

    def _superseded(self) -> dict[int, set[int]]:
        """Part number → the row numbers of its error rows that another row replaces.

        Per grasp id the row kept is the greatest by (not an error, written by this run,
        part name, row number): any real result beats an error, and among errors the
        newest wins. Only error rows are ever dropped.
        """
        index = self._parts_index()
        best: dict[str, tuple[tuple, int, int]] = {}
        for p, part in enumerate(index):
            for r, (gid, status) in enumerate(zip(part.grasp_ids, part.statuses, strict=True)):
                key = (status != "error", part.ours, part.path.name, r)
                if gid not in best or key > best[gid][0]:
                    best[gid] = (key, p, r)
        drop: dict[int, set[int]] = {}
        for p, part in enumerate(index):
            for r, (gid, status) in enumerate(zip(part.grasp_ids, part.statuses, strict=True)):
                if status == "error" and best[gid][1:] != (p, r):
                    drop.setdefault(p, set()).add(r)
        return drop

    def done(self) -> Written:
        """What the folder holds (see :class:`Written`); error rows are not done."""
        written = Written()
        for part in self._parts_index():
            for gid, job, digest, status in zip(part.grasp_ids, part.job_ids, part.digests,
                                                part.statuses, strict=True):
                written.jobs.add(job)
                if status != "error":
                    written.ids.add(gid)
                    written.digests.setdefault(job, digest)
        return written

    def supersede(self) -> int:
        """Remove the error rows that a newer row of the same grasp replaces; their count.

        Each part concerned is rewritten without them (temporary file, fsync, rename over
        the part), or removed if nothing is left.
        """
        import pyarrow as pa

        drop = self._superseded()
        index = self._parts_index()
        for p, rows in drop.items():
            part = index[p]
            keep = [r for r in range(len(part.grasp_ids)) if r not in rows]
            if keep:
                table = self._read(part.path).take(pa.array(keep, type=pa.int64()))
                self._write_table(table, part.path)
            else:
                part.path.unlink()
                _fsync_dir(self.path)
            for name in ("grasp_ids", "job_ids", "digests", "statuses"):
                values = getattr(part, name)
                setattr(part, name, [values[r] for r in keep])
        self._index = [part for part in index if part.grasp_ids]
        return sum(len(rows) for rows in drop.values())

    def write(self, rows: Iterable[dict[str, Any]]) -> Path:
        """Write rows as one new part file, atomically; returns its path."""
        import pyarrow as pa

        table = pa.Table.from_pylist([{c: r.get(c) for c in COLUMNS} for r in rows],
                                     schema=schema())
        self._count += 1
        target = self.path / f"part-{self._run}-{self._count:06d}.parquet"
        self._write_table(table, target)
        if self._index is not None:
            self._index.append(_Part(target, True, *(table.column(c).to_pylist()
                                                      for c in _INDEX_COLUMNS)))
        return target

    def _write_table(self, table, target: Path) -> None:
        """``table`` as the Parquet file ``target``: temporary file, fsync, rename."""
        import pyarrow.parquet as pq

        tmp = self.path / f".{target.name}.tmp"
        try:
            with open(tmp, "wb") as handle:
                pq.write_table(table, handle, compression="zstd")
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(tmp, target)
            _fsync_dir(self.path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise GraspPlannerError(f"--out: cannot write {printable(str(target))} "
                                    f"({exc.strerror or exc}); what was written before is "
                                    "kept") from None
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    def read(self, columns: Sequence[str] | None = None):
        """Every row written so far, as one Arrow table (in part order).

        ``columns``: only these (default all). Error rows that a newer row supersedes
        (left by a run killed before it removed them) are not included.
        """
        import pyarrow as pa

        index = self._parts_index()
        if not index:
            table = schema().empty_table()
            return table if columns is None else table.select(list(columns))
        drop = self._superseded()
        tables = []
        for p, part in enumerate(index):
            table = self._read(part.path, columns)
            if p in drop:
                keep = [r for r in range(table.num_rows) if r not in drop[p]]
                table = table.take(pa.array(keep, type=pa.int64()))
            tables.append(table)
        return pa.concat_tables(tables)

    def close(self) -> None:
        """Release the lock; remove the folder (or the lock file) this store made if it wrote
        no part there (a refused folder keeps only what it held)."""
        if self._lock.closed:
            return
        try:
            if self._count == 0 or not self.parts():
                self._remove_if_empty()
        finally:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()

    def _remove_if_empty(self) -> None:
        # While the lock is held: no other run can be between its open and its flock check.
        try:
            if self._made_lock:
                (self.path / ".lock").unlink(missing_ok=True)
            if self._made_folder:
                self.path.rmdir()  # fails (and is left) if anything else is in it
        except (OSError, ValueError):
            pass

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


__all__ = ["COLUMNS", "ResultStore", "Written", "schema"]
