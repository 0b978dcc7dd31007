"""drake_grasp: force analysis of whole-hand grasps on Drake.

Implements "Force Analysis of Whole Hand Grasp by Multifingered Robotic Hand":
the active/passive × object/internal split of the contact-force space, active
force closure and active grasp feasibility, and grasp-force optimization
(Problems 4, 5, 6), plus G and H from a MultibodyPlant and a grasp controller.

Conventions (see :mod:`drake_grasp.grasp`): x_i = (t1, t2, n) is the force the
hand applies on the object in contact frame i, n into the object; wrenches are
[torque; force] in the world frame about the object origin; G x + w_ext = 0;
tau = H x.
"""

from drake_grasp.analysis import (
    ClosureReport,
    FeasibilityReport,
    ForceSolution,
    active_feasibility,
    active_force_closure,
    force_closure,
    mu_threshold,
    optimize_forces,
)
from drake_grasp.contacts import Contact, DeclaredContact, find_contacts, grasp_from_plant
from drake_grasp.controller import GraspDiagnostics, WholeHandGraspController
from drake_grasp.errors import GraspInputError, ModelError, SolverUnavailableError
from drake_grasp.example import gravity_wrench, paper_example, paper_geometry
from drake_grasp.grasp import (
    GraspModel,
    cone_residual,
    contact_frame_from_normal,
    contact_grasp_block,
    friction_cone_ratio,
    skew,
    weight_wrench,
)
from drake_grasp.kinematics import ContactKinematics
from drake_grasp.programs import ForceProgram
from drake_grasp.scene import BUILTIN_MODELS, GraspScene, make_grasp_scene, models_dir, object_weight_wrench
from drake_grasp.simulation import Disturbance, SimulationLog, simulate
from drake_grasp.solvers import available_solvers, fast_options
from drake_grasp.subspaces import Subspaces, decompose

__version__ = "0.1.0"

__all__ = [
    "BUILTIN_MODELS",
    "Contact",
    "ContactKinematics",
    "DeclaredContact",
    "GraspScene",
    "find_contacts",
    "grasp_from_plant",
    "make_grasp_scene",
    "models_dir",
    "ClosureReport",
    "FeasibilityReport",
    "ForceProgram",
    "ForceSolution",
    "GraspInputError",
    "GraspModel",
    "ModelError",
    "SolverUnavailableError",
    "Subspaces",
    "active_feasibility",
    "active_force_closure",
    "available_solvers",
    "contact_frame_from_normal",
    "cone_residual",
    "contact_grasp_block",
    "decompose",
    "Disturbance",
    "fast_options",
    "GraspDiagnostics",
    "simulate",
    "skew",
    "SimulationLog",
    "WholeHandGraspController",
    "force_closure",
    "friction_cone_ratio",
    "gravity_wrench",
    "mu_threshold",
    "object_weight_wrench",
    "optimize_forces",
    "paper_example",
    "paper_geometry",
    "weight_wrench",
]
