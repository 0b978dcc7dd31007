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

import importlib

# Public name -> the module that defines it, imported on first use (PEP 562): ``import drake_grasp``
# loads no submodule, so a batch worker (``import drake_grasp.batch``) or the CLI pays for what
# it uses only (the whole package, pydrake.multibody and pydrake.systems included, is ~1 s).
_EXPORTS = {
    "analysis": (
        "ClosureReport", "FeasibilityReport", "ForceSolution", "active_feasibility", "active_force_closure",
        "force_closure", "mu_threshold", "optimize_forces", "squeeze_limit",
    ),
    "batch": ("evaluate_grasps", "read_table"),
    "batch_backends": ("ProcessPool",),
    "closing": ("ClosedGrasp", "close_hand"),
    "comparison": ("SolverComparison", "solver_comparison"),
    "compliance": ("GraspCompliance",),
    "contacts": ("Contact", "DeclaredContact", "find_contacts", "grasp_from_plant"),
    "controller": ("GraspDiagnostics", "WholeHandGraspController"),
    "couplings": (
        "ActuationMap", "CoupledGrasp", "actuation_map", "compare_verdicts", "coupled_grasp", "heaviest_held",
    ),
    "errors": ("GraspInputError", "ModelError", "SimulationError", "SimulationInterrupted", "SolverUnavailableError"),
    "parser_log": ("ParserWarning",),
    "example": ("PaperHandGeometry", "gravity_wrench", "paper_example", "paper_geometry"),
    "export": ("load_grasp", "load_subspaces", "save_grasp", "save_subspaces", "to_jsonable"),
    "grasp": (
        "GraspModel", "cone_residual", "contact_frame_from_normal", "contact_grasp_block", "friction_cone_ratio",
        "skew", "weight_wrench",
    ),
    "hand_analysis": ("HandAnalysis", "analyze_hand", "hand_grasp"),
    "hand_contacts": ("ContactReport", "find_hand_contacts"),
    "hands": ("HAND_MODELS", "HandScene", "make_hand_scene"),
    "push_response": ("PushResponse", "unknown_push_response"),
    "kinematics": ("ContactKinematics",),
    "log": ("GraspLogger", "SimulationLog"),
    "mjcf": ("Coupling",),
    "perturbation": ("PerturbationStudy", "evaluate_perturbations", "perturbation_study"),
    "prediction": ("ComplianceHistory", "CompliancePrediction", "predict_contact_forces", "predict_contact_history"),
    "preload": ("PreloadDesign", "PreloadReport", "closing_actuation_for_preload", "closing_preload"),
    "programs": ("ForceProgram", "ReducedForceProgram"),
    "quality": ("GraspQuality", "grasp_quality"),
    "report": ("GraspAnalysis", "PaperReport", "analyze_grasp", "paper_report", "simulation_verdict"),
    "resistance": (
        "ActiveEpsilon", "ResistanceProgram", "ResistanceResult", "active_epsilon", "active_wrench_resistance",
        "plot_resistance",
    ),
    "robust": ("RobustProblem6", "RobustSolution", "RobustStep", "optimize_forces_robust"),
    "scene": ("BUILTIN_MODELS", "GraspScene", "make_grasp_scene", "models_dir", "object_weight_wrench"),
    "simulation": ("Disturbance", "ObjectWrenchSource", "simulate"),
    "skipping": ("SkippingProgram", "SkipStats", "SolveSkipper"),
    "solvers": ("available_solvers", "fast_options", "solver_preset"),
    "subspaces": ("Subspaces", "decompose"),
    "verdict": ("SimulationVerdict",),
    "views": ("GraspForceVisualizer", "add_grasp_views", "frame_camera", "wait_for_user"),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}

__version__ = "0.1.0"

__all__ = [
    # the grasp as matrices and its subspaces
    "GraspModel", "Subspaces", "decompose", "cone_residual", "contact_frame_from_normal", "contact_grasp_block",
    "friction_cone_ratio", "skew", "weight_wrench", "paper_example", "paper_geometry", "PaperHandGeometry",
    "gravity_wrench",
    # the analysis and the convex problems
    "ClosureReport", "FeasibilityReport", "ForceSolution", "force_closure", "active_force_closure",
    "active_feasibility", "mu_threshold", "optimize_forces", "squeeze_limit", "ForceProgram", "ReducedForceProgram",
    "available_solvers", "fast_options", "solver_preset",
    # grasp quality and scale
    "GraspQuality", "grasp_quality", "ResistanceResult", "active_wrench_resistance", "ActiveEpsilon",
    "active_epsilon", "ResistanceProgram", "plot_resistance", "evaluate_grasps", "evaluate_perturbations",
    "perturbation_study", "PerturbationStudy",
    "read_table", "ProcessPool",
    # passive forces predicted
    "GraspCompliance", "CompliancePrediction", "ComplianceHistory", "predict_contact_forces", "predict_contact_history",
    "PushResponse", "unknown_push_response",
    "RobustProblem6", "RobustStep", "RobustSolution", "optimize_forces_robust",
    "SolveSkipper", "SkippingProgram", "SkipStats", "closing_preload", "PreloadReport", "closing_actuation_for_preload",
    "PreloadDesign",
    # plants: scenes, contacts, kinematics, third-party hands
    "BUILTIN_MODELS", "GraspScene", "make_grasp_scene", "models_dir", "object_weight_wrench", "Contact",
    "DeclaredContact", "find_contacts", "grasp_from_plant", "ContactKinematics", "HAND_MODELS", "HandScene",
    "make_hand_scene", "find_hand_contacts", "ContactReport", "Coupling", "CoupledGrasp", "ActuationMap",
    "actuation_map", "coupled_grasp",
    "compare_verdicts", "heaviest_held", "ClosedGrasp", "close_hand", "HandAnalysis", "analyze_hand", "hand_grasp",
    # the controller and the closed loop
    "WholeHandGraspController", "GraspDiagnostics", "Disturbance", "ObjectWrenchSource", "simulate", "SimulationLog",
    "GraspLogger",
    # Meshcat views of the analysis
    "GraspForceVisualizer", "add_grasp_views", "frame_camera", "wait_for_user",
    # reports and export
    "PaperReport", "GraspAnalysis", "paper_report", "analyze_grasp", "simulation_verdict", "SimulationVerdict",
    "SolverComparison",
    "solver_comparison", "save_grasp", "load_grasp", "save_subspaces", "load_subspaces", "to_jsonable",
    # errors and warnings
    "GraspInputError", "ModelError", "SimulationError", "SimulationInterrupted", "SolverUnavailableError",
    "ParserWarning",
]


def __getattr__(name):
    module = _MODULE_OF.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f"drake_grasp.{module}"), name)
    elif not name.startswith("_"):  # a submodule, as ``drake_grasp.analysis`` was with eager imports
        try:
            value = importlib.import_module(f"drake_grasp.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"drake_grasp.{name}":
                raise
            raise AttributeError(f"module 'drake_grasp' has no attribute {name!r}") from None
    else:
        raise AttributeError(f"module 'drake_grasp' has no attribute {name!r}")
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(_MODULE_OF))
