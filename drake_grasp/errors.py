"""Typed errors raised by drake_grasp.

Every error a user can trigger with bad input is a subclass of ``ValueError``
(so ``except ValueError`` keeps working) and its message names the argument and,
where it applies, the shapes involved.
"""


class GraspInputError(ValueError):
    """An argument given to the analysis core is malformed (shape, NaN/inf, range)."""


class ModelError(ValueError):
    """A model file, body name or plant does not fit what drake_grasp needs."""


class SolverUnavailableError(RuntimeError):
    """The requested MathematicalProgram solver is not available in this pydrake build."""
