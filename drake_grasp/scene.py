"""Scenes: the built-in models, the parser, and :func:`make_grasp_scene`.

A scene is a MultibodyPlant with its SceneGraph in a DiagramBuilder, holding a hand
and an object. Frames follow :mod:`drake_grasp.grasp`: W is the world frame and O
the object body frame (its origin Bo is the point wrenches are taken about).

The models ship as the package ``drake_grasp_models`` (``models/`` in a checkout,
installed beside ``drake_grasp`` by ``pip install .``); :func:`models_dir` finds it
in either place.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex
from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_grasp.errors import ModelError, check_choice
from drake_grasp.grasp import GraspModel, weight_wrench
from drake_grasp.hand_mount import weld_at_file_pose
from drake_grasp.model_checks import (  # apply_joint_positions: re-exported (it lived here)
    apply_joint_positions,
    check_loaded_plant,
    check_model_xml,
    check_not_a_hand_body,
    check_object_body,
    check_within_limits,
    is_mjcf,
    scene_builder,
)
from drake_grasp.parser_log import collect_parser_warnings, warn_parser_summary

__all__ = [
    "BUILTIN_MODELS",
    "GraspScene",
    "THREE_FINGER_Q0",
    "apply_joint_positions",
    "configure_parser",
    "make_grasp_scene",
    "models_dir",
    "object_weight_wrench",
    "plant_context_of",
    "package_xml_path",
    "resolve_body",
]

MODELS_PACKAGE = "drake_grasp_models"
_APPROXIMATIONS = ("sap", "lagged", "similar", "tamsi")
_CONTACT_MODELS = ("point", "hydroelastic", "hydroelastic_with_fallback")

# Nominal joint angles of the three-finger hand [rad], joints 1..3 of each finger: the one
# place they are written (models/generate_hands.py imports them to place the object).
THREE_FINGER_Q0 = (0.25, 0.10, 0.10)



@dataclass(frozen=True)
class _BuiltinModel:
    hand_url: str
    object_url: str
    object_body: str
    q0_joints: Mapping[str, float]
    description: str


BUILTIN_MODELS: Mapping[str, _BuiltinModel] = {
    "paper_hand": _BuiltinModel(
        hand_url=f"package://{MODELS_PACKAGE}/paper_hand.urdf",
        object_url=f"package://{MODELS_PACKAGE}/sphere_object.sdf",
        object_body="sphere",
        q0_joints={},
        description="the paper's 4-finger, 2-link hand and a 0.5 kg sphere (R = 0.05 m); nominal q = 0",
    ),
    "three_finger_hand": _BuiltinModel(
        hand_url=f"package://{MODELS_PACKAGE}/three_finger_hand.urdf",
        object_url=f"package://{MODELS_PACKAGE}/cylinder_object.sdf",
        object_body="cylinder",
        q0_joints={f"finger{i}_joint{j + 1}": q for i in (1, 2, 3) for j, q in enumerate(THREE_FINGER_Q0)},
        description="a 3-finger, 3-link hand and a 0.3 kg vertical cylinder on a palm pad",
    ),
}
"""Built-in scenes for :func:`make_grasp_scene`; the object origin is W's origin at nominal."""


# --------------------------------------------------------------------------------------------
# Model files


def _is_models_dir(path: Path) -> bool:
    xml = path / "package.xml"
    try:
        return xml.is_file() and f"<name>{MODELS_PACKAGE}</name>" in xml.read_text()
    except OSError:
        return False


def models_dir() -> Path:
    """The folder of the ``drake_grasp_models`` package (hands, objects, ``package.xml``).

    Looks first beside the source tree (``<repo>/models``), then for an installed
    ``drake_grasp_models`` package (a non-editable ``pip install .``).

    Raises:
        ModelError: if neither is found.
    """
    in_tree = Path(__file__).resolve().parent.parent / "models"
    if _is_models_dir(in_tree):
        return in_tree
    spec = importlib.util.find_spec(MODELS_PACKAGE)
    if spec is not None:
        for location in spec.submodule_search_locations or ():
            if _is_models_dir(Path(location)):
                return Path(location)
    raise ModelError(
        f"cannot find the {MODELS_PACKAGE} package: neither {in_tree} nor an installed "
        f"'{MODELS_PACKAGE}' package holds a package.xml naming it; reinstall drake_grasp"
    )


def package_xml_path() -> Path:
    """Path of ``package.xml`` of ``drake_grasp_models`` (for ``PackageMap.AddPackageXml``)."""
    return models_dir() / "package.xml"


def configure_parser(parser: Parser) -> Parser:
    """Makes ``package://drake_grasp_models/...`` resolve in ``parser``; returns it."""
    package_map = parser.package_map()
    if not package_map.Contains(MODELS_PACKAGE):
        package_map.AddPackageXml(str(package_xml_path()))
    return parser


def _add_model(parser: Parser, model: str | os.PathLike, masses: dict | None = None) -> list:
    """Adds a model file (or package:// URL) to ``parser``; ``masses`` collects its links' masses
    from the file (URDF/SDF) when given."""
    text = os.fspath(model)
    try:
        if text.startswith("package://"):  # resolved: the file's checks (and its mimic joints) apply as to a path
            try:
                text = parser.package_map().ResolveUrl(text)
            except RuntimeError:  # not a package known yet: $ROS_PACKAGE_PATH's (crawled only then)
                if not os.environ.get("ROS_PACKAGE_PATH"):
                    raise
                parser.package_map().PopulateFromRosPackagePath()
                text = parser.package_map().ResolveUrl(text)
        path = Path(text).expanduser()
        if path.is_dir():
            raise ModelError(f"model file {path} is a directory, not a file")
        if not path.is_file():
            raise ModelError(f"model file not found: {path}")
        found = check_model_xml(path, allow_massless_inertia=True)  # (prepare_model_file makes them massless)
        if masses is not None:
            masses.update(found)
        from drake_grasp.model_meshes import add_nearby_packages, prepare_model_file  # (trimesh: meshes only)

        add_nearby_packages(parser.package_map(), path)
        return list(parser.AddModels(str(prepare_model_file(path, parser.package_map()))))
    except ModelError:  # ours, already naming the problem (a ValueError too)
        raise
    except (RuntimeError, ValueError, SystemExit) as exc:  # Drake ends the process (SystemExit) on some models, e.g.
        # a joint whose lower limit is above its upper one: a failed DRAKE_DEMAND, not a parse error
        lines = [line for line in str(exc).strip().splitlines() if line.strip()]
        first = lines[0] if lines else type(exc).__name__
        raise ModelError(f"cannot parse model file {text}: {first}") from exc


def _bodies(plant: MultibodyPlant) -> list:
    """All bodies but the world, in body-index order."""
    world = int(plant.world_body().index())
    return [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies()) if i != world]


def _body_names(plant: MultibodyPlant) -> list[str]:
    return [b.name() for b in _bodies(plant)]


def resolve_body(plant: MultibodyPlant, body, what: str = "object_body"):
    """The body named ``body`` (or ``body`` itself, checked to be one of ``plant``'s); a ModelError
    naming ``what`` otherwise."""
    if body is None:
        raise ModelError(
            f"{what} is required: name the object's body; available bodies: {_body_names(plant)}"
        )
    if not isinstance(body, str):
        try:
            mine = plant.get_body(body.index()) is body  # pydrake hands out one wrapper per body
        except (AttributeError, TypeError, RuntimeError):
            mine = False
        if not mine:
            raise ModelError(f"{what} must be a body of this plant or its name; got {body!r}")
        return body
    matches = [b for b in _bodies(plant) if b.name() == body]
    if not matches:
        raise ModelError(
            f"{what} '{body}' is not a body of the plant; available bodies: {_body_names(plant)}"
        )
    if len(matches) > 1:
        instances = [plant.GetModelInstanceName(b.model_instance()) for b in matches]
        raise ModelError(
            f"{what} '{body}' is ambiguous (in model instances {instances}); pass the Body itself"
        )
    return matches[0]


# --------------------------------------------------------------------------------------------
# Scenes


@dataclass
class GraspScene:
    """A plant (with its scene graph) in a DiagramBuilder, holding a hand and an object.

    The diagram is not built until :meth:`build` (or :meth:`create_context`), so a
    caller can add systems (a controller, a visualizer) to ``builder`` first.

    Attributes:
        builder: the DiagramBuilder holding ``plant`` and ``scene_graph``.
        plant: the finalized MultibodyPlant (gravity -z, 9.81 m/s²).
        scene_graph: its SceneGraph.
        object_body: the object's RigidBody; its frame O is where wrenches are taken about.
        hand_model_instance: model instance of the hand (owner of the first actuator).
        object_model_instance: model instance of the object body.
        q0: (nq,) nominal plant positions (also the plant's default positions).
        mass: object mass [kg].
        model: the model name or file it was made from.
        diagram: the built Diagram, or None before :meth:`build`.
        couplings: the joint couplings in force (a user URDF's ``<mimic>`` joints, which Drake's
            parser makes coupler constraints in a SAP plant): :meth:`grasp` then gives the coupled H.
        parser_warnings: Drake's parser warnings of the load, every line (one ParserWarning summed them up).
    """

    builder: DiagramBuilder
    plant: MultibodyPlant
    scene_graph: SceneGraph
    object_body: Any
    hand_model_instance: ModelInstanceIndex
    object_model_instance: ModelInstanceIndex
    q0: np.ndarray
    mass: float
    model: str
    diagram: Diagram | None = None
    couplings: tuple = ()
    parser_warnings: tuple = ()

    def build(self) -> Diagram:
        """Builds the diagram once (later calls return it); ``builder`` is spent afterwards."""
        if self.diagram is None:
            if self.builder.already_built():  # (Drake's own error names neither the scene nor the way on)
                raise ModelError("scene.builder was built outside the scene (scene.builder.Build()): build with "
                                 "scene.build(), which keeps the diagram for create_context(), grasp() and "
                                 "object_weight(), or set scene.diagram to the diagram Build() returned")
            self.diagram = self.builder.Build()
        return self.diagram

    def create_context(self):
        """A context of the whole diagram with the plant at ``q0`` and zero velocity."""
        context = self.build().CreateDefaultContext()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.plant.SetPositions(plant_context, self.q0)
        return context

    def plant_context(self, context):
        """The plant's (mutable) subcontext of a diagram context from :meth:`create_context`."""
        return self.plant.GetMyMutableContextFromRoot(context)

    def object_weight(self, context=None) -> np.ndarray:
        """The object's weight ``[torque; force]`` about Bo in W (6,) at ``context`` (a context
        from :meth:`create_context`; default: the nominal one)."""
        context = self.create_context() if context is None else context
        return object_weight_wrench(self.plant, self.plant_context(context), self.object_body)

    def grasp(self, context=None, *, coupled: bool | None = None, **kwargs) -> GraspModel:
        """:func:`grasp_from_plant` at ``context`` (default: a fresh nominal context).

        ``coupled`` (default: whether the scene has ``couplings``): H of the actuated generalized
        forces under the couplings (:func:`~drake_grasp.couplings.coupled_grasp`), as the controller
        uses; False: each joint's own row (a coupled distal joint then counts as welded).
        Contacts: the pairs within ``distance_tol`` (default 2 µm, the controller's drop distance: the
        same set); the pairs within 1 mm left out, and any over 1 mm deep, are warned of."""
        from drake_grasp.contacts import scene_grasp  # contacts builds on scenes

        return scene_grasp(self, self.create_context() if context is None else context, coupled, kwargs)


def plant_context_of(plant: MultibodyPlant, context):
    """The plant's context from ``context``: a context of ``plant`` itself, or the root context of a
    diagram that contains it.

    Raises:
        ModelError: it is neither.
    """
    try:
        plant.ValidateContext(context)
        return context
    except (RuntimeError, TypeError):  # (TypeError: not a Context at all, e.g. None)
        pass
    try:
        return plant.GetMyContextFromRoot(context)
    except (RuntimeError, ValueError, TypeError) as exc:
        raise ModelError(
            "context is neither a context of this plant nor the root context of a diagram that contains it"
        ) from exc


def object_weight_wrench(plant: MultibodyPlant, plant_context, object_body) -> np.ndarray:
    """The object's weight as ``[torque; force]`` about its origin Bo, in W (6,) [N·m; N].

    Uses the plant's gravity field and the body's mass and centre of mass at ``plant_context``
    (a context of ``plant``).
    """
    object_body = resolve_body(plant, object_body)
    plant_context = plant_context_of(plant, plant_context)  # (a root context too, as grasp_from_plant)
    f_W = object_body.get_mass(plant_context) * plant.gravity_field().gravity_vector()
    p_BoBcm_B = object_body.CalcCenterOfMassInBodyFrame(plant_context)
    R_WO = plant.EvalBodyPoseInWorld(plant_context, object_body).rotation().matrix()
    return weight_wrench(R_WO, p_BoBcm_B, f_W)


def make_grasp_scene(
    model: str | os.PathLike = "paper_hand",
    *,
    time_step: float = 1e-3,
    contact_approximation: str = "sap",
    contact_model: str = "point",
    object_body: str | None = None,
    object_model: str | os.PathLike | None = None,
    q0=None,
    builder: DiagramBuilder | None = None,
    **hand_options,
) -> GraspScene:
    """Adds a plant with a hand and an object to a DiagramBuilder (not built).

    Args:
        model: ``"paper_hand"``, ``"three_finger_hand"`` (see :data:`BUILTIN_MODELS`),
            or the path (or ``package://`` URL) of a URDF/SDFormat file with the hand
            and possibly the object.
        time_step: plant time step [s]; 0 makes a continuous plant.
        contact_approximation: discrete contact approximation ("sap", "lagged",
            "similar", "tamsi"); ignored when ``time_step == 0``.
        contact_model: "point", "hydroelastic" or "hydroelastic_with_fallback".
        object_body: name of the object's body; required for a user model,
            defaults to the built-in object.
        object_model: optional extra file holding the object (for a user model).
        q0: nominal positions, either (nq,) plant positions or a mapping
            ``{joint name: position}`` applied on top of the defaults. Built-in
            scenes default to their nominal grasp (object origin at W's origin).
        builder: a DiagramBuilder to add to; a new one if None.
        **hand_options: for a third-party hand (``"shadow_hand"``, ``"adroit_hand"`` or
            any call with these options), passed to :func:`drake_grasp.hands.make_hand_scene`
            (``object="sphere" | "cylinder" | "box" | file``, ``fix_wrist``, ``couplings``, ...).

    Returns:
        A :class:`GraspScene`; call ``scene.create_context()`` for a diagram context at ``q0``.

    Raises:
        ModelError: unknown model name, missing or unparsable file, unknown object
            body, a model without actuators, or a malformed ``q0``.
    """
    # checked here: Drake ends the process (SystemExit) on a negative or NaN time step
    if isinstance(time_step, (bool, np.bool_, str, bytes)):  # float(True) would be a 1 s step
        raise ModelError(f"time_step must be a number [s]; got {time_step!r}")
    try:
        time_step = float(time_step)
    except (TypeError, ValueError):
        raise ModelError(f"time_step must be a number [s]; got {time_step!r}") from None
    if not (np.isfinite(time_step) and (time_step == 0 or time_step >= 1e-6)):  # (1e-300: a simulation that hangs)
        raise ModelError(f"time_step must be 0 (a continuous plant) or finite and >= 1e-06 [s]; got {time_step!r}")
    if not isinstance(model, (str, os.PathLike)):
        raise ModelError(f"model must be a model name ({', '.join(BUILTIN_MODELS)}, shadow_hand, ...) or a "
                         f"model file path; got {model!r}")
    builtin = BUILTIN_MODELS.get(str(model)) if isinstance(model, str) else None
    if builtin is not None and hand_options:
        raise ModelError(f"options {sorted(hand_options)} apply to third-party hands only, not {model!r}")
    if builtin is None and (hand_options or (isinstance(model, str) and not Path(model).suffix)):
        from drake_grasp import hands  # third-party hands build on scenes

        if hand_options or model in hands.HAND_MODELS:
            if object_model is not None:
                raise ModelError("object_model does not apply to a third-party hand: use object=")
            if object_body is not None:
                hand_options["object_body"] = object_body
            if q0 is not None:
                hand_options["q0"] = q0
            return hands.make_hand_scene(model, time_step=time_step, contact_approximation=contact_approximation,
                                         contact_model=contact_model, builder=builder, **hand_options)
    if builtin is None:
        text = os.fspath(model)
        if not text.startswith("package://") and Path(text).expanduser().is_dir():
            raise ModelError(f"model file {text} is a directory, not a file")
        if not text.startswith("package://") and Path(text).suffix.lower() not in (".urdf", ".sdf", ".xml", ".mjcf"):
            from drake_grasp.hands import HAND_MODELS

            raise ModelError(f"unknown model {text!r}: expected one of {[*sorted(BUILTIN_MODELS), *HAND_MODELS]} "
                             "or the path of a .urdf/.sdf file")
        if not text.startswith("package://") and not Path(text).expanduser().is_file():  # (before object_body)
            raise ModelError(f"model file not found: {Path(text).expanduser()}")
        if not text.startswith("package://") and is_mjcf(Path(text).expanduser()):
            raise ModelError(f"{text} is a MuJoCo (MJCF) model: load it as a hand, make_grasp_scene(path, "
                             "palm_body=..., object=...) (simulate: scene_options={'palm_body': ...}; drake-grasp: "
                             "--palm-body BODY), which applies its tendons and equalities, servos and torque limits "
                             "and collision filters (Drake's parser alone drops them)")
        if object_body is None:
            raise ModelError(f"object_body is required for the user model {text!r}: name the object's body")
    check_choice("contact_approximation", contact_approximation, _APPROXIMATIONS, error=ModelError)
    check_choice("contact_model", contact_model, _CONTACT_MODELS, error=ModelError)
    if builtin is not None and object_model is not None:
        raise ModelError(f"object_model applies to a user model file, not the built-in {model!r} (it brings "
                         "its own object)")
    if object_model is not None and not os.fspath(object_model).startswith("package://") \
            and not Path(os.fspath(object_model)).expanduser().is_file():
        raise ModelError(f"object_model file not found: {object_model}")
    builder = scene_builder(builder)
    config = MultibodyPlantConfig(
        time_step=float(time_step),
        discrete_contact_approximation=contact_approximation if time_step > 0 else "",
        contact_model=contact_model,
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    parser = configure_parser(Parser(plant))
    masses: dict = {}
    couplings: tuple = ()
    parser_lines = []  # Drake's parser warnings, one ParserWarning per file summing them up
    added = []
    for file in (builtin.hand_url, builtin.object_url) if builtin is not None else (model, object_model):
        with collect_parser_warnings() as found:
            added.append(_add_model(parser, file, masses) if file is not None else [])
        warn_parser_summary(found, Path(os.fspath(file or "")).name, key=file)
        parser_lines += found
    name = str(model) if builtin is not None else os.fspath(model)
    if builtin is not None:
        object_body = builtin.object_body if object_body is None else object_body
    else:  # a hand with no joint to the world would fall: welded where the file puts it
        weld_at_file_pose(plant, added[0], object_body, Path(name).name)
    if builtin is None and Path(name).suffix.lower() == ".urdf":
        from drake_grasp.mjcf_semantics import urdf_mimics

        couplings = urdf_mimics(Path(parser.package_map().ResolveUrl(name) if name.startswith("package:") else
                                     name).expanduser())
    plant.Finalize()
    check_loaded_plant(plant, scene_graph, contact_model, None if builtin is not None else name)
    body = resolve_body(plant, object_body)
    check_object_body(plant, body, masses.get(body.name()))
    if plant.num_actuators() == 0:
        raise ModelError(f"model {name} has no actuators: declare a <transmission> (URDF, with a nonzero effort limit)"
                         " or a nonzero <effort> in the joint's <axis><limit> (SDFormat) for every driven joint")
    check_not_a_hand_body(plant, body)  # (a free hand root named as the object: refused here, not at grasp())
    hand_instance = plant.get_joint_actuator(plant.GetJointActuatorIndices()[0]).joint().model_instance()
    q_nominal = plant.GetDefaultPositions().copy()
    if builtin is not None:
        q_nominal = apply_joint_positions(plant, q_nominal, builtin.q0_joints)
    if q0 is not None:
        if isinstance(q0, Mapping):
            q_nominal = apply_joint_positions(plant, q_nominal, q0)
        else:
            try:
                q = np.asarray(q0, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                q = np.zeros(0)
            if isinstance(q0, str) or q.shape != (plant.num_positions(),) or not np.all(np.isfinite(q)):
                raise ModelError(
                    f"q0 must be a finite ({plant.num_positions()},) vector of plant positions or a "
                    f"mapping of joint names; got shape {np.shape(q0)}"
                )
            q_nominal = q
        check_within_limits(plant, q_nominal)
    if couplings and (q0 is None or isinstance(q0, Mapping)):  # each mimic joint q0 does not name where its
        from drake_grasp.couplings import satisfy_couplings  # coupling puts it (Drake's defaults need not be)

        named = set(q0) if isinstance(q0, Mapping) else set()
        q_nominal = satisfy_couplings(plant, q_nominal, [c for c in couplings if c.joint0 not in named])
    plant.SetDefaultPositions(q_nominal)
    return GraspScene(
        builder=builder,
        plant=plant,
        scene_graph=scene_graph,
        object_body=body,
        hand_model_instance=hand_instance,
        object_model_instance=body.model_instance(),
        q0=q_nominal,
        mass=float(body.default_mass()),
        model=name,
        couplings=tuple(couplings),
        parser_warnings=tuple(parser_lines),
    )
