"""Reading inputs and writing outputs without surprises.

Inputs (:func:`read_input` for text, :func:`read_bytes`): only regular files are read,
after their size has been checked against a cap — a device (``/dev/zero``), a FIFO or a
folder is refused with a one-line :class:`~grasp_planner.errors.InputError` before a
single byte is read, so nothing hangs and nothing fills the memory.

Outputs (:func:`check_outputs`, :func:`write_output`): an output path must not be
empty, a folder (with or without a trailing slash), one of the inputs or another
output. A regular file (or a new path) is written atomically — a temporary file in
the same folder, renamed into place — with the permissions a new file gets under the
umask (0666 & ~umask) or, when it replaces a file, that file's permissions. Anything
else (``-`` for standard output, a device such as ``/dev/null``, a FIFO, a symlink to
one of them) is opened and written in place: renaming over it would replace the
device node or the link instead of writing to it.
"""

from __future__ import annotations

import os
import stat
import sys
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

from grasp_planner.errors import InputError, printable

#: The largest object file read [bytes]: the shipped ones are 3 KB.
MAX_OBJECT_FILE = 4 * 2**20
#: The largest URDF read [bytes]: example-robot-data's biggest is under 1 MB.
MAX_URDF_FILE = 32 * 2**20


def _show(path: str | os.PathLike) -> str:
    return printable(os.fspath(path))


def check_regular(path: str | os.PathLike, kind: str, cap: int) -> os.stat_result:
    """stat of ``path`` if it is a regular file of at most ``cap`` bytes, else InputError."""
    name = _show(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{name}: {kind} not found") from None
    except OSError as exc:
        raise InputError(f"{name}: cannot read {kind} ({exc.strerror})") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"{name}: is a folder, not a {kind}")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{name}: not a regular file (a device, FIFO or socket); "
                         f"the {kind} must be one")
    if info.st_size > cap:
        raise InputError(f"{name}: {kind} too large ({info.st_size} bytes; at most {cap})")
    return info


def read_bytes(path: str | os.PathLike, kind: str, cap: int) -> bytes:
    """The bytes of a regular file of at most ``cap`` bytes (see the module docstring)."""
    check_regular(path, kind, cap)
    name = _show(path)
    try:
        # O_NONBLOCK: should the path be swapped for a FIFO after the stat, open does not hang
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as handle:
            if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
                raise InputError(f"{name}: not a regular file; the {kind} must be one")
            data = handle.read(cap + 1)
    except OSError as exc:
        raise InputError(f"{name}: cannot read {kind} ({exc.strerror})") from None
    if len(data) > cap:
        raise InputError(f"{name}: {kind} too large (more than {cap} bytes)")
    return data


def read_input(path: str | os.PathLike, kind: str, cap: int) -> str:
    """The UTF-8 text of a regular file of at most ``cap`` bytes (see the module docstring)."""
    data = read_bytes(path, kind, cap)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{_show(path)}: not UTF-8 text (byte {exc.start})") from None


def _identity(path: Path) -> tuple[int, int] | None:
    try:
        info = path.stat()
    except OSError:
        return None
    return info.st_dev, info.st_ino


def check_outputs(outputs: Sequence[tuple[str, str | None]],
                  inputs: Iterable[str | os.PathLike | None] = ()) -> None:
    """Refuse unusable output paths before any work is done.

    ``outputs``: (flag, path or None) pairs, e.g. ``("--json", "report.json")``; ``-`` is
    standard output. Raises InputError for an empty path, a folder, a missing parent
    folder, a path that is one of ``inputs`` or that another output also names.
    """
    seen: dict[tuple, str] = {}
    ins = {_identity(Path(p)): os.fspath(p) for p in inputs if p is not None}
    ins.pop(None, None)
    for flag, value in outputs:
        if value is None:
            continue
        if value == "":
            raise InputError(f"{flag}: empty path; give a file name or '-'")
        if value == "-":
            key: tuple = ("-",)
        else:
            path = Path(value)
            if path.is_dir():
                raise InputError(f"{flag}: {_show(value)} is a folder; give a file name")
            if value.endswith(("/", os.sep)):
                raise InputError(f"{flag}: {_show(value)} names a folder (trailing "
                                 f"{value[-1]!r}); give a file name")
            parent = path.resolve().parent
            if not parent.is_dir():
                raise InputError(f"{flag}: folder {_show(parent)} does not exist")
            ident = _identity(path)
            if ident in ins:
                same = "" if os.fspath(ins[ident]) == value else f" ({_show(ins[ident])})"
                raise InputError(f"{flag}: {_show(value)} is an input{same}; "
                                 "it would be overwritten")
            key = ident if ident is not None else ("new", str(path.resolve()))
        if key in seen:
            raise InputError(f"{flag}: {_show(value)} is also the {seen[key]} output")
        seen[key] = flag


def write_output(path: str | os.PathLike, data: bytes | str, flag: str = "output") -> None:
    """Write ``data`` to ``path`` (see the module docstring); InputError on failure.

    ``-`` writes to standard output (bytes to its buffer).
    """
    raw = data.encode("utf-8") if isinstance(data, str) else data
    name = os.fspath(path)
    try:
        if name == "-":
            out = sys.stdout.buffer
            out.write(raw)
            out.flush()
            return
        target = Path(name)
        try:
            info = target.stat()
        except FileNotFoundError:
            info = None
        if info is not None and not stat.S_ISREG(info.st_mode):
            if stat.S_ISDIR(info.st_mode):
                raise InputError(f"{flag}: {_show(name)} is a folder; give a file name")
            with open(target, "wb") as handle:  # a device, FIFO or a link to one: in place
                handle.write(raw)
            return
        _replace(target.resolve(), raw, info)
    except OSError as exc:
        raise InputError(f"{flag}: cannot write {_show(name)}: "
                         f"{exc.strerror or exc}") from None


def _umask() -> int:
    """The process umask, read without changing it where Linux shows it (/proc)."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    # no /proc (or no Umask: line, kernels < 4.7): POSIX reads the umask only by setting
    # it, so another thread creating a file in this instant would get mode 0o666
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _replace(target: Path, raw: bytes, info: os.stat_result | None) -> None:
    """Atomic write of a regular file; permissions from the file replaced, else the umask."""
    if info is not None:
        mode = stat.S_IMODE(info.st_mode)
    else:
        mode = 0o666 & ~_umask()
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(raw)
            handle.flush()
            os.fchmod(handle.fileno(), mode)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


__all__ = ["MAX_OBJECT_FILE", "MAX_URDF_FILE", "check_outputs", "check_regular", "read_bytes",
           "read_input", "write_output"]
