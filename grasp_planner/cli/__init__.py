"""The ``plan-grasp`` command line: :func:`main` is its entry point."""

from grasp_planner.cli.command import main

__all__ = ["main"]
