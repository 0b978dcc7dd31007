"""The controller's plans per contact set: :class:`ContactPlans`, a memo of ForceSteps and the tracking step.

When contact tracking (:mod:`drake_grasp.tracking`) changes the contact set, the controller
needs that set's :class:`~drake_grasp.force_step.ControlPlan` (kinematics, bases, built-once
programs): :class:`ContactPlans` makes it on first use (a rebuild, counted by the controller)
and keeps it for when the set comes back. Which set a Context is on lives in that Context; this
cache only remembers a pure function of the set.
"""

from __future__ import annotations

import numpy as np

from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.force_step import ForceStep, StepSettings, make_plan

__all__ = ["ContactPlans"]


class ContactPlans:
    """The controller's ForceStep per contact set (built on first use: a rebuild) and its tracking.

    The cache is a memo of a pure function of the set (its plan), not loop memory: which set a
    Context is on lives in that Context. Args: the shared :class:`StepSettings`, a
    :class:`~drake_grasp.tracking.ContactTracker`, the keyword arguments of :func:`make_plan`
    (``mu`` included) and the nominal set's ForceStep.
    """

    def __init__(self, settings: StepSettings, tracker, plan_args: dict, nominal: ForceStep):
        self.settings, self.tracker, self.plan_args, self.nominal = settings, tracker, plan_args, nominal
        self.plant = settings.plant
        self.context = self.plant.CreateDefaultContext()  # scratch of the tracking steps and rebuilds
        self.steps = {frozenset(nominal.plan.contact_names): nominal}

    @property
    def build_count(self) -> int:
        return sum(fp.build_count for step in self.steps.values() for fp in step.programs.values())

    def track(self, query, x_state, contact_set):
        """The next contact set from a QueryObject at ``x_state`` (None: unchanged or no answer).

        The signed distances decide most steps alone (:meth:`ContactTracker.unchanged`); the
        scratch context gets ``x_state`` (for the contacts and a new set's plan) only when they do not.
        """
        try:  # the query itself, not a copy fixed into the context (copying one costs ~1.5-3 ms)
            if self.tracker.unchanged(query, contact_set):
                return None
            self.plant.SetPositionsAndVelocities(self.context, x_state)
            return self.tracker.track(query, self.context, contact_set)
        except (RuntimeError, ValueError, ModelError):
            return None

    def step_for(self, contact_set) -> ForceStep:
        """The ForceStep of ``contact_set`` (a :class:`~drake_grasp.tracking.ContactSet`), its plan
        made at the last tracked positions on first use; a set that cannot be planned (or no
        contact) gets a ForceStep without a plan, whose ``message`` says why."""
        step_fn = self.steps.get(contact_set.key)
        if step_fn is None:
            key = contact_set.key
            plan, message = None, "no contacts"
            if len(contact_set):
                try:
                    plan = make_plan(self.plant, self.context, self.settings.object_body, contact_set.contacts,
                                     strict=False, **self.plan_args)
                except (RuntimeError, ValueError, ModelError, GraspInputError, np.linalg.LinAlgError) as exc:
                    message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            step_fn = ForceStep(self.settings, plan, message)
            self.steps[key] = step_fn
        return step_fn
