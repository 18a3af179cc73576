"""grasp_planner: slip-margin grasp analysis for multi-finger hands with soft fingertips.

Howe, Kao & Cutkosky's linear criterion for the onset of slip of a soft contact,

    ‖f_t‖ + A |m_n| ≤ μ f_n,

per contact, with the grasp equilibrium G f + w_ext = 0, turned into second-order
cone programs (Clarabel) for the contact forces with the largest slip margin, the
per-finger slip ratio α_i, the potential V and its change δV, and Kao & Cutkosky's
stiffness model for disturbances.
"""

from grasp_planner.analysis import disturbances, redistribute
from grasp_planner.analysis.kinematics import build_grasp
from grasp_planner.analysis.planner import analyse, analyse_grasp, plan
from grasp_planner.analysis.result import PlanResult
from grasp_planner.errors import (
    GraspPlannerError,
    InputError,
    SingularGraspError,
    SolverError,
    UnknownNameError,
)
from grasp_planner.io import reference_grasps
from grasp_planner.io.object_file import Scene, load_scene
from grasp_planner.mechanics import limit_surface, pad, slip, stiffness
from grasp_planner.mechanics.contact import (
    ContactModel,
    PointContact,
    SoftContact,
    VerySoftContact,
    make_contact,
)
from grasp_planner.mechanics.friction import Coulomb, PowerLaw
from grasp_planner.mechanics.grasp import Contact, ForceLimits, Grasp, PadStiffness
from grasp_planner.optimize import (
    ForceOptimizer,
    ForceOptions,
    ForceSolution,
    build_force_problem,
    optimize_forces,
)
from grasp_planner.report.document import ContactReport, Report
from grasp_planner.robot.hand import Hand, known_robots, load_hand
from grasp_planner.search.placement import Placement, UnreachableError, place_fingertips
from grasp_planner.search.synthesis import Candidate, SearchResult, search_grasps
from grasp_planner.version import __version__ as __version__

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
    "redistribute",
    "reference_grasps",
    "search_grasps",
    "slip",
    "stiffness",
]
