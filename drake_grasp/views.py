"""Meshcat views of a controlled grasp: force arrows, friction cones, a framed camera.

:class:`GraspForceVisualizer` (a LeafSystem) draws, at every publish, at each controller
contact i:

* the optimizer's force ``x_i`` (from the controller's diagnostics) split into its ACTIVE
  part (``AO + AI``, the part the joint torques command) and its PASSIVE part (``PO + PI``),
  as two arrows of different colours;
* the simulated force (the plant's point-pair contact results, matched to controller
  contacts by hand body as in :mod:`drake_grasp.log`) as a third arrow;
* two translucent friction cones: the design cone (``mu / mu_safety``, what the optimizer
  used) and the true cone (``mu``, what the plant simulates).

Conventions: forces are the force the HAND applies ON the OBJECT (``x_i = (t1, t2, n)`` in
contact frame C_i, ``n`` into the object, ``R_WC = R_WO R_OC``, ``p_WC = X_WO p_OC``). An
arrow is drawn as a push: its TIP is at the contact point and it points along the force,
so its shaft lies outside the object. A cone has its apex at the contact point and opens
outward along ``-n`` with half-angle ``atan(mu)``: an arrow lying inside its cone is a force
inside that friction cone. Arrow length = ``|f| / newtons_per_meter`` [m]; the scale is
stated in the Meshcat path (``/grasp/forces at <k> N per m/...``) and in the grey scale bar
at ``/grasp/legend`` (a force of a round size drawn beside the object, its size in the path).

Each group is its own Meshcat path: toggle optimizer vs simulated forces and either cone
family in the controls tree ("Scene" → "grasp"), live or in a saved recording; live, the
button "grasp forces: optimizer / simulated / both" cycles them. Poses, lengths and
visibility are set with ``time_in_recording``, so a ``MeshcatVisualizer`` recording
animates them; :meth:`GraspForceVisualizer.static_html` adds the legend to the saved page.
Colours (:data:`COLORS`) avoid the built-in hands' blue, orange, green and the red object.
The pure geometry (arrow and cone poses, sizes, the camera) is in :mod:`drake_grasp.view_geometry`.
"""

from __future__ import annotations

import math
import select
import sys
import time

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatCone, Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_grasp.controller import WholeHandGraspController
from drake_grasp.errors import GraspInputError, check_choice
from drake_grasp.view_geometry import (
    arrow_pose,
    beside_offset,
    cone_pose,
    frame_camera,
    friction_cone_shape,
    nice_scale,
    object_size,
    scale_bar_pose,
    simulated_forces,
)

__all__ = ["COLORS", "GraspForceVisualizer", "add_grasp_views", "arrow_pose", "cone_pose",
           "friction_cone_shape", "frame_camera", "legend_html", "legend_lines", "nice_scale", "object_size",
           "wait_for_user"]

#: Colours (r, g, b, a) of the views.
COLORS = {
    "active": (1.0, 0.92, 0.0, 1.0),       # yellow: optimizer force, active part (AO + AI)
    "passive": (0.65, 0.1, 0.9, 1.0),      # purple: optimizer force, passive part (PO + PI)
    "simulated": (0.0, 0.85, 0.85, 1.0),   # cyan: simulated (point-pair) force
    "design_cone": (1.0, 1.0, 1.0, 0.40),  # white: friction cone of the design mu (mu / mu_safety)
    "true_cone": (0.2, 0.2, 0.25, 0.18),   # dark grey: friction cone of the true mu
    "scale_bar": (0.15, 0.15, 0.15, 1.0),
}
_SHOW = ("optimizer", "simulated", "both")
_BUTTON = "grasp forces: optimizer / simulated / both"


def _rgba(key: str) -> Rgba:
    return Rgba(*COLORS[key])


def legend_lines(newtons_per_meter: float, scale_bar_newtons: float, mu, mu_safety: float) -> list[str]:
    """The views' legend, one line per entry: colours, the arrow scale [N/m], the cones' mu ((n,) true mu)."""
    mu = np.asarray(mu, dtype=float)
    mu_design = mu / mu_safety

    def span(v):
        return f"{v.min():.3g}" if np.ptp(v) < 1e-12 else f"{v.min():.3g}-{v.max():.3g}"

    bar_cm = 100 * scale_bar_newtons / newtons_per_meter
    return [
        f"Contact forces on the object, {newtons_per_meter:g} N per m "
        f"(scale bar {scale_bar_newtons:g} N = {bar_cm:.3g} cm); tip at the contact",
        "yellow: optimizer, active part (AO+AI)",
        "purple: optimizer, passive part (PO+PI)",
        "cyan (thin): simulated",
        f"white cones: design mu {span(mu_design)} (mu / {mu_safety:g}); "
        f"grey cones: true mu {span(mu)}",
    ]


def legend_html(page: str, lines) -> str:
    """``page`` (a Meshcat static HTML page) with ``lines`` drawn as a legend box over the view.

    A line starting with a colour name of :data:`COLORS`' arrows gets a swatch of that colour.
    """
    import html

    colors = {"yellow": COLORS["active"], "purple": COLORS["passive"], "cyan": COLORS["simulated"]}
    rows = []
    for line in lines:
        text = html.escape(line)
        for word, rgba in colors.items():
            if text.startswith(word):
                r, g, b = (int(255 * c) for c in rgba[:3])
                text = f'<span style="color:rgb({r},{g},{b});font-weight:bold">&#9632;</span> ' + text
        rows.append(text)
    legend = ('<div id="grasp-legend" style="position:fixed;left:8px;bottom:8px;z-index:10;'
              'background:rgba(255,255,255,0.82);padding:6px 9px;border-radius:4px;'
              'font:12px sans-serif;line-height:1.45;color:#222;pointer-events:none">'
              + "<br>".join(rows) + "</div>")
    at = page.rfind("</body>")
    return page[:at] + legend + page[at:] if at >= 0 else page + legend


def nominal_max_force(controller: WholeHandGraspController, plant) -> float:
    """Largest |x_i| [N] of one controller step at its grasp positions (1 N if it fails or is 0)."""
    ctx = controller.CreateDefaultContext()
    nv = plant.num_velocities()
    controller.get_plant_state_input_port().FixValue(ctx, np.concatenate([controller.grasp_positions, np.zeros(nv)]))
    x = np.asarray(controller.step(ctx).x).reshape(-1, 3)
    norms = np.linalg.norm(x, axis=1) if x.size else np.zeros(0)
    return float(norms.max()) if norms.size and np.all(np.isfinite(norms)) and norms.max() > 0 else 1.0


class GraspForceVisualizer(LeafSystem):
    """Draws optimizer and simulated contact forces and friction cones in Meshcat (see the module).

    Ports:
        input ``plant_state`` (nq + nv): the plant's ``[q; v]``.
        input ``diagnostics`` (abstract): the controller's
            :class:`~drake_grasp.diagnostics.GraspDiagnostics` (``x``, ``parts``).
        input ``contact_results`` (abstract): the plant's ContactResults (point pairs; a
            hydroelastic contact is not drawn).

    Args:
        meshcat: the Meshcat to draw in.
        plant: the finalized plant. controller: its :class:`WholeHandGraspController`.
        newtons_per_meter: arrow scale [N/m] (length = |f| / scale). None: the round number
            (1, 2, 5 × 10^k N/m, :func:`nice_scale`) nearest to the one that draws the largest
            optimizer force at the controller's grasp positions one object size long (so it is
            0.6 to 1.6 sizes; one controller step at construction).
        show: forces visible at start, "optimizer", "simulated" or "both" (the others are
            drawn too, hidden; toggle them in the controls tree).
        publish_period: [s]; match the MeshcatVisualizer's so a recording has every frame.
        size: object size [m] (default :func:`object_size` from the controller's contacts).
        cone_height_factor: cone height in object sizes.
        view_point: (3,) a point in W the scene is seen from (the camera, as
            :func:`frame_camera` returns it), or None. Given, each simulated arrow is drawn
            beside the optimizer's (shifted by about one shaft width across the line of sight)
            instead of inside it: the two are often nearly equal.
        prefix: Meshcat path of the views.

    Attributes: ``newtons_per_meter``, ``size``, ``forces_path``, ``scale_bar_newtons``.
    """

    def __init__(self, meshcat: Meshcat, plant, controller: WholeHandGraspController, *,
                 newtons_per_meter: float | None = None, show: str = "both", publish_period: float = 1 / 64,
                 size: float | None = None, cone_height_factor: float = 0.25, view_point=None,
                 prefix: str = "/grasp"):
        super().__init__()
        if not isinstance(controller, WholeHandGraspController):
            raise GraspInputError(f"controller must be a WholeHandGraspController; got {type(controller).__name__}")
        check_choice("show", show, _SHOW)
        if not (isinstance(publish_period, (int, float)) and math.isfinite(publish_period) and publish_period > 0):
            raise GraspInputError(f"publish_period must be finite and > 0 [s]; got {publish_period!r}")
        if newtons_per_meter is not None and not (math.isfinite(newtons_per_meter) and newtons_per_meter > 0):
            raise GraspInputError(f"newtons_per_meter must be finite and > 0 [N/m]; got {newtons_per_meter!r}")
        self._meshcat, self._plant, self._controller = meshcat, plant, controller
        self._context = plant.CreateDefaultContext()  # scratch: every publish sets its state
        contacts = controller.contacts
        self._n = len(contacts)
        self._p_OC = np.array([c.p_OC for c in contacts])
        self._R_OC = np.array([c.R_OC for c in contacts])
        self._bodies = np.array([c.body_index for c in contacts])
        self._object_index = int(controller.object_body.index())
        self.size = float(size) if size is not None else object_size(plant, controller.object_body, contacts=contacts)
        if newtons_per_meter is None:
            newtons_per_meter = nice_scale(nominal_max_force(controller, plant) / self.size)
        self.newtons_per_meter = float(newtons_per_meter)
        self.scale_bar_newtons = nice_scale(0.6 * self.size * self.newtons_per_meter, rounding="down")
        self._show = show
        self._prefix = prefix.rstrip("/")
        npm = f"{self.newtons_per_meter:g}"
        self.forces_path = f"{self._prefix}/forces at {npm} N per m"
        names = [str(nm).replace("/", "_") for nm in controller.contact_names]
        self._arrow_paths = {key: [f"{self.forces_path}/{group}/{nm}" for nm in names]
                             for key, group in (("active", "optimizer active (AO+AI)"),
                                                ("passive", "optimizer passive (PO+PI)"),
                                                ("simulated", "simulated"))}
        self._names = names
        self._cone_height = cone_height_factor * self.size
        self.view_point = None if view_point is None else np.asarray(view_point, dtype=float).reshape(3)
        self._drawn = False
        self._button_clicks = 0
        self._state_port = self.DeclareVectorInputPort("plant_state", plant.num_positions() + plant.num_velocities())
        self._diagnostics_port = self.DeclareAbstractInputPort(
            "diagnostics", controller.get_diagnostics_output_port().Allocate())
        self._results_port = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate())
        self.DeclarePeriodicPublishEvent(period_sec=publish_period, offset_sec=0.0, publish=self._publish)
        self.DeclareInitializationPublishEvent(self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    # Port accessors (Drake style).
    def get_plant_state_input_port(self):
        return self._state_port

    def get_diagnostics_input_port(self):
        return self._diagnostics_port

    def get_contact_results_input_port(self):
        return self._results_port

    def legend_text(self) -> list[str]:
        """The legend, one line per entry (colours, the arrow scale and the cones' mu)."""
        return legend_lines(self.newtons_per_meter, self.scale_bar_newtons, self._controller.mu,
                            self._controller.mu_safety)

    def static_html(self) -> str:
        """``meshcat.StaticHtml()`` with the legend (:meth:`legend_text`) drawn over the view."""
        return legend_html(self._meshcat.StaticHtml(), self.legend_text())

    # ----------------------------------------------------------------------------------------
    def _draw_once(self):
        """The static objects (SetObject is never animated; poses and lengths are)."""
        mc, s = self._meshcat, self.size
        head_len = 0.16 * s
        self._head_length = head_len
        for key, paths in self._arrow_paths.items():
            thin = 0.55 if key == "simulated" else 1.0
            shaft_r, head_r = 0.02 * s * thin, 0.055 * s * thin
            for path in paths:
                mc.SetObject(f"{path}/head", MeshcatCone(head_len, head_r, head_r), _rgba(key))
                # A unit cylinder from z = 0 to 1 in "shaft", scaled to the shaft's length and
                # shifted past the head: arrow frame A, +z from the tip toward the tail.
                mc.SetObject(f"{path}/offset/shaft/cylinder", Cylinder(shaft_r, 1.0), _rgba(key))
                mc.SetTransform(f"{path}/offset/shaft/cylinder", RigidTransform([0, 0, 0.5]))
                mc.SetTransform(f"{path}/offset", RigidTransform([0, 0, head_len]))
        mu = np.asarray(self._controller.mu, dtype=float)
        mu_design = mu / self._controller.mu_safety
        for family, values, color in (("design", mu_design, "design_cone"), ("true", mu, "true_cone")):
            group = f"{self._prefix}/object/friction cones {family} mu"
            for i, nm in enumerate(self._names):
                path = f"{group}/{nm} mu {values[i]:.3g}"
                mc.SetObject(path, friction_cone_shape(float(values[i]), self._cone_height), _rgba(color))
                mc.SetTransform(path, cone_pose(self._p_OC[i], self._R_OC[i]))
        # Scale bar: a round force drawn level, across the line of sight, below and right of the
        # object (its size in the path); frame: x along the bar, origin at its middle.
        bar = f"{self._prefix}/legend/scale bar {self.scale_bar_newtons:g} N"
        length = self.scale_bar_newtons / self.newtons_per_meter
        mc.SetObject(f"{bar}/shaft", Cylinder(0.012 * s, length), _rgba("scale_bar"))
        mc.SetTransform(f"{bar}/shaft", RigidTransform(RotationMatrix.MakeYRotation(math.pi / 2), [0, 0, 0]))
        for end in (-length / 2, length / 2):  # end ticks
            mc.SetObject(f"{bar}/tick {end:+.3f}", Cylinder(0.008 * s, 0.12 * s), _rgba("scale_bar"))
            mc.SetTransform(f"{bar}/tick {end:+.3f}", RigidTransform([end, 0, 0]))
        self._plant.SetPositions(self._context, self._controller.grasp_positions)
        p_WO = self._plant.EvalBodyPoseInWorld(self._context, self._controller.object_body).translation()
        self._bar_pose = scale_bar_pose(p_WO, self.view_point, s)
        self._bar_path = bar
        try:
            mc.AddButton(_BUTTON)
            self._button_clicks = mc.GetButtonClicks(_BUTTON)
        except RuntimeError:  # the name is taken by another control type: no button
            self._button_clicks = None
        self._apply_show(self._show)
        self._drawn = True

    def _apply_show(self, show: str):
        mc = self._meshcat
        for key, paths in self._arrow_paths.items():
            group = paths[0].rsplit("/", 1)[0]
            on = show == "both" or (show == "simulated") == (key == "simulated")
            mc.SetProperty(group, "visible", on)
        self._show = show

    def _set_arrow(self, path: str, p_W, f_W, t: float):
        mc = self._meshcat
        X_WA, length = arrow_pose(p_W, f_W, self.newtons_per_meter)
        visible = length > 1e-4 * self.size
        mc.SetProperty(path, "visible", bool(visible), t)
        if not visible:
            return
        mc.SetTransform(path, X_WA, t)
        head = min(1.0, length / self._head_length)
        mc.SetProperty(f"{path}/head", "scale", [head, head, head], t)
        mc.SetProperty(f"{path}/offset/shaft", "scale", [1.0, 1.0, max(length - self._head_length, 1e-6)], t)

    def _publish(self, context):
        if not self._drawn:
            self._draw_once()
        mc, t = self._meshcat, context.get_time()
        if self._button_clicks is not None:
            clicks = mc.GetButtonClicks(_BUTTON)
            if clicks != self._button_clicks:
                self._button_clicks = clicks
                self._apply_show(_SHOW[(_SHOW.index(self._show) + 1) % 3])
        state = np.asarray(self._state_port.Eval(context))
        if not np.all(np.isfinite(state)):
            return
        self._plant.SetPositionsAndVelocities(self._context, state)
        X_WO = self._plant.EvalBodyPoseInWorld(self._context, self._controller.object_body)
        mc.SetTransform(f"{self._prefix}/object", X_WO, t)
        R_WO = X_WO.rotation().matrix()
        p_WC = self._p_OC @ R_WO.T + X_WO.translation()
        R_WC = np.matmul(R_WO, self._R_OC)
        mc.SetTransform(self._bar_path, RigidTransform(X_WO.translation()) @ self._bar_pose, t)
        diag = self._diagnostics_port.Eval(context)
        x = np.asarray(diag.x, dtype=float)
        ok = x.size == 3 * self._n and np.all(np.isfinite(x))
        if ok:  # reading the parts costs three SVDs once per diagnostics (LazyParts)
            parts = {"active": np.asarray(diag.parts["AO"]) + np.asarray(diag.parts["AI"]),
                     "passive": np.asarray(diag.parts["PO"]) + np.asarray(diag.parts["PI"])}
            ok = all(v.shape == x.shape and np.all(np.isfinite(v)) for v in parts.values())
        for key in ("active", "passive"):
            for i, path in enumerate(self._arrow_paths[key]):
                f_W = R_WC[i] @ parts[key][3 * i:3 * i + 3] if ok else np.zeros(3)
                self._set_arrow(path, p_WC[i], f_W, t)
        f_sim, points = simulated_forces(self._results_port.Eval(context), p_WC, self._object_index, self._bodies)
        for i, path in enumerate(self._arrow_paths["simulated"]):
            shift = beside_offset(points[i], f_sim[i], self.view_point, self.size)
            self._set_arrow(path, points[i] + shift, f_sim[i], t)


def add_grasp_views(builder, scene, controller: WholeHandGraspController, meshcat: Meshcat, *,
                    newtons_per_meter: float | None = None, show: str = "both", publish_period: float = 1 / 64,
                    frame: bool = True, axes: bool = False, **visualizer_options):
    """Adds a MeshcatVisualizer (unless ``builder`` has one) and a :class:`GraspForceVisualizer`.

    Connects the plant's state and contact results and the controller's diagnostics to the
    force visualizer and, with ``frame``, points the camera at the object at the controller's
    grasp positions (:func:`frame_camera`). Call before ``builder.Build()``.

    Args:
        builder: the DiagramBuilder holding ``scene.plant`` and ``controller``.
        scene: a :class:`~drake_grasp.scene.GraspScene` (plant, scene_graph, object_body).
        controller: the :class:`WholeHandGraspController` in ``builder``.
        meshcat: the Meshcat to draw in.
        newtons_per_meter, show, publish_period: see :class:`GraspForceVisualizer`.
        frame: set the camera.
        axes: keep Meshcat's world axes (hidden by default: they run through the object at
            the built-in scenes' origin).
        **visualizer_options: further :class:`GraspForceVisualizer` keyword arguments.

    Returns:
        (MeshcatVisualizer, GraspForceVisualizer).
    """
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

    if not isinstance(meshcat, Meshcat):
        raise GraspInputError(f"meshcat must be a pydrake Meshcat (e.g. StartMeshcat()); got {type(meshcat).__name__}")
    if not isinstance(controller, WholeHandGraspController):
        raise GraspInputError(f"controller must be a WholeHandGraspController; got {type(controller).__name__}")
    plant = scene.plant
    size = object_size(plant, scene.object_body, scene_graph=scene.scene_graph)
    camera = None
    if frame:
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, controller.grasp_positions)
        camera, _ = frame_camera(meshcat, plant, ctx, scene.object_body, size=size)
    visualizer_options.setdefault("view_point", camera)
    views = GraspForceVisualizer(meshcat, plant, controller, newtons_per_meter=newtons_per_meter, show=show,
                                 publish_period=publish_period, size=size, **visualizer_options)
    visualizer = next((sys_ for sys_ in builder.GetSystems() if isinstance(sys_, MeshcatVisualizer)), None)
    if visualizer is None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=publish_period))
    builder.AddSystem(views)
    views.set_name("grasp_force_visualizer")
    builder.Connect(plant.get_state_output_port(), views.get_plant_state_input_port())
    builder.Connect(controller.get_diagnostics_output_port(), views.get_diagnostics_input_port())
    builder.Connect(plant.get_contact_results_output_port(), views.get_contact_results_input_port())
    if not axes:
        meshcat.SetProperty("/Axes", "visible", False)
    return visualizer, views


def wait_for_user(meshcat: Meshcat, *, prompt: bool = True, timeout_s: float | None = None, stdin=None,
                  out=None) -> str:
    """Keeps the process (and so the live Meshcat server) up until the user leaves.

    Prints the Meshcat URL, then waits for Enter (when ``prompt`` and stdin is a terminal),
    Ctrl-C or ``timeout_s``. Returns at once when stdin is not a terminal (or ``prompt`` is
    False) and no timeout is given, so a script under CI never hangs.

    Args:
        meshcat: the live Meshcat (only its ``web_url()`` is read).
        prompt: wait for Enter when stdin is a terminal.
        timeout_s: return after this long [s] in any case; None: no limit.
        stdin, out: streams to read Enter from and print to (default ``sys.stdin``/``sys.stdout``).

    Returns:
        Why it returned: "enter", "interrupt", "timeout" or "not_interactive".
    """
    if timeout_s is not None:
        try:
            ok = math.isfinite(float(timeout_s)) and float(timeout_s) >= 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise GraspInputError(f"timeout_s must be None or finite and >= 0 [s]; got {timeout_s!r}")
        timeout_s = float(timeout_s)
    stdin = sys.stdin if stdin is None else stdin
    out = sys.stdout if out is None else out
    try:
        interactive = prompt and stdin is not None and stdin.isatty()
    except (AttributeError, ValueError):
        interactive = False
    if not interactive and timeout_s is None:
        why = "no prompt asked" if not prompt else "stdin is not a terminal"
        print(f"Meshcat: {meshcat.web_url()} (not waiting: {why})", file=out, flush=True)
        return "not_interactive"
    until = "Enter or Ctrl-C" if interactive else "Ctrl-C"
    limit = "" if timeout_s is None else f" (or {timeout_s:g} s)"
    print(f"Meshcat: {meshcat.web_url()}; press {until} to quit{limit}.", file=out, flush=True)
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    try:
        while True:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                return "timeout"
            step = 0.2 if left is None else min(0.2, left)
            if interactive:
                ready, _, _ = select.select([stdin], [], [], step)
                if ready:
                    stdin.readline()
                    return "enter"
            else:
                time.sleep(step)
    except KeyboardInterrupt:
        return "interrupt"
