"""Runs one forced update of a WholeHandGraspController (shared by the controller tests)."""


def step(controller, x_state, wrench=None, context=None):
    """Fixes the inputs, runs the update; returns (actuation copy, diagnostics, context)."""
    context = controller.CreateDefaultContext() if context is None else context
    controller.get_plant_state_input_port().FixValue(context, x_state)
    if wrench is not None:
        controller.get_external_wrench_input_port().FixValue(context, wrench)
    controller.step(context)
    u = controller.get_actuation_output_port().Eval(context).copy()
    return u, controller.get_diagnostics_output_port().Eval(context), context
