"""grasp_planner: slip-margin grasp analysis for multi-finger hands with soft fingertips.

Howe, Kao & Cutkosky's linear criterion for the onset of slip of a soft contact,

    ‖f_t‖ + A |m_n| ≤ μ f_n,

per contact, with the grasp equilibrium G f + w_ext = 0, turned into second-order
cone programs (Clarabel) for the contact forces with the largest slip margin, the
per-finger slip ratio α_i, the potential V and its change δV, and Kao & Cutkosky's
stiffness model for disturbances.
"""

from .errors import (
    GraspPlannerError,
    InfeasibleError,
    InputError,
    SingularGraspError,
    SolverError,
    UnknownNameError,
)

__version__ = "0.1.0"

__all__ = [
    "GraspPlannerError",
    "InfeasibleError",
    "InputError",
    "SingularGraspError",
    "SolverError",
    "UnknownNameError",
]
