"""Exceptions: one base class, a subclass per kind of failure a user can act on."""

from __future__ import annotations

import difflib
import reprlib
from collections.abc import Iterable
from typing import Any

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
        close = (difflib.get_close_matches(name, known, n=5, cutoff=0.5) if len(name) <= 200
                 else [])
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
    """Raise :class:`UnknownNameError` unless ``value`` is one of ``options``."""
    if value not in options:
        raise UnknownNameError(kind, value, options)


def check_shape(name: str, array, shape: tuple[int | None, ...]) -> None:
    """Raise :class:`InputError` unless ``array.shape`` matches ``shape`` (None = any size)."""
    got = getattr(array, "shape", None)
    if got is None or len(got) != len(shape) or any(
        s is not None and g != s for g, s in zip(got, shape, strict=True)
    ):
        want = ", ".join("*" if s is None else str(s) for s in shape)
        want = f"({want},)" if len(shape) == 1 else f"({want})"
        raise InputError(f"{name}: expected shape {want}, got {got}")
