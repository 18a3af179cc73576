"""grasp_planner: slip-margin grasp analysis for multi-finger hands with soft fingertips.

Howe, Kao & Cutkosky's linear criterion for the onset of slip of a soft contact,

    ‖f_t‖ + A |m_n| ≤ μ f_n,

per contact, with the grasp equilibrium G f + w_ext = 0, turned into second-order
cone programs (Clarabel) for the contact forces with the largest slip margin, the
per-finger slip ratio α_i, the potential V and its change δV, and Kao & Cutkosky's
stiffness model for disturbances.
"""

from . import disturbances, limit_surface, pad, problems, redistribute, slip, stiffness
from .contact import ContactModel, PointContact, SoftContact, VerySoftContact, make_contact
from .errors import (
    GraspPlannerError,
    InputError,
    SingularGraspError,
    SolverError,
    UnknownNameError,
)
from .friction import Coulomb, PowerLaw
from .grasp import Contact, ForceLimits, Grasp, PadStiffness
from .hand import Hand, known_robots, load_hand
from .kinematics import build_grasp
from .optimize import (
    ForceOptimizer,
    ForceOptions,
    ForceSolution,
    build_force_problem,
    optimize_forces,
)
from .placement import Placement, UnreachableError, place_fingertips
from .planner import analyse, analyse_grasp, plan
from .report import ContactReport, Report
from .result import PlanResult
from .scene import Scene, load_scene
from .synthesis import Candidate, SearchResult, search_grasps
from .version import __version__ as __version__

__all__ = [
    "Candidate",
    "Contact",
    "ContactModel",
    "ContactReport",
    "Coulomb",
    "ForceLimits",
    "ForceOptimizer",
    "ForceOptions",
    "ForceSolution",
    "Grasp",
    "GraspPlannerError",
    "Hand",
    "InputError",
    "PadStiffness",
    "Placement",
    "PlanResult",
    "PointContact",
    "PowerLaw",
    "Report",
    "Scene",
    "SearchResult",
    "SingularGraspError",
    "SoftContact",
    "SolverError",
    "UnknownNameError",
    "UnreachableError",
    "VerySoftContact",
    "analyse",
    "analyse_grasp",
    "build_force_problem",
    "build_grasp",
    "disturbances",
    "known_robots",
    "limit_surface",
    "load_hand",
    "load_scene",
    "make_contact",
    "optimize_forces",
    "pad",
    "place_fingertips",
    "plan",
    "problems",
    "redistribute",
    "search_grasps",
    "slip",
    "stiffness",
]
