"""Logging: the package logs through ``logging.getLogger("grasp_planner")``; the CLI sets it.

Every module logs to its own child logger (``logging.getLogger(__name__)``:
``grasp_planner.analysis.planner``, ``grasp_planner.batch.runner``, ...), at ``INFO`` what a run
did (the grasp planned, the search run, the cluster used) and at ``DEBUG`` the steps and
their times. The library adds no handler (Python's last-resort handler prints warnings
and errors only), so an application configures logging as it likes. The command line
(:func:`configure`) prints the records on standard error, one line each:

- ``-q``/``--quiet``: errors only (and no table, no progress bar: the exit code and the
  outputs asked for, ``--json`` and the others, remain);
- default: warnings and errors;
- ``-v``/``--verbose``: also info; ``-vv``: also debug.
"""

from __future__ import annotations

import logging
import sys

#: The package's logger; every module's logger is a child of it.
LOGGER = "grasp_planner"

_handler: logging.Handler | None = None  # the one configure() installed
_level: int | None = None  # the package logger's level before configure()


def add_arguments(parser) -> None:
    """``-q``/``--quiet`` and ``-v``/``--verbose`` (repeatable), mutually exclusive."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", action="store_true",
                       help="print errors only: no table, no progress bar, no log lines "
                            "(the outputs asked for are still written)")
    group.add_argument("-v", "--verbose", action="count", default=0,
                       help="log what the run does on standard error (-v: info, -vv: debug)")


def level(quiet: bool, verbose: int) -> int:
    """The logging level of ``-q`` / ``-v`` × ``verbose`` (none: warnings)."""
    if quiet:
        return logging.ERROR
    return {0: logging.WARNING, 1: logging.INFO}.get(verbose, logging.DEBUG)


def configure(quiet: bool = False, verbose: int = 0, prog: str = "plan-grasp") -> None:
    """Print the package's log records at :func:`level` on standard error, one line each
    (``prog: level: logger: message``), until :func:`reset` (the CLI's ``main`` calls it
    when the run ends, so that a caller of ``main`` keeps its own logging)."""
    global _handler, _level
    reset()
    logger = logging.getLogger(LOGGER)
    _level = logger.level
    _handler = logging.StreamHandler(sys.stderr)  # the current one (tests swap it)
    _handler.setFormatter(_OneLine(f"{prog}: %(levelname)s: %(name)s: %(message)s"))
    logger.addHandler(_handler)
    logger.setLevel(level(quiet, verbose))


def reset() -> None:
    """Undo :func:`configure`: its handler removed, the logger's level as it was."""
    global _handler, _level
    logger = logging.getLogger(LOGGER)
    if _handler is not None:
        logger.removeHandler(_handler)
        _handler = None
    if _level is not None:
        logger.setLevel(_level)
        _level = None


class _OneLine(logging.Formatter):
    """Lower-case level names, control characters escaped, no traceback: one line."""

    def format(self, record: logging.LogRecord) -> str:
        from grasp_planner.errors import printable

        line = logging.makeLogRecord(record.__dict__)  # the record other handlers see stays
        line.levelname = record.levelname.lower()
        line.message = record.getMessage()
        return printable(self.formatMessage(line).replace("\n", " "))


__all__ = ["LOGGER", "add_arguments", "configure", "level", "reset"]
