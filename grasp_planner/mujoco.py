"""``grasp_planner.mujoco``: the MuJoCo hand-off (:mod:`grasp_planner.sim`) under its usual name.

Imports are absolute, so ``import mujoco`` anywhere still means the MuJoCo package.
"""

from .sim import *  # noqa: F403
from .sim import __all__  # noqa: F401
