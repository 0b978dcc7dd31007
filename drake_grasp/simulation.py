"""Closed-loop grasp simulation: :func:`simulate` → :class:`~drake_grasp.log.SimulationLog`.

The diagram: a scene (:func:`~drake_grasp.scene.make_grasp_scene`, SAP, point contact), a
:class:`~drake_grasp.controller.WholeHandGraspController` reading the plant state and driving its
actuation, an optional disturbance wrench on the object (through the plant's ``applied_spatial_force``
port), a :class:`~drake_grasp.log.GraspLogger` (its conventions: :mod:`drake_grasp.log`), optionally
Meshcat. On the built-in hands the passive internal part of ``x_sim - x_opt`` is not stationary: SAP
regularizes stiction, so a contact carrying a tangential force creeps and the U_PI part grows for
seconds while the object stays put (``docs/compliance.md``).
"""

from __future__ import annotations

import inspect
import logging
import math
import os
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem

from drake_grasp.contacts import warn_contact_gaps
from drake_grasp.controller import WholeHandGraspController
from drake_grasp.errors import (
    GraspInputError,
    SimulationError,
    SimulationInterrupted,
    check_choice,
    check_flag,
    check_output_path,
)
from drake_grasp.grasp import number_or_nan, weight_wrench_map
from drake_grasp.log import GraspLogger, SimulationLog
from drake_grasp.model_checks import check_plant
from drake_grasp.scene import GraspScene, make_grasp_scene

__all__ = ["Disturbance", "ObjectWrenchSource", "SimulationLog", "simulate"]

RESTORE_WARNING = 3.0  # simulate() warns when the restoring force exceeds this many times the force it was told


def _time(name: str, value, *, allow_none: bool = False, positive: bool = False, what: str = "disturbance ",
          at_least: float = 0.0):
    """A finite time [s] >= 0 (> 0 with ``positive``; >= ``at_least``), or None when allowed."""
    if value is None and allow_none:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GraspInputError(f"{what}{name} must be a number [s]; got {value!r}") from None
    if not math.isfinite(v) or v < max(0.0, at_least) or (positive and v == 0):
        bound = f">= {at_least:g}" if at_least > 0 else ("> 0" if positive else ">= 0")
        raise GraspInputError(f"{what}{name} must be finite and {bound} [s]; got {value!r}")
    return v


@dataclass(frozen=True)
class Disturbance:
    """A wrench on the object, applied at its origin, in W.

    Args:
        profile: "step" (on from ``start``), "ramp" (0 at ``start`` to full at
            ``start + ramp_time``) or "sinusoid" (``sin(2π (t - start) / period)`` from ``start``).
        force: (3,) force [N]. torque: (3,) torque [N·m] about the object origin.
        start: onset time [s]. stop: end time [s] (None: never).
        period: sinusoid period [s]. ramp_time: ramp duration [s].
    """

    profile: str = "step"
    force: Any = (0.0, 0.0, 0.0)
    torque: Any = (0.0, 0.0, 0.0)
    start: float = 0.5
    stop: float | None = None
    period: float = 0.5
    ramp_time: float = 0.5

    def __post_init__(self):
        check_choice("disturbance profile", self.profile, ("step", "ramp", "sinusoid"))
        for name in ("force", "torque"):
            try:
                v = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise GraspInputError(f"disturbance {name} must be a finite 3-vector; got "
                                      f"{getattr(self, name)!r}") from None
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise GraspInputError(f"disturbance {name} must be a finite 3-vector; got {getattr(self, name)!r}")
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        object.__setattr__(self, "start", _time("start", self.start))
        object.__setattr__(self, "stop", _time("stop", self.stop, allow_none=True))
        if self.stop is not None and self.stop <= self.start:
            raise GraspInputError(f"disturbance stop must be after start; got start={self.start}, stop={self.stop}")
        for name in ("period", "ramp_time"):
            object.__setattr__(self, name, _time(name, getattr(self, name), positive=True))

    @classmethod
    def from_spec(cls, spec) -> Disturbance | None:
        """A Disturbance from None, a Disturbance, or a dict of its fields."""
        if spec is None or isinstance(spec, Disturbance):
            return spec
        if isinstance(spec, Mapping):
            unknown = set(spec) - set(cls.__dataclass_fields__)
            if unknown:
                raise GraspInputError(
                    f"unknown disturbance keys {sorted(unknown)}; allowed: {sorted(cls.__dataclass_fields__)}"
                )
            return cls(**spec)
        raise GraspInputError(f"disturbance must be None, a Disturbance or a dict; got {type(spec).__name__}")

    def scale(self, t: float) -> float:
        """The profile's factor at time t (0 before ``start`` and after ``stop``)."""
        if t < self.start or (self.stop is not None and t >= self.stop):
            return 0.0
        s = t - self.start
        if self.profile == "step":
            return 1.0
        if self.profile == "ramp":
            return min(1.0, s / self.ramp_time)
        return float(np.sin(2.0 * np.pi * s / self.period))

    def wrench(self, t: float) -> np.ndarray:
        """``[torque; force]`` (6,) at time t."""
        return self.scale(t) * np.concatenate([self.torque, self.force])


class ObjectWrenchSource(LeafSystem):
    """A disturbance on the object, and the wrench a controller is told (for your own diagrams).

    Ports: input ``body_poses`` (the plant's body poses); output ``spatial_forces`` (the
    disturbance as an ExternallyAppliedSpatialForce list, for the plant's applied spatial force
    input) and ``external_wrench`` (6,): the object's weight plus, when ``known``, the
    disturbance, ``[torque; force]`` about the object origin in W (for the controller's
    ``external_wrench`` input). ``simulate()`` wires one the same way.

    Args:
        plant, object_body: the finalized plant and the object's body.
        disturbance: None, a :class:`Disturbance`, or a sequence of them (their sum).
        known: add the disturbance to ``external_wrench``.
        lead: ``external_wrench`` tells the disturbance ``lead`` seconds ahead [s] (>= 0); None: the
            plant's step. A discrete controller's command computed at t reaches a discrete plant at
            its next step (Drake updates both at t from the state before), so a push told at t acts
            one step unopposed: the lead makes the command meet the push it was made for (a push
            scheduled, "known"; exact when the controller's period equals the plant's step, as
            ``simulate`` sets it; ``simulate`` leads by ``min(period, step)``). 0 models a measured
            push, told as it acts.
    """

    def __init__(self, plant, object_body, disturbance=None, known: bool = True, lead: float | None = None):
        super().__init__()
        check_plant(plant)
        lead_value = plant.time_step() if lead is None else number_or_nan(lead)
        if not (math.isfinite(lead_value) and lead_value >= 0):
            raise GraspInputError(f"lead must be a finite number >= 0 [s]; got {lead!r}")
        self._lead = lead_value
        if disturbance is None or isinstance(disturbance, Disturbance):
            parts = () if disturbance is None else (disturbance,)
        else:
            try:
                parts = tuple(Disturbance.from_spec(d) for d in disturbance)
            except TypeError:
                raise GraspInputError("disturbance must be None, a Disturbance or a sequence of them; got "
                                      f"{type(disturbance).__name__}") from None
        self._disturbances = parts
        self._known = bool(known)
        self._index = object_body.index()
        context = plant.CreateDefaultContext()
        self._f_W = object_body.get_mass(context) * plant.gravity_field().gravity_vector()
        self._p_BoBcm_B = np.array(object_body.CalcCenterOfMassInBodyFrame(context))
        self._weight_A, self._weight_c = weight_wrench_map(self._p_BoBcm_B, self._f_W)  # per step: one product
        self._poses = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc_forces
        )
        self.DeclareVectorOutputPort("external_wrench", 6, self._calc_wrench)

    def _disturbance_at(self, t):
        w = np.zeros(6)
        for d in self._disturbances:
            w += d.wrench(t)
        return w

    def _calc_forces(self, context, output):
        w = self._disturbance_at(context.get_time())
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._index
        force.p_BoBq_B = np.zeros(3)
        force.F_Bq_W = SpatialForce(tau=w[:3], f=w[3:])
        output.set_value([force])

    def _calc_wrench(self, context, output):
        X_WO = self._poses.Eval(context)[int(self._index)]
        w = self._weight_A @ X_WO.rotation().matrix().ravel() + self._weight_c  # = weight_wrench(R_WO, p, f_W)
        if self._known:
            w = w + self._disturbance_at(context.get_time() + self._lead)
        output.SetFromVector(w)


def simulate(scene: str | os.PathLike = "paper_hand", duration: float = 2.0, disturbance=None, controller=None,
             meshcat=None, record: str | os.PathLike | None = None, known_disturbance: bool = True, *,
             time_step: float | None = None, contact_approximation: str | None = None,
             object_body: str | None = None,
             q0=None, realtime_rate: float = 0.0, visualize_period: float = 1 / 64,
             progress: Callable[[float, float], None] | None = None, progress_period: float = 0.1,
             scene_options: Mapping | None = None, track_contacts: bool = True,
             object_model: str | os.PathLike | None = None, predict_forces: bool = False,
             log_period: float | None = None) -> SimulationLog:
    """Simulates the controlled grasp and returns what happened.

    Args:
        scene: a model name ("paper_hand", "three_finger_hand", "shadow_hand", ...), a model file
            (see :func:`~drake_grasp.scene.make_grasp_scene`; a MuJoCo hand needs
            ``scene_options={"palm_body": ...}``), or a GraspScene not yet built (its plant's settings
            are used; then leave ``time_step``, ``contact_approximation``, ``object_body``, ``q0``,
            ``object_model`` and ``scene_options`` unset).
        duration: simulated time [s].
        disturbance: None, a :class:`Disturbance` or a dict of its fields: a wrench on the
            object at its origin, in W.
        controller: None (defaults) or a dict of :class:`WholeHandGraspController` keyword
            arguments (its contacts are discovered at the scene's nominal configuration
            unless ``contacts=`` is given).
        meshcat: None, True (``StartMeshcat()``) or a Meshcat instance; adds a
            MeshcatVisualizer and a ContactVisualizer.
        record: a path: record the run in Meshcat and save ``meshcat.StaticHtml()`` there
            (starts a Meshcat if none is given; localhost, works offline).
        known_disturbance: feed weight + disturbance to the controller's ``external_wrench``, told
            ahead by ``min(period, plant step)`` (a scheduled push, :class:`ObjectWrenchSource`'s
            ``lead``: the command then meets the push it was computed for); False leaves it
            assuming the weight only.
        time_step: plant time step [s] (0: a continuous plant, slow); None: 1 ms. The controller's
            period defaults to ``max(1 ms, time_step)``. contact_approximation: "sap" (None, the
            tested one), "similar", "lagged" or "tamsi". The plant uses point contact (a GraspScene keeps
            its own contact model: the log reads point pairs and hydroelastic contacts). Leave both None
            with a GraspScene: its plant has them.
        object_body, q0: passed to :func:`~drake_grasp.scene.make_grasp_scene`. A third-party hand
            (``"shadow_hand"``, ...) without ``q0`` is first closed on its object with
            :func:`~drake_grasp.closing.close_hand`.
        object_model: an extra model file holding the object, for a user hand model (as
            :func:`~drake_grasp.scene.make_grasp_scene`).
        predict_forces: also predict the contact forces with the compliance model
            (:class:`~drake_grasp.compliance.GraspCompliance` from the plant's SAP parameters, no
            tangential spring, and :func:`~drake_grasp.prediction.predict_contact_history` fed each
            row's applied actuation and wrench): ``log.x_pred`` (N, 3n) beside ``log.x_sim``. Needs the
            contacts found at the grasp's configuration to be the controller's (else ``x_pred`` stays
            None).
        scene_options: further keyword arguments of :func:`~drake_grasp.hands.make_hand_scene`
            for a third-party hand (e.g. ``{"object": "cylinder", "fix_wrist": False}``).
        track_contacts: connect the scene graph's query to the controller's ``geometry_query``
            input (contact tracking; False: the nominal contacts are assumed throughout).
        realtime_rate: Simulator target rate (0: as fast as possible).
        visualize_period: Meshcat publish period [s].
        progress: called as ``progress(simulated_time_s, wall_time_s)`` every
            ``progress_period`` of simulated time [s] and at the end (e.g. a progress bar).
        log_period: the log's period [s], at least the controller's (None: its, a row per step). Rows are
            read after the run (~0.3 ms of wall each); until then each holds its state, contact results and
            diagnostics: at a row per 1 ms the paper hand's run holds ~5 MB per simulated second (194 MB over
            the start after 20 s), its log 2 MB. Log less on long runs (0.01: a tenth); the summary's counts
            ("ok" at every step, the fewest contacts) are then over the logged rows.

    Returns:
        :class:`SimulationLog`; ``log.summary()`` gives the headline numbers.

    Raises:
        GraspInputError / ModelError: a bad argument or model, before the simulation starts.
        SimulationError: Drake's step of the plant failed (e.g. the Shadow hand under "tamsi": its
            solver does not converge), with the simulated time it failed at.
    """
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise GraspInputError(f"duration must be a number [s]; got {duration!r}") from None
    if not (np.isfinite(duration) and duration > 0):
        raise GraspInputError(f"duration must be finite and > 0 [s]; got {duration!r}")
    if progress is not None and not callable(progress):
        raise GraspInputError(f"progress must be None or a callable(sim_time, wall_time); got {progress!r}")
    # (a period of 1e-300 s never advanced t: a hang)
    progress_period = _time("progress_period", progress_period, positive=True, what="", at_least=1e-6)
    log_period = _time("log_period", log_period, allow_none=True, positive=True, what="")
    known_disturbance, track_contacts, predict_forces = (check_flag(n, v) for n, v in (
        ("known_disturbance", known_disturbance), ("track_contacts", track_contacts),
        ("predict_forces", predict_forces)))
    if not (math.isfinite(number_or_nan(realtime_rate)) and number_or_nan(realtime_rate) >= 0):
        raise GraspInputError(f"realtime_rate must be a finite number >= 0 (0: as fast as possible); got "
                              f"{realtime_rate!r}")
    if record is not None:  # before the run, not after it (a bad path failed only at the end)
        record = check_output_path(record, "record")
        if record.suffix.lower() != ".html":  # (an HTML page had gone into "x.txt"; the CLI's --record the same)
            raise GraspInputError(f"record must be an .html path (a Meshcat replay page); got {os.fspath(record)!r}")
    visualize_period = _time("visualize_period", visualize_period, positive=True, what="", at_least=1e-4)
    dist = Disturbance.from_spec(disturbance)
    if controller is not None and not isinstance(controller, Mapping):
        raise GraspInputError(f"controller must be None or a dict of controller keyword arguments; got "
                              f"{type(controller).__name__}")
    kwargs = dict(controller or {})
    known = set(inspect.signature(WholeHandGraspController.__init__).parameters) - {"self", "plant", "object_body",
                                                                                    "scene_graph"}
    unknown = sorted(set(kwargs) - known)
    if unknown:  # (scene_graph too: simulate gives the scene's, a given one was silently replaced)
        raise GraspInputError(f"controller: unknown option(s) {unknown}; WholeHandGraspController takes "
                              f"{sorted(known)} here (simulate gives it the scene's SceneGraph)")
    if scene_options is not None and not isinstance(scene_options, Mapping):
        raise GraspInputError(f"scene_options must be None or a dict; got {type(scene_options).__name__}")
    own = sorted(set(scene_options or {}) & {"time_step", "contact_approximation", "contact_model", "object_body",
                                             "object_model", "q0", "builder"})
    if own:
        raise GraspInputError(f"scene_options {own}: pass them to simulate itself (contact_model: simulate uses "
                              "point contact, the contacts its log reads)")
    if isinstance(scene, GraspScene):
        given = [name for name, value in (("object_body", object_body), ("q0", q0), ("object_model", object_model),
                                          ("scene_options", scene_options)) if value is not None]
        given += [name for name, value in (("time_step", time_step), ("contact_approximation", contact_approximation))
                  if value is not None]
        if scene.diagram is not None or given:
            built = ("its diagram is built already (an analysis, create_context() or build() builds it), and simulate "
                     "adds systems to an unbuilt one: make the scene again for it (make_grasp_scene(...)), or "
                     f"simulate({scene.model!r}, q0=scene.q0, ...) with the same options")
            raise GraspInputError("scene: " + (f"a GraspScene brings its own plant: leave {given} unset" if given else
                                               built))
        gs, time_step = scene, scene.plant.time_step()  # (its settings, for the messages below too)
        contact_approximation = "continuous" if time_step == 0 else \
            str(scene.plant.get_discrete_contact_approximation()).split(".")[-1][1:].lower()  # (Drake: kLagged at 0)
    else:
        time_step = 1e-3 if time_step is None else time_step
        contact_approximation = "sap" if contact_approximation is None else contact_approximation
        gs = make_grasp_scene(scene, time_step=time_step, contact_approximation=contact_approximation,
                              contact_model="point", object_body=object_body, object_model=object_model, q0=q0,
                              **dict(scene_options or {}))
    if dist is not None and dist.profile == "sinusoid" and 0 < float(time_step) and dist.period <= 2.0 * time_step:
        raise GraspInputError(f"disturbance period {dist.period:g} s is at most twice the time step {time_step:g} s: "
                              "sampled at the steps, the sinusoid vanishes or aliases")
    from drake_grasp.hand_contacts import touches_beyond_palm  # (hands build on scenes)

    if getattr(gs, "palm_body", None) is not None and q0 is None and not (gs is scene and touches_beyond_palm(gs)):
        # a third-party hand (HandScene) not closed yet: close it. (A scene given closed is kept: closing it
        # again from its grasp moved the Shadow's joints by up to 0.04 rad.)
        from drake_grasp.closing import close_hand  # closing builds on hands, which builds on scenes

        close_hand(gs)  # sets gs.q0 and the plant's default positions to the closed grasp
    builder, plant = gs.builder, gs.plant
    kwargs.setdefault("grasp_positions", gs.q0)
    kwargs.setdefault("period", max(1e-3, plant.time_step()))  # one update per plant step at most
    if getattr(gs, "couplings", None):
        kwargs.setdefault("couplings", gs.couplings)
    if "contacts" not in kwargs:
        kwargs["scene_graph"] = gs.scene_graph
    ctrl = builder.AddSystem(WholeHandGraspController(plant, gs.object_body, **kwargs))
    ctrl.set_name("grasp_controller")
    if duration < ctrl.period:  # (a 0.5 ms run had one row, read "held, contacts opened" with none pushing)
        raise GraspInputError(f"duration {duration:g} s is shorter than one control period ({ctrl.period:g} s)")
    builder.Connect(plant.get_state_output_port(), ctrl.get_plant_state_input_port())
    builder.Connect(ctrl.get_actuation_output_port(), plant.get_actuation_input_port())
    if track_contacts:  # contact tracking: the scene graph's query, hand-object pairs only (drake_grasp.tracking)
        builder.Connect(gs.scene_graph.get_query_output_port(), ctrl.get_geometry_query_input_port())
    if dist is not None:  # without one, the controller's unconnected external_wrench is the weight
        source = builder.AddSystem(ObjectWrenchSource(plant, gs.object_body, dist, known_disturbance,
                                                      lead=min(ctrl.period, plant.time_step())))  # (see its lead)
        source.set_name("object_wrench")
        builder.Connect(plant.get_body_poses_output_port(), source.get_input_port(0))
        builder.Connect(source.get_output_port(0), plant.get_applied_spatial_force_input_port())
        if known_disturbance:
            builder.Connect(source.get_output_port(1), ctrl.get_external_wrench_input_port())
    if log_period is not None and (predict_forces or abs(round(log_period / ctrl.period) * ctrl.period - log_period)
                                   > 1e-9 * log_period or log_period < ctrl.period * (1 - 1e-9)):
        raise GraspInputError("log_period with predict_forces: its force model steps at the rows; log every step" if
                              predict_forces else f"log_period {log_period:g} s must be a whole multiple of the "
                              f"controller's period {ctrl.period:g} s (each row is one control step's)")
    logger = builder.AddSystem(GraspLogger(plant, ctrl, ctrl.period if log_period is None else log_period))
    logger.set_name("grasp_logger")
    builder.Connect(plant.get_state_output_port(), logger.get_input_port(0))
    builder.Connect(plant.get_contact_results_output_port(), logger.get_input_port(1))
    builder.Connect(ctrl.get_diagnostics_output_port(), logger.get_input_port(2))

    visualizer = views = None
    if record is not None and meshcat is None:
        meshcat = True
    if meshcat is not None and meshcat is not False:
        from pydrake.geometry import StartMeshcat

        from drake_grasp.views import add_grasp_views  # force arrows, friction cones, a framed camera

        if meshcat is True:
            meshcat = StartMeshcat()
        visualizer, views = add_grasp_views(builder, gs, ctrl, meshcat, publish_period=visualize_period)
    diagram = gs.build()
    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), gs.q0)
    warn_contact_gaps(plant, context, gs.object_body, 2e-6, gaps=False)  # a start deep in the object: said (a
    # q0 4.9 mm into it was "lost" with no word why)
    if visualizer is not None and record is not None:
        visualizer.StartRecording()
    wall0 = time.perf_counter()
    _advance(simulator, 0.0, gs.model, contact_approximation, time_step)  # Initialize
    t, interrupt = 0.0, None
    try:
        while t < duration:
            t = duration if progress is None else min(duration, t + progress_period)
            _advance(simulator, t, gs.model, contact_approximation, time_step)
            if progress is not None:
                progress(t, time.perf_counter() - wall0)
    except KeyboardInterrupt as exc:  # Ctrl-C: the run so far is still logged (the error's .log)
        interrupt = exc
    reached = duration if interrupt is None else simulator.get_context().get_time()
    if logger.raw and logger.raw[-1][0] < reached - 1e-12:  # the end (or the interrupt) is a row too
        logger.ForcedPublish(logger.GetMyContextFromRoot(simulator.get_context()))
    wall = time.perf_counter() - wall0
    html = None
    if visualizer is not None and record is not None:
        visualizer.StopRecording()
        visualizer.PublishRecording()
        html = os.fspath(record)
        with open(html, "w", encoding="utf-8") as fh:
            fh.write(views.static_html())  # the page with the views' legend
    # The true friction is the geometry's (a contact found in the plant knows it); the controller's mu
    # may be a user's assumption, above it (then the design cones are wider than the real ones).
    true_mu = np.array([m if c.mu is None else c.mu for c, m in zip(ctrl.contacts, ctrl.mu, strict=True)])
    over = np.flatnonzero(np.asarray(ctrl.mu) / ctrl.mu_safety > true_mu * (1 + 1e-9))
    if over.size:
        logging.getLogger("drake_grasp").warning(
            "the controller designs with mu %s / mu_safety %.3g above the true friction %s at %s: its forces may "
            "slide", np.round(np.asarray(ctrl.mu)[over], 3).tolist(), ctrl.mu_safety,
            np.round(true_mu[over], 3).tolist(), [ctrl.contact_names[i] for i in over])
    log = SimulationLog.from_rows(
        logger.process(), contact_names=tuple(ctrl.contact_names), mu=true_mu,
        mu_design=np.array(ctrl.mu) / ctrl.mu_safety, tau_limit=np.array(ctrl.tau_max), tau_min=np.array(ctrl.tau_min),
        wall_time=wall, duration=reached, scene=gs.model, disturbance=dist, known_disturbance=bool(known_disturbance),
        problem_order=tuple(ctrl.problem_order), html=html, min_normal_force=float(ctrl.min_normal_force),
        closure_margin=None if ctrl.closure is None else float(ctrl.closure.margin))
    if interrupt is not None:
        raise SimulationInterrupted(f"simulate({gs.model!r}) interrupted at t = {reached:.4g} s of {duration:g} s: "
                                    "this error's .log holds the run so far", log) from interrupt
    if predict_forces:
        log.x_pred = _predicted_forces(gs, ctrl, log)
    # Not when a push the controller is not told of explains it, nor for a lost grasp (the regulation
    # pulling at a lost object saturates): then something else is pushing.
    restoring = log.restoring_force()
    if restoring["restore_over_wrench"] > RESTORE_WARNING and (known_disturbance or dist is None) \
            and log.summary()["held"]:
        warnings.warn(f"the pose regulation pushed up to {restoring['max_restore_force_N']:.3g} N, "
                      f"{restoring['restore_over_wrench']:.3g}x the weight and known push, to hold the object: a force "
                      "the controller does not model is fighting the grasp (e.g. the object starting pressed into "
                      "the palm); its torques go to that", UserWarning, stacklevel=2)
    return log


def _advance(simulator, t: float, model, contact_approximation: str, time_step: float) -> None:
    """``simulator.AdvanceTo(t)`` (t = 0: ``Initialize``); a failed plant step is a SimulationError (the
    controller catches its own failures)."""
    try:
        if t > 0:
            simulator.AdvanceTo(t)
        else:
            simulator.Initialize()
    except RuntimeError as exc:
        text = next((line for line in str(exc).splitlines() if line.strip()), type(exc).__name__)
        tested = contact_approximation == "sap" and time_step > 0
        raise SimulationError(
            f"Drake's simulation of {model} failed at t = {simulator.get_context().get_time():.4g} s "
            f"(contact_approximation={contact_approximation!r}, time_step={time_step:g} s): {text.split('. ')[0]}"
            + ("" if tested else "; SAP ('sap') with time_step > 0 is the tested setting")) from exc


def _predicted_forces(gs, ctrl, log):
    """x_pred (N, 3n) from the compliance model with SAP's parameters, or None when the contacts found
    at the grasp's configuration are not the controller's (the model needs their geometries).

    Built-in hands: the quasistatic history model with SAP's contact law (``docs/compliance.md``). A hand with couplings
    (the Shadow hand): the coupled model on the controller's nominal grasp, with SAP's contact law,
    the hand's and the object's inertia and the preload the closing's penetration leaves (the
    model that predicts it within 15 %, docs/compliance.md's Shadow section)."""
    from drake_grasp.compliance import GraspCompliance  # the compliance model builds on contacts and scenes
    from drake_grasp.prediction import predict_contact_history

    context = gs.create_context()
    gs.plant.SetPositions(gs.plant_context(context), ctrl.grasp_positions)
    couplings = tuple(ctrl.couplings)
    grasp = ctrl.nominal_grasp if couplings else gs.grasp(context)
    if tuple(grasp.contact_names) != tuple(log.contact_names):
        return None
    compliance = GraspCompliance.from_plant(gs.plant, context, grasp, tangential_ratio=0.0, couplings=couplings)
    if not couplings:  # SAP's own (convex) contact law: the active-set tests had cycled under a 16 N push,
        # with normals of -261 N and forces that broke equilibrium by 16 N (a researcher's run)
        return predict_contact_history(grasp, log.times, log.tau, log.w_ext, compliance, contact_law="sap").x
    from drake_grasp.sap_contact import contact_penetrations

    preload = np.zeros(grasp.num_forces)
    preload[2::3] = compliance.k_normal * contact_penetrations(gs.plant, context, gs.object_body, grasp.contacts)
    return predict_contact_history(grasp, log.times, log.tau, log.w_ext, compliance, preload=preload,
                                   dynamics=True, contact_law="sap").x
