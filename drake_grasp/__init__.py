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
    squeeze_limit,
)
from drake_grasp.batch import evaluate_grasps, read_table
from drake_grasp.closing import ClosedGrasp, close_hand
from drake_grasp.comparison import SolverComparison, solver_comparison
from drake_grasp.compliance import GraspCompliance
from drake_grasp.contacts import Contact, DeclaredContact, find_contacts, grasp_from_plant
from drake_grasp.controller import GraspDiagnostics, WholeHandGraspController
from drake_grasp.couplings import CoupledGrasp, actuation_map, compare_verdicts, coupled_grasp, heaviest_held
from drake_grasp.errors import GraspInputError, ModelError, SolverUnavailableError
from drake_grasp.example import gravity_wrench, paper_example, paper_geometry
from drake_grasp.export import load_grasp, load_subspaces, save_grasp, save_subspaces, to_jsonable
from drake_grasp.grasp import (
    GraspModel,
    cone_residual,
    contact_frame_from_normal,
    contact_grasp_block,
    friction_cone_ratio,
    skew,
    weight_wrench,
)
from drake_grasp.hand_analysis import HandAnalysis, analyze_hand
from drake_grasp.hand_contacts import find_hand_contacts
from drake_grasp.hands import HAND_MODELS, HandScene, make_hand_scene
from drake_grasp.kinematics import ContactKinematics
from drake_grasp.log import GraspLogger, SimulationLog
from drake_grasp.mjcf import Coupling
from drake_grasp.perturbation import evaluate_perturbations, perturbation_study
from drake_grasp.prediction import CompliancePrediction, predict_contact_forces, predict_contact_history
from drake_grasp.preload import closing_actuation_for_preload, closing_preload
from drake_grasp.programs import ForceProgram, ReducedForceProgram
from drake_grasp.quality import GraspQuality, grasp_quality
from drake_grasp.report import GraspAnalysis, PaperReport, analyze_grasp, paper_report, simulation_verdict
from drake_grasp.resistance import (
    ActiveEpsilon,
    ResistanceResult,
    active_epsilon,
    active_wrench_resistance,
    plot_resistance,
)
from drake_grasp.robust import RobustProblem6, RobustStep, optimize_forces_robust
from drake_grasp.scene import BUILTIN_MODELS, GraspScene, make_grasp_scene, models_dir, object_weight_wrench
from drake_grasp.simulation import Disturbance, ObjectWrenchSource, simulate
from drake_grasp.skipping import SkippingProgram, SkipStats, SolveSkipper
from drake_grasp.solvers import available_solvers, fast_options, solver_preset
from drake_grasp.subspaces import Subspaces, decompose
from drake_grasp.views import GraspForceVisualizer, add_grasp_views, frame_camera, wait_for_user

__version__ = "0.1.0"

__all__ = [
    # the grasp as matrices and its subspaces
    "GraspModel", "Subspaces", "decompose", "cone_residual", "contact_frame_from_normal", "contact_grasp_block",
    "friction_cone_ratio", "skew", "weight_wrench", "paper_example", "paper_geometry", "gravity_wrench",
    # the analysis and the convex problems
    "ClosureReport", "FeasibilityReport", "ForceSolution", "force_closure", "active_force_closure",
    "active_feasibility", "mu_threshold", "optimize_forces", "squeeze_limit", "ForceProgram", "ReducedForceProgram",
    "available_solvers", "fast_options", "solver_preset",
    # grasp quality and scale
    "GraspQuality", "grasp_quality", "ResistanceResult", "active_wrench_resistance", "ActiveEpsilon",
    "active_epsilon", "plot_resistance", "evaluate_grasps", "evaluate_perturbations", "perturbation_study",
    "read_table",
    # passive forces predicted
    "GraspCompliance", "CompliancePrediction", "predict_contact_forces", "predict_contact_history",
    "RobustProblem6", "RobustStep", "optimize_forces_robust",
    "SolveSkipper", "SkippingProgram", "SkipStats", "closing_preload", "closing_actuation_for_preload",
    # plants: scenes, contacts, kinematics, third-party hands
    "BUILTIN_MODELS", "GraspScene", "make_grasp_scene", "models_dir", "object_weight_wrench", "Contact",
    "DeclaredContact", "find_contacts", "grasp_from_plant", "ContactKinematics", "HAND_MODELS", "HandScene",
    "make_hand_scene", "find_hand_contacts", "Coupling", "CoupledGrasp", "actuation_map", "coupled_grasp",
    "compare_verdicts", "heaviest_held", "ClosedGrasp", "close_hand", "HandAnalysis", "analyze_hand",
    # the controller and the closed loop
    "WholeHandGraspController", "GraspDiagnostics", "Disturbance", "ObjectWrenchSource", "simulate", "SimulationLog",
    "GraspLogger",
    # Meshcat views of the analysis
    "GraspForceVisualizer", "add_grasp_views", "frame_camera", "wait_for_user",
    # reports and export
    "PaperReport", "GraspAnalysis", "paper_report", "analyze_grasp", "simulation_verdict", "SolverComparison",
    "solver_comparison", "save_grasp", "load_grasp", "save_subspaces", "load_subspaces", "to_jsonable",
    # errors
    "GraspInputError", "ModelError", "SolverUnavailableError",
]
