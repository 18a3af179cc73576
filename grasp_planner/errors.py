"""Exceptions: one base class, a subclass per kind of failure a user can act on.

And the validators of the public functions' arguments (:func:`check_int`,
:func:`check_real`, :func:`check_array`, :func:`check_count`, ...), which raise them with
one line naming the argument.
"""

from __future__ import annotations

import argparse
import difflib
import enum
import math
import numbers
import os
import reprlib
from collections.abc import Iterable
from typing import Any, NoReturn

#: The longest value quoted in a message [characters]; longer ones are cut with "...".
QUOTE_LIMIT = 60

_repr = reprlib.Repr()
_repr.maxstring = _repr.maxother = QUOTE_LIMIT
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 6
_repr.maxlevel = 3


def quote(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """A short, printable ``repr`` of ``value`` for a message: bounded in time and length.

    reprlib stops at a few items and levels, so a huge (or self-referencing) input
    costs no more than a small one; control characters come out escaped.
    """
    text = printable(_repr.repr(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


def printable(text: str) -> str:
    """``text`` with control characters escaped (\\x1b, \\n, ...): safe on one terminal line."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)


class GraspPlannerError(Exception):
    """Base of every error grasp_planner raises on purpose."""


class InputError(GraspPlannerError, ValueError):
    """Bad user input: a file, a field or an argument that cannot be used.

    The message is one line naming where the problem is and what it is, e.g.
    ``object.yaml: contacts[2].friction.mu: must be > 0 (got -0.3)``.
    """


class UnknownNameError(InputError, KeyError):
    """A name (frame, joint, robot, model) that does not exist; lists the closest ones."""

    def __init__(self, kind: str, name: str, known: Iterable[str]):
        known = list(known)
        # (a name that is not a string, e.g. None, has no close names: it is quoted as is)
        close = (difflib.get_close_matches(name, known, n=5, cutoff=0.5)
                 if isinstance(name, str) and len(name) <= 200 else [])
        if close:
            hint = "did you mean " + ", ".join(quote(c) for c in close) + "?"
        else:
            shown = ", ".join(quote(k) for k in known[:12])
            hint = f"known: {shown}" + (", ..." if len(known) > 12 else "")
        super().__init__(f"unknown {kind} {quote(name)}; {hint}")
        self.kind, self.name, self.known = kind, name, known

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class ResourceError(InputError):
    """An input that would need more memory or time than this machine can give (a count)."""


class MissingExtraError(InputError, ImportError):
    """An optional dependency (an extra of pyproject.toml) is not installed.

    An :class:`InputError` (the CLI's exit 2, one line with the install command) and an
    ``ImportError`` (what a library caller expects of a missing package).
    """


#: The extras of pyproject.toml and the packages (PyPI names) each adds; tests check that
#: this matches ``[project.optional-dependencies]``.
EXTRAS: dict[str, tuple[str, ...]] = {
    "cvxpy": ("cvxpy",),
    "sim": ("mujoco",),
    "drake": ("drake",),
    "docs": ("mkdocs", "mkdocstrings[python]"),
    "viz": ("plotly", "trimesh"),
    "batch": ("dask[distributed]", "pyarrow"),
    "mesh": ("trimesh", "rtree"),
    "schema": ("jsonschema",),
}


def install_hint(extra: str) -> str:
    """The commands that install the extra ``extra``: from a checkout, or its packages.

    The package is not on an index, so its name with an extra (``grasp-planner[viz]``)
    finds nothing; from a checkout (the folder of pyproject.toml) it is
    ``pip install '.[viz]'``, and anywhere the packages themselves come from PyPI.
    """
    packages = " ".join(f"'{p}'" if "[" in p else p for p in EXTRAS[extra])
    return f"pip install '.[{extra}]' in the grasp_planner checkout, or pip install {packages}"


def require_modules(what: str, extra: str, modules: Iterable[str]) -> None:
    """Raise :class:`MissingExtraError` (``what needs M: <install_hint>``) unless every
    module of ``modules`` can be imported (found, not imported: cheap)."""
    import importlib.util

    missing = []
    for module in modules:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):  # a parent package missing, or a broken one
            found = False
        if not found:
            missing.append(module)
    if missing:
        error = MissingExtraError(f"{what} needs {' and '.join(missing)}, not installed: "
                                  f"{install_hint(extra)}")
        error.name = missing[0]  # as ImportError's (its keyword is not inherited here)
        raise error


class UsageError(InputError):
    """A command line its parser refused (:class:`OneLineParser`): the message is argparse's."""


class OneLineParser(argparse.ArgumentParser):
    """argparse whose errors raise :class:`UsageError` (the CLI prints one line,
    ``PROG: error: message``, and exits 2) instead of printing the usage block and exiting."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


class ExitCode(enum.IntEnum):
    """The exit codes of ``plan-grasp`` and ``plan-grasp batch`` (docs/cli.md): one table."""

    OK = 0  # plan-grasp: the gate passes; batch: every grasp has its row
    FAILS = 1  # plan-grasp: the gate fails (the grasp slips, is infeasible or falls short)
    BAD_INPUT = 2  # one line on standard error, nothing computed or written
    FAILED = 3  # the solver (plan-grasp) or the cluster (batch) failed
    INTERRUPTED = 130  # Ctrl-C or SIGTERM


class SingularGraspError(GraspPlannerError):
    """The grasp stiffness is singular: the object can move without loading any contact."""


class SolverError(GraspPlannerError):
    """A numerical solver failed for a reason other than infeasibility."""


def with_context(prefix: str, exc: GraspPlannerError) -> GraspPlannerError:
    """``exc`` with its message prefixed by ``prefix`` (``"file: field: "``); same type and data.

    The one way context is added to an error raised below: ``raise with_context(...) from
    None`` keeps the subclass (e.g. :class:`UnknownNameError` and its ``known`` names).
    """
    message = exc.args[0] if exc.args else str(exc)
    exc.args = (f"{prefix}{message}",) + exc.args[1:]
    return exc


def check_choice(kind: str, value: str, options: Iterable[str]) -> None:
    """Raise :class:`UnknownNameError` unless ``value`` is one of ``options`` (a string)."""
    # (not a string: never one of them, and `in` a dict of options would need a hash)
    if not isinstance(value, str) or value not in options:
        raise UnknownNameError(kind, value, options)


def check_shape(name: str, array, shape: tuple[int | None, ...]) -> None:
    """Raise :class:`InputError` unless ``array.shape`` matches ``shape`` (None = any size)."""
    got = getattr(array, "shape", None)
    if got == shape:  # (the common case, fully given: no per-axis comparison)
        return
    if got is None or len(got) != len(shape) or any(
        s is not None and g != s for g, s in zip(got, shape, strict=True)
    ):
        want = ", ".join("*" if s is None else str(s) for s in shape)
        want = f"({want},)" if len(shape) == 1 else f"({want})"
        raise InputError(f"{name}: expected shape {want}, got {got}")


# Validators of arguments: each returns the value in its canonical type (int, float, float
# array) or raises InputError with one line "name: must be ... (got value)", in the wording
# of the object file's schema and the CLI ("must be > 0 (got -0.3)", "must be a whole
# number (got 1.5)"). O(1) but for check_array's finiteness pass over the array.


def _bound(x) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _range(lo, hi, lo_open: bool = False, hi_open: bool = False) -> str:
    """``>= lo``, ``> lo``, ``<= hi``, ``in [lo, hi)``, ... (empty without bounds)."""
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{_bound(lo)}, {_bound(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {_bound(lo)}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {_bound(hi)}"
    return ""


def _within(x, lo, hi, lo_open: bool, hi_open: bool) -> bool:
    return ((lo is None or (x > lo if lo_open else x >= lo))
            and (hi is None or (x < hi if hi_open else x <= hi)))


def check_int(name: str, value: Any, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an int in [lo, hi] (None: unbounded), else :class:`InputError`.

    An integer (numpy's too) or a float with a whole value (2.0); never a bool, a string
    or a float that would be truncated (1.5).
    """
    n = None
    if not isinstance(value, bool):
        if isinstance(value, numbers.Integral):
            n = int(value)
        elif isinstance(value, numbers.Real) and float(value).is_integer():  # (not inf, nan)
            n = int(float(value))
    if n is None:
        raise InputError(f"{name}: must be a whole number (got {quote(value)})")
    if not _within(n, lo, hi, False, False):
        raise InputError(f"{name}: must be {_range(lo, hi)} (got {n})")
    return n


def check_real(name: str, value: Any, lo: float | None = None, hi: float | None = None, *,
               lo_open: bool = False, hi_open: bool = False, finite: bool = True) -> float:
    """``value`` as a float within the bounds (``lo_open``/``hi_open`` exclude them), else
    :class:`InputError`. A real number (numpy's too), not a bool or a string; never nan,
    and not ±inf if ``finite``.
    """
    if type(value) is not float and (isinstance(value, bool)
                                     or not isinstance(value, numbers.Real)):
        raise _real_error(name, quote(value), lo, hi, lo_open, hi_open, finite, True)
    x = float(value)
    if math.isnan(x) or (finite and math.isinf(x)):
        raise _real_error(name, repr(x), lo, hi, lo_open, hi_open, finite, True)
    if not _within(x, lo, hi, lo_open, hi_open):
        raise _real_error(name, repr(x), lo, hi, lo_open, hi_open, finite, False)
    return x


def _real_error(name: str, got: str, lo, hi, lo_open: bool, hi_open: bool, finite: bool,
                number: bool) -> InputError:
    """check_real's message (built only on failure: the check sits on hot paths)."""
    what = _range(lo, hi, lo_open, hi_open)
    if number:  # not a number (or not a finite one): say what kind is wanted
        what = (f"a finite number {what}" if finite else f"a number {what}").rstrip()
    return InputError(f"{name}: must be {what} (got {got})")


def check_bool(name: str, value: Any) -> bool:
    """``value`` as a bool (Python's or numpy's), else :class:`InputError` ("no" is not False)."""
    if isinstance(value, bool) or type(value).__name__ in ("bool_", "bool"):
        return bool(value)
    raise InputError(f"{name}: must be True or False (got {quote(value)})")


def check_callable(name: str, value: Any) -> None:
    """:class:`InputError` unless ``value`` is None or callable."""
    if value is not None and not callable(value):
        raise InputError(f"{name}: must be a function or None (got {quote(value)})")


def check_array(name: str, value: Any, shape: tuple[int | None, ...] | None = None, *,
                finite: bool = True):
    """``value`` as a float ndarray (no copy of one already), of ``shape`` (None: any; an
    entry None: any size) and, if ``finite``, without inf or nan; else :class:`InputError`
    naming the first bad entry (``forces[3]: must be finite (got nan)``)."""
    import numpy as np

    if value is None or isinstance(value, str | bytes):
        raise InputError(f"{name}: must be an array of numbers (got {quote(value)})")
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name}: must be an array of numbers (got {quote(value)})") from None
    if shape is not None:
        check_shape(name, array, shape)
    if finite and not np.isfinite(array).all():
        bad = np.unravel_index(int(np.flatnonzero(~np.isfinite(array))[0]), array.shape)
        where = f"[{', '.join(map(str, bad))}]" if bad else ""
        raise InputError(f"{name}{where}: must be finite (got {float(array[bad])!r})")
    return array


def available_memory() -> int:
    """Bytes this process may still allocate: the memory available (MemAvailable, as the
    worker caps read it), and the address-space limit if set."""
    import resource

    from grasp_planner.resources import memory_available

    free = memory_available() or 0
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        try:
            with open("/proc/self/statm") as handle:
                used = int(handle.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        except OSError:
            used = 0
        free = min(free, soft - used)
    return max(int(free), 0)


def check_count(name: str, value: Any, item_bytes: int, *, lo: int = 1,
                limit: int | None = None, what: str = "items",
                memory: int | None = None) -> int:
    """A count of things that each cost ``item_bytes`` as an int >= ``lo``; refused as a
    :class:`ResourceError` before anything is allocated when they would not fit in half of
    ``memory`` (default :func:`available_memory`) or exceed ``limit``."""
    n = check_int(name, value, lo)
    room = (available_memory() if memory is None else memory) // 2 // item_bytes
    cap = room if limit is None else min(limit, room)
    if n > cap:
        if limit is not None and limit <= room:
            raise ResourceError(f"{name}: at most {limit} {what} (got {n})")
        raise ResourceError(f"{name}: {n} {what} need about {n * item_bytes / 2**30:.3g} GiB; "
                            f"at most {cap} fit in the memory available here")
    return n


def make_rng(name: str, seed: Any):
    """The numpy Generator of ``seed``: a whole number >= 0 (numpy refuses negative seeds),
    None (fresh entropy), or a Generator, BitGenerator or SeedSequence (used as is)."""
    import numpy as np

    if isinstance(seed, np.random.Generator):
        return seed
    if seed is not None and not isinstance(seed, np.random.BitGenerator | np.random.SeedSequence):
        seed = check_int(name, seed, 0)
    return np.random.default_rng(seed)
