"""The package version (one place: pyproject reads it, ``plan-grasp --version`` prints it)."""

__version__ = "0.1.0"
