"""Deprecated: the reference grasps moved to :mod:`grasp_planner.problems`.

Importing this module warns and re-exports the same objects.
"""

from __future__ import annotations

import warnings

from ..problems import GRAVITY, fibonacci_sphere, pinch, random_grasp, random_model, sphere_grasp

warnings.warn("grasp_planner.optimize.reference is deprecated; use grasp_planner.problems",
              DeprecationWarning, stacklevel=2)

__all__ = ["GRAVITY", "fibonacci_sphere", "pinch", "random_grasp", "random_model",
           "sphere_grasp"]
