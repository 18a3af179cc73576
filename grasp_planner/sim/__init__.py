"""MuJoCo hand-off: export a planned grasp as an MJCF scene and verify it in simulation.

``grasp_planner.sim.params`` (the contact-parameter formulas) needs nothing beyond numpy;
everything else needs the optional ``mujoco`` package (the ``sim`` extra),
imported only when a scene is built. ``grasp_planner.sim`` is the same API.

- :func:`contact_params`: condim, friction μ μ_spin μ_roll per contact, μ_spin = μ / A(f_n)
  = ζ μ a (MuJoCo's torque limit μ_spin f_n is the patch's m_max at the planned force);
- :func:`build_scene` / :func:`export_mjcf`: the MjSpec / MJCF file of the grasp;
- :class:`Simulation`: the compiled scene, stepped with measurements per contact;
- :func:`simulate`: settle, hold, disturb and compare with the planner's predictions.

:mod:`grasp_planner.sim.drake` runs the same protocol in Drake with hydroelastic
fingertips (optional ``drake`` package; not imported here).
"""

from grasp_planner.errors import install_hint, require_modules
from grasp_planner.sim.params import DEXGRASPBENCH_SPIN, ContactParams, contact_params
from grasp_planner.sim.run import PhaseResult, Simulation
from grasp_planner.sim.scene import SimOptions, SimScene, build_scene, export_mjcf
from grasp_planner.sim.verify import SimulationResult, disturbance_set, held, simulate

INSTALL_HINT = install_hint("sim")


def require_mujoco() -> None:
    """Raise :class:`~grasp_planner.errors.MissingExtraError` (an ``InputError``) naming the
    install command if MuJoCo is not installed."""
    require_modules("MuJoCo (--simulate, --export-mujoco)", "sim", ("mujoco",))


__all__ = ["DEXGRASPBENCH_SPIN", "INSTALL_HINT", "ContactParams", "PhaseResult", "SimOptions",
           "SimScene", "Simulation", "SimulationResult", "build_scene", "contact_params",
           "disturbance_set", "export_mjcf", "held", "require_mujoco", "simulate"]
