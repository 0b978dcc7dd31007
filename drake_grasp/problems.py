"""Deprecated: ``drake_grasp.problems`` was split into :mod:`drake_grasp.analysis` and
:mod:`drake_grasp.programs`; this alias goes in the next release."""

import warnings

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
from drake_grasp.programs import ForceProgram

warnings.warn(
    "drake_grasp.problems is deprecated; import from drake_grasp.analysis or drake_grasp.programs "
    "(or from drake_grasp)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = [
    "ClosureReport",
    "FeasibilityReport",
    "ForceProgram",
    "ForceSolution",
    "active_feasibility",
    "active_force_closure",
    "force_closure",
    "mu_threshold",
    "optimize_forces",
]
