"""G and H from a MultibodyPlant: model loading, contact discovery, kinematic updates.

Frames and conventions follow :mod:`drake_grasp.grasp`: W is the world frame, O
the object body frame (its origin Bo is the point wrenches are taken about), B a
hand body frame, C a contact frame with columns ``(t1, t2, n)`` in W and ``n``
pointing INTO the object. ``x_i = (t1, t2, n)`` is the force the hand applies
on the object at contact i; ``G @ x`` is ``[torque; force]`` about Bo in W;
``tau = H @ x`` [N·m] in the plant's actuator order.

Contact points: ``p_WC`` is the witness point on the OBJECT surface. For the
Jacobian the hand-fixed point coincident with it is used (``p_BC``, in the hand
body's frame), so a contact found with a small gap or penetration still gives
the velocity of a point of the hand at the object's surface.

Contact frames are deterministic: ``t1`` is the projection of +z_W onto the
tangent plane (the "uphill" direction; ``e_u`` of the paper's sphere
coordinates), or of +x_W when ``|n · z_W| > 0.9``; ``t2 = n × t1``. For the
paper's example this gives exactly the frames of :func:`drake_grasp.example.paper_geometry`.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable, ModelInstanceIndex
from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_grasp.errors import ModelError
from drake_grasp.grasp import GraspModel, contact_frame_from_normal

__all__ = [
    "BUILTIN_MODELS",
    "Contact",
    "ContactKinematics",
    "DeclaredContact",
    "GraspScene",
    "configure_parser",
    "find_contacts",
    "grasp_from_plant",
    "make_grasp_scene",
    "models_dir",
    "package_xml_path",
]

MODELS_PACKAGE = "drake_grasp_models"
_APPROXIMATIONS = ("sap", "lagged", "similar", "tamsi")
_CONTACT_MODELS = ("point", "hydroelastic", "hydroelastic_with_fallback")

# Nominal joint angles of the three-finger hand [rad]; keep in sync with models/generate_hands.py.
_THREE_FINGER_Q0 = (0.25, 0.10, 0.10)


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
        q0_joints={f"finger{i}_joint{j + 1}": q for i in (1, 2, 3) for j, q in enumerate(_THREE_FINGER_Q0)},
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


def _add_model(parser: Parser, model: str | os.PathLike) -> list:
    text = os.fspath(model)
    try:
        if text.startswith("package://"):
            return list(parser.AddModels(url=text))
        path = Path(text).expanduser()
        if not path.is_file():
            raise ModelError(f"model file not found: {path}")
        return list(parser.AddModels(str(path)))
    except RuntimeError as exc:
        lines = [line for line in str(exc).strip().splitlines() if line.strip()]
        first = lines[0] if lines else type(exc).__name__
        raise ModelError(f"cannot parse model file {text}: {first}") from exc


def _bodies(plant: MultibodyPlant) -> list:
    """All bodies but the world, in body-index order."""
    world = int(plant.world_body().index())
    return [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies()) if i != world]


def _body_names(plant: MultibodyPlant) -> list[str]:
    return [b.name() for b in _bodies(plant)]


def _resolve_body(plant: MultibodyPlant, body, what: str = "object_body"):
    if body is None:
        raise ModelError(
            f"{what} is required: name the object's body; available bodies: {_body_names(plant)}"
        )
    if not isinstance(body, str):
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

    def build(self) -> Diagram:
        """Builds the diagram once (later calls return it); ``builder`` is spent afterwards."""
        if self.diagram is None:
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

    def grasp(self, context=None, **kwargs) -> GraspModel:
        """:func:`grasp_from_plant` at ``context`` (default: a fresh nominal context)."""
        if context is None:
            context = self.create_context()
        return grasp_from_plant(self.plant, context, self.object_body, **kwargs)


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

    Returns:
        A :class:`GraspScene`; call ``scene.create_context()`` for a diagram context at ``q0``.

    Raises:
        ModelError: unknown model name, missing or unparsable file, unknown object
            body, a model without actuators, or a malformed ``q0``.
    """
    builtin = BUILTIN_MODELS.get(str(model)) if isinstance(model, str) else None
    if builtin is None:
        text = os.fspath(model)
        if not text.startswith("package://") and Path(text).suffix.lower() not in (".urdf", ".sdf", ".xml"):
            raise ModelError(
                f"unknown model {text!r}: expected one of {sorted(BUILTIN_MODELS)} or the path of a "
                ".urdf/.sdf file"
            )
        if object_body is None:
            raise ModelError(f"object_body is required for the user model {text!r}: name the object's body")
    if contact_approximation not in _APPROXIMATIONS:
        raise ModelError(
            f"contact_approximation must be one of {_APPROXIMATIONS}; got {contact_approximation!r}"
        )
    if contact_model not in _CONTACT_MODELS:
        raise ModelError(f"contact_model must be one of {_CONTACT_MODELS}; got {contact_model!r}")
    builder = DiagramBuilder() if builder is None else builder
    config = MultibodyPlantConfig(
        time_step=float(time_step),
        discrete_contact_approximation=contact_approximation if time_step > 0 else "",
        contact_model=contact_model,
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    parser = configure_parser(Parser(plant))
    if builtin is not None:
        _add_model(parser, builtin.hand_url)
        _add_model(parser, builtin.object_url)
        object_body = builtin.object_body if object_body is None else object_body
        name = str(model)
    else:
        _add_model(parser, model)
        if object_model is not None:
            _add_model(parser, object_model)
        name = os.fspath(model)
    plant.Finalize()
    body = _resolve_body(plant, object_body)
    if plant.num_actuators() == 0:
        raise ModelError(
            f"model {name} has no actuators: declare a <transmission> (URDF) or <drake:actuator> "
            "(SDFormat) for every driven joint"
        )
    first_actuator = plant.get_joint_actuator(plant.GetJointActuatorIndices()[0])
    hand_instance = first_actuator.joint().model_instance()
    q_nominal = plant.GetDefaultPositions().copy()
    if builtin is not None:
        q_nominal = _apply_joint_positions(plant, q_nominal, builtin.q0_joints)
    if q0 is not None:
        if isinstance(q0, Mapping):
            q_nominal = _apply_joint_positions(plant, q_nominal, q0)
        else:
            q = np.asarray(q0, dtype=float).reshape(-1)
            if q.shape != (plant.num_positions(),) or not np.all(np.isfinite(q)):
                raise ModelError(
                    f"q0 must be a finite ({plant.num_positions()},) vector of plant positions or a "
                    f"mapping of joint names; got shape {np.shape(q0)}"
                )
            q_nominal = q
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
    )


def _apply_joint_positions(plant, q, joint_positions: Mapping[str, Any]) -> np.ndarray:
    q = np.array(q, dtype=float)
    for joint_name, value in joint_positions.items():
        if not plant.HasJointNamed(joint_name):
            names = [plant.get_joint(i).name() for i in plant.GetJointIndices()]
            raise ModelError(f"q0 names joint '{joint_name}', which is not in the plant; joints: {names}")
        joint = plant.GetJointByName(joint_name)
        values = np.atleast_1d(np.asarray(value, dtype=float))
        if values.shape != (joint.num_positions(),):
            raise ModelError(
                f"q0['{joint_name}'] must have {joint.num_positions()} value(s); got {values.tolist()}"
            )
        q[joint.position_start() : joint.position_start() + joint.num_positions()] = values
    return q


# --------------------------------------------------------------------------------------------
# Contacts


@dataclass(frozen=True)
class DeclaredContact:
    """A contact a user knows: a point and normal fixed on a hand body.

    Args:
        body: hand body name (or RigidBody).
        p_BC: (3,) contact point in the body frame B [m].
        n_B: (3,) normal INTO the object, in B (normalized on use).
        name: contact name; defaults to the body name.
    """

    body: Any
    p_BC: Any
    n_B: Any
    name: str | None = None


@dataclass(frozen=True)
class Contact:
    """One hand–object contact at the configuration it was found or declared in.

    Attributes:
        name: contact name (the hand body's name; ``name[k]`` when a body has several).
        body_name: hand body name.
        body_index: hand body index (int).
        p_WC: (3,) contact point on the object surface, in W [m].
        n_W: (3,) unit normal INTO the object, in W.
        R_WC: (3, 3) contact frame, columns (t1, t2, n) in W.
        p_BC: (3,) the hand-fixed point coincident with ``p_WC``, in the hand body frame B [m].
        n_B: (3,) the normal in B.
        p_OC: (3,) the object-fixed point coincident with ``p_WC``, in the object frame O [m].
        R_OC: (3, 3) the contact frame in O (``R_WO^T R_WC``).
        distance: signed distance of the geometry pair [m] (negative: penetration; 0 if declared).
        mu: friction coefficient combined from the two geometries' proximity properties
            (``2 μa μb / (μa + μb)``), or None if unknown.
        hand_geometry: GeometryId of the hand geometry, or None if declared.
        object_geometry: GeometryId of the object geometry, or None if declared.
    """

    name: str
    body_name: str
    body_index: int
    p_WC: np.ndarray
    n_W: np.ndarray
    R_WC: np.ndarray
    p_BC: np.ndarray
    n_B: np.ndarray
    p_OC: np.ndarray
    R_OC: np.ndarray
    distance: float = 0.0
    mu: float | None = None
    hand_geometry: Any = field(default=None, compare=False)
    object_geometry: Any = field(default=None, compare=False)


def _frame_hint(n_W: np.ndarray) -> np.ndarray:
    return np.array([1.0, 0.0, 0.0]) if abs(n_W[2]) > 0.9 else np.array([0.0, 0.0, 1.0])


def _plant_context(plant: MultibodyPlant, context):
    try:
        plant.ValidateContext(context)
        return context
    except RuntimeError:
        pass
    try:
        return plant.GetMyContextFromRoot(context)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(
            "context is neither a context of this plant nor the root context of a diagram that contains it"
        ) from exc


def _query_object(plant: MultibodyPlant, plant_context):
    port = plant.get_geometry_query_input_port()
    if not port.HasValue(plant_context):
        raise ModelError(
            "contact discovery needs the plant's geometry_query input port connected to a SceneGraph: "
            "pass a context of the whole diagram (e.g. GraspScene.create_context()), not a standalone "
            "plant context, or pass contacts= to skip discovery"
        )
    return port.Eval(plant_context)


def _hand_bodies(plant: MultibodyPlant, object_body) -> set[int]:
    """Bodies of every model instance that owns an actuated joint, minus the object."""
    instances = {
        plant.get_joint_actuator(i).joint().model_instance() for i in plant.GetJointActuatorIndices()
    }
    bodies = set()
    for instance in instances:
        bodies.update(int(b) for b in plant.GetBodyIndices(instance))
    bodies.discard(int(object_body.index()))
    bodies.discard(int(plant.world_body().index()))
    return bodies


def _friction(inspector, geometry_id) -> float | None:
    props = inspector.GetProximityProperties(geometry_id)
    if props is None or not props.HasProperty("material", "coulomb_friction"):
        return None
    return float(props.GetProperty("material", "coulomb_friction").dynamic_friction())


def _combine_mu(mu_a, mu_b) -> float | None:
    if mu_a is None or mu_b is None:
        return mu_a if mu_b is None else mu_b
    return 2.0 * mu_a * mu_b / (mu_a + mu_b)


def _make_contact(plant, plant_context, object_body, body, p_WC, n_W, name, distance, mu, ids) -> Contact:
    n_W = np.asarray(n_W, dtype=float) / np.linalg.norm(n_W)
    R_WC = contact_frame_from_normal(n_W, _frame_hint(n_W))
    X_WB = plant.EvalBodyPoseInWorld(plant_context, body)
    X_WO = plant.EvalBodyPoseInWorld(plant_context, object_body)
    R_WB = X_WB.rotation().matrix()
    R_WO = X_WO.rotation().matrix()
    p_WC = np.asarray(p_WC, dtype=float).reshape(3)
    return Contact(
        name=name,
        body_name=body.name(),
        body_index=int(body.index()),
        p_WC=p_WC,
        n_W=n_W,
        R_WC=R_WC,
        p_BC=X_WB.inverse().multiply(p_WC),
        n_B=R_WB.T @ n_W,
        p_OC=X_WO.inverse().multiply(p_WC),
        R_OC=R_WO.T @ R_WC,
        distance=float(distance),
        mu=mu,
        hand_geometry=ids[0],
        object_geometry=ids[1],
    )


def find_contacts(
    plant: MultibodyPlant, context, object_body, *, distance_tol: float = 1e-3
) -> list[Contact]:
    """Hand–object contacts from SceneGraph signed-distance queries.

    A contact is a pair (hand collision geometry, object collision geometry) with
    signed distance ``<= distance_tol`` (penetrations included). Hand geometries
    are those of the bodies of every model instance owning an actuator (the
    object excluded); hand–hand and object–environment pairs are ignored.

    Args:
        plant: a finalized MultibodyPlant connected to a SceneGraph.
        context: the whole diagram's context, or the plant's subcontext of it.
        object_body: the object body or its name.
        distance_tol: largest gap still counted as a contact [m].

    Returns:
        Contacts ordered palm first (bodies welded to the world), then by hand body
        index, then by geometry. ``p_WC`` is on the object surface; ``n_W`` points
        into the object.

    Raises:
        ModelError: unknown object body, or a context whose geometry port is not connected.
    """
    object_body = _resolve_body(plant, object_body)
    plant_context = _plant_context(plant, context)
    query = _query_object(plant, plant_context)
    inspector = query.inspector()
    object_ids = {gid: k for k, gid in enumerate(plant.GetCollisionGeometriesForBody(object_body))}
    hand_ids = {}
    for b in _hand_bodies(plant, object_body):
        for k, gid in enumerate(plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(b)))):
            hand_ids[gid] = (b, k)
    welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
    found = []
    for pair in query.ComputeSignedDistancePairwiseClosestPoints(max_distance=float(distance_tol)):
        if pair.id_A in object_ids and pair.id_B in hand_ids:
            obj_id, hand_id, p_GC, n_W = pair.id_A, pair.id_B, pair.p_ACa, pair.nhat_BA_W
        elif pair.id_B in object_ids and pair.id_A in hand_ids:
            obj_id, hand_id, p_GC, n_W = pair.id_B, pair.id_A, pair.p_BCb, -pair.nhat_BA_W
        else:
            continue
        if not np.all(np.isfinite(n_W)):
            raise ModelError(
                f"Drake gave no contact normal for {inspector.GetName(hand_id)} vs "
                f"{inspector.GetName(obj_id)} "
                "(unsupported shape pair at touching distance); use sphere pads or declare contacts="
            )
        p_WC = query.GetPoseInWorld(obj_id).multiply(p_GC)
        b, k = hand_ids[hand_id]
        key = (0 if b in welded else 1, b, k, object_ids[obj_id])
        found.append((key, b, p_WC, n_W, pair.distance, hand_id, obj_id))
    found.sort(key=lambda item: item[0])
    counts: dict[int, int] = {}
    for _, b, *_rest in found:
        counts[b] = counts.get(b, 0) + 1
    seen: dict[int, int] = {}
    mu_object = {gid: _friction(inspector, gid) for gid in object_ids}
    contacts = []
    for _, b, p_WC, n_W, distance, hand_id, obj_id in found:
        body = plant.get_body(BodyIndex(b))
        seen[b] = seen.get(b, 0) + 1
        name = body.name() if counts[b] == 1 else f"{body.name()}[{seen[b]}]"
        mu = _combine_mu(_friction(inspector, hand_id), mu_object[obj_id])
        contacts.append(
            _make_contact(
                plant, plant_context, object_body, body, p_WC, n_W, name, distance, mu, (hand_id, obj_id)
            )
        )
    return contacts


def _declared_to_contacts(plant, plant_context, object_body, contacts, inspector=None) -> list[Contact]:
    out = []
    for k, c in enumerate(contacts):
        if isinstance(c, Contact):
            body, p_BC, n_B, name, mu = plant.get_body(BodyIndex(c.body_index)), c.p_BC, c.n_B, c.name, c.mu
        elif isinstance(c, DeclaredContact):
            body = _resolve_body(plant, c.body, what=f"contacts[{k}].body")
            p_BC, n_B, name, mu = c.p_BC, c.n_B, c.name or body.name(), None
            if inspector is not None:
                mu_hand = [_friction(inspector, g) for g in plant.GetCollisionGeometriesForBody(body)]
                mu_obj = [_friction(inspector, g) for g in plant.GetCollisionGeometriesForBody(object_body)]
                mu = _combine_mu(
                    next((m for m in mu_hand if m is not None), None),
                    next((m for m in mu_obj if m is not None), None),
                )
        else:
            raise ModelError(f"contacts[{k}] must be a DeclaredContact or a Contact; got {type(c).__name__}")
        p_BC = np.asarray(p_BC, dtype=float).reshape(-1)
        n_B = np.asarray(n_B, dtype=float).reshape(-1)
        if (
            p_BC.shape != (3,)
            or n_B.shape != (3,)
            or not np.isfinite(np.linalg.norm(n_B))
            or np.linalg.norm(n_B) < 1e-12
        ):
            raise ModelError(
                f"contacts[{k}] needs p_BC (3,) and a nonzero finite n_B (3,); got {p_BC}, {n_B}"
            )
        if int(body.index()) == int(object_body.index()):
            raise ModelError(f"contacts[{k}] is on the object body '{body.name()}', not on the hand")
        X_WB = plant.EvalBodyPoseInWorld(plant_context, body)
        p_WC = X_WB.multiply(p_BC)
        n_W = X_WB.rotation().matrix() @ n_B
        out.append(
            _make_contact(plant, plant_context, object_body, body, p_WC, n_W, name, 0.0, mu, (None, None))
        )
    return out


def _object_velocity_indices(plant: MultibodyPlant, object_body, hand_instances) -> np.ndarray:
    indices = []
    if object_body.is_floating_base_body():
        start = object_body.floating_velocities_start_in_v()
        indices.extend(range(start, start + 6))
    instance = object_body.model_instance()
    if instance not in hand_instances:
        for j in plant.GetJointIndices(instance):
            joint = plant.get_joint(j)
            indices.extend(range(joint.velocity_start(), joint.velocity_start() + joint.num_velocities()))
    return np.array(sorted(set(indices)), dtype=int)


def grasp_from_plant(
    plant: MultibodyPlant,
    context,
    object_body,
    *,
    mu=None,
    contacts: Sequence[DeclaredContact | Contact] | None = None,
    distance_tol: float = 1e-3,
) -> GraspModel:
    """The :class:`GraspModel` (G, H, mu, torque limits) of the grasp at ``context``.

    ``G`` (6×3n) has blocks ``[p_BoC_W× R_WC; R_WC]``, about the object frame's origin,
    in W. ``H`` (nu×3n) has blocks ``(R_WC^T J_i B)^T`` with ``J_i`` (3×nv) the
    translational velocity Jacobian (w.r.t. v) of the hand-fixed point at contact i,
    in W, and ``B = plant.MakeActuationMatrix()`` (nv×nu); rows follow the plant's
    actuator order. Torque limits are ``±actuator.effort_limit()`` (inf if unset).

    Args:
        plant: finalized MultibodyPlant.
        context: the whole diagram's context (needed for discovery) or a plant context
            (enough with ``contacts=``).
        object_body: the object body or its name.
        mu: friction coefficient (scalar or one per contact); default from the
            proximity properties (``2 μa μb / (μa + μb)`` per pair, 1.0 where unknown).
        contacts: skip discovery and use these (DeclaredContact: hand-fixed points
            and normals; Contact: re-evaluated from its ``p_BC`` and ``n_B``).
        distance_tol: discovery tolerance [m] (see :func:`find_contacts`).

    Returns:
        GraspModel with ``contact_names`` and ``contacts`` (a tuple of :class:`Contact`).

    Raises:
        ModelError: unknown object body, no actuators, no contacts found, an
            unconnected geometry port, or an object that moves with the hand.
    """
    object_body = _resolve_body(plant, object_body)
    if plant.num_actuators() == 0:
        raise ModelError("the plant has no actuators, so H would be empty; declare transmissions/actuators")
    plant_context = _plant_context(plant, context)
    if contacts is None:
        found = find_contacts(plant, plant_context, object_body, distance_tol=distance_tol)
        if not found:
            raise ModelError(
                f"no hand contact within distance_tol={distance_tol} m of object body '{object_body.name()}'"
            )
    else:
        port = plant.get_geometry_query_input_port()
        inspector = port.Eval(plant_context).inspector() if port.HasValue(plant_context) else None
        found = _declared_to_contacts(plant, plant_context, object_body, contacts, inspector)
        if not found:
            raise ModelError("contacts= is empty; give at least one contact")
    n = len(found)
    B = plant.MakeActuationMatrix()
    world = plant.world_frame()
    hand_instances = {
        plant.get_joint_actuator(i).joint().model_instance() for i in plant.GetJointActuatorIndices()
    }
    object_dofs = _object_velocity_indices(plant, object_body, hand_instances)
    p_WO = plant.EvalBodyPoseInWorld(plant_context, object_body).translation()
    G = np.empty((6, 3 * n))
    H = np.empty((plant.num_actuators(), 3 * n))
    for i, c in enumerate(found):
        frame = plant.get_body(BodyIndex(c.body_index)).body_frame()
        J = plant.CalcJacobianTranslationalVelocity(
            plant_context, JacobianWrtVariable.kV, frame, c.p_BC, world, world
        )
        if object_dofs.size and np.any(J[:, object_dofs] != 0.0):
            raise ModelError(
                f"contact '{c.name}': hand body '{c.body_name}' moves with the object's velocities; the "
                "object must not be kinematically attached to the hand"
            )
        r = c.p_WC - p_WO
        G[:3, 3 * i : 3 * i + 3] = (
            np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]]) @ c.R_WC
        )
        G[3:, 3 * i : 3 * i + 3] = c.R_WC
        H[:, 3 * i : 3 * i + 3] = (c.R_WC.T @ J @ B).T
    if mu is None:
        mu = np.array([1.0 if c.mu is None else c.mu for c in found])
        mu = float(mu[0]) if np.all(mu == mu[0]) else mu
    limits = np.array([plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices()])
    return GraspModel(
        G,
        H,
        mu,
        tau_min=-limits,
        tau_max=limits,
        contact_names=[c.name for c in found],
        contacts=found,
    )


# --------------------------------------------------------------------------------------------
# Per-step kinematic update


# (3, 9): v @ _SKEW is the row-major ravel of the cross-product matrix [v]× (so [v]× w = v × w).
_SKEW = np.zeros((3, 9))
_SKEW[2, 1] = _SKEW[0, 5] = _SKEW[1, 6] = -1.0
_SKEW[1, 2] = _SKEW[2, 3] = _SKEW[0, 7] = 1.0


def _skew_into(S: np.ndarray, v: np.ndarray) -> None:
    """Writes the cross-product matrices of the rows of v (m, 3) into S (m, 3, 3)."""
    S.reshape(-1, 9)[:] = v @ _SKEW


class ContactKinematics:
    """Recomputes G and H from a plant context without scene-graph queries.

    Each contact is kept as a point and a contact frame fixed on the OBJECT
    (``p_OC``, ``R_OC``, taken when the contacts were found): per update,
    ``p_WC = X_WO p_OC`` and ``R_WC = R_WO R_OC``; H uses the velocity of the hand
    point coincident with ``p_WC`` on the contact's hand body. It equals
    rediscovery while the true contacts stay fixed on the object (e.g. the flat
    link faces of ``paper_hand`` on a translated sphere); when they slide on the
    object (sphere pads on a shifted cylinder) or roll (finger motion), the error is
    first order in that motion (lever arms off by at most the slide distance). Valid
    while contacts don't roll or slide far: rediscover with :func:`find_contacts`
    (and build a new ContactKinematics) when they do.

    The cost per update is, for each kinematic chain with contacts, one query of its contact
    points' positions in the chain's leaf frame and one translational Jacobian of them,
    expressed in the object frame O (so the contact-frame rotations ``R_OC`` are constants),
    plus three matrix products; palm (world-welded) contacts add nothing. A contact on a link A shares the
    Jacobian call of the outermost contact link L of the same chain (A on the path from the
    world to L): in a tree, the Jacobian column of a velocity v_j at a point is the same for
    every body outboard of that joint, so ``J_A(p) = J_L(p)`` with the columns of the joints
    that do not move A zeroed.

    Args:
        plant: the finalized MultibodyPlant the contacts belong to.
        object_body: the object body or its name.
        contacts: Contacts from :func:`find_contacts` / ``GraspModel.contacts``, in the order of x.
        mu: kept for :meth:`grasp`; default from the contacts (1.0 where unknown).
    """

    def __init__(self, plant: MultibodyPlant, object_body, contacts: Sequence[Contact], *, mu=None):
        self._plant = plant
        self._object_body = _resolve_body(plant, object_body)
        contacts = tuple(contacts)
        if not contacts or not all(isinstance(c, Contact) for c in contacts):
            raise ModelError("ContactKinematics needs a non-empty sequence of Contact (from find_contacts)")
        self.contacts = contacts
        self.contact_names = tuple(c.name for c in contacts)
        n = len(contacts)
        self._n = n
        self._p_OC = np.array([c.p_OC for c in contacts])  # (n, 3)
        self._R_OC = np.array([c.R_OC for c in contacts])  # (n, 3, 3)
        self._B = plant.MakeActuationMatrix()  # (nv, nu)
        self._BT = np.ascontiguousarray(self._B.T)
        self._nu = self._B.shape[1]
        welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
        moving = sorted({c.body_index for c in contacts if c.body_index not in welded})
        # The velocities that move each contact body (its path from the world), then the
        # chains: each body's Jacobian comes from the outermost contact body whose path contains its own.
        nv = plant.num_velocities()
        path = {b: np.zeros(nv, dtype=bool) for b in moving}
        for j in plant.GetJointIndices():
            joint = plant.get_joint(j)
            if joint.num_velocities() == 0:
                continue
            affected = {int(b) for b in plant.GetBodiesKinematicallyAffectedBy([j])}
            for b in moving:
                if b in affected:
                    path[b][joint.velocity_start() : joint.velocity_start() + joint.num_velocities()] = True
        leaves: list[int] = []
        leaf_of = {}
        for b in sorted(moving, key=lambda b: -int(path[b].sum())):
            leaf = next((L for L in leaves if np.all(path[L] | ~path[b])), None)  # path[b] within path[L]
            if leaf is None:
                leaves.append(b)
                leaf = b
            leaf_of[b] = leaf
        self._bodies = [plant.get_body(BodyIndex(b)) for b in leaves]
        self._frames = [b.body_frame() for b in self._bodies]
        self._moving = np.array([i for i, c in enumerate(contacts) if c.body_index not in welded], dtype=int)
        # Per chain: its leaf frame L, its contacts' p_OC (3, m_k) and its rows of the stacked
        # Jacobian (the moving contacts in chain order, 3 rows each).
        chain_of = {b: k for k, b in enumerate(leaves)}
        order = sorted(self._moving, key=lambda i: chain_of[leaf_of[contacts[i].body_index]])
        self._chains = []
        row = 0
        for k, frame in enumerate(self._frames):
            members = [i for i in order if chain_of[leaf_of[contacts[i].body_index]] == k]
            self._chains.append((frame, np.asfortranarray(self._p_OC[members].T), slice(row, row + 3 * len(members))))
            row += 3 * len(members)
        m = len(order)
        self._J = np.zeros((3 * m, nv))  # v_W of the hand points at the contacts, in O, stacked
        # 1 where velocity j moves the contact's own body (the path mask), 0 for the columns of
        # joints between it and the chain's leaf.
        self._mask = np.repeat(np.array([path[contacts[i].body_index] for i in order], dtype=float), 3, axis=0)
        # H^T = R (J ∘ mask) B with R (3n, 3m) the block-sparse map placing contact i's rows,
        # rotated into its contact frame (R_CO_i = R_OC_i^T), at rows 3i..3i+2: H = ((J ∘ mask) B)^T R^T.
        self._RT = np.zeros((3 * m, 3 * n))
        for r, i in enumerate(order):
            self._RT[3 * r : 3 * r + 3, 3 * i : 3 * i + 3] = self._R_OC[i]  # (R_OC_i^T)^T
        self._world = plant.world_frame()
        self._object_frame = self._object_body.body_frame()
        # G = diag(R_WO, R_WO) G_O with G_O the grasp map in O: blocks [p_OC]× R_OC and R_OC
        # (since [R p]× R R_OC = R [p]× R_OC), so G costs one matmul per update.
        G_O = np.zeros((2, 3, 3 * n))
        S = np.zeros((n, 3, 3))
        _skew_into(S, self._p_OC)
        G_O[0] = np.matmul(S, self._R_OC).transpose(1, 0, 2).reshape(3, 3 * n)
        G_O[1] = self._R_OC.transpose(1, 0, 2).reshape(3, 3 * n)
        self._G_O = G_O
        if mu is None:
            mu_all = np.array([1.0 if c.mu is None else c.mu for c in contacts])
            mu = float(mu_all[0]) if np.all(mu_all == mu_all[0]) else mu_all
        self.mu = mu
        limits = np.array(
            [plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices()]
        )
        self.tau_min, self.tau_max = -limits, limits

    @classmethod
    def from_grasp(cls, plant: MultibodyPlant, object_body, grasp: GraspModel) -> ContactKinematics:
        """From a GraspModel made by :func:`grasp_from_plant` (uses ``grasp.contacts`` and ``grasp.mu``)."""
        if grasp.contacts is None:
            raise ModelError("grasp.contacts is None: make the grasp with grasp_from_plant")
        return cls(plant, object_body, grasp.contacts, mu=grasp.mu)

    @property
    def num_contacts(self) -> int:
        return self._n

    @property
    def jacobian_bodies(self) -> tuple[str, ...]:
        """Names of the bodies whose spatial Jacobian each update evaluates (one per chain with contacts)."""
        return tuple(b.name() for b in self._bodies)

    @property
    def G_O(self) -> np.ndarray:
        """(6, 3n) the grasp map in the object frame O, constant: ``G = diag(R_WO, R_WO) G_O``
        (rows ``[torque; force]`` about Bo, columns the contact-frame forces)."""
        return self._G_O.reshape(6, 3 * self._n).copy()

    def update(self, plant_context) -> tuple[np.ndarray, np.ndarray]:
        """G (6×3n) and H (nu×3n) at ``plant_context`` (the plant's own context).

        Returns new arrays; the work buffers are reused between calls.
        """
        X_WO = self._plant.EvalBodyPoseInWorld(plant_context, self._object_body)
        return self.G_at(X_WO.rotation().matrix()), self._update_H(plant_context)

    def G_at(self, R_WO: np.ndarray) -> np.ndarray:
        """G (6, 3n) with the object at orientation ``R_WO`` (3, 3): ``diag(R_WO, R_WO) G_O``."""
        return np.matmul(R_WO, self._G_O).reshape(6, 3 * self._n)

    def _update_H(self, plant_context) -> np.ndarray:
        """H (nu, 3n) at ``plant_context`` (new array)."""
        if not self._moving.size:
            return np.zeros((self._nu, 3 * self._n))
        plant, J, frame_O = self._plant, self._J, self._object_frame
        for frame, p_OC, rows in self._chains:
            # The contact points in the leaf frame L, then the velocity in W of the points of L
            # there, expressed in O.
            p_LC = plant.CalcPointsPositions(plant_context, frame_O, p_OC, frame)
            J[rows] = plant.CalcJacobianTranslationalVelocity(
                plant_context, JacobianWrtVariable.kV, frame, p_LC, self._world, frame_O
            )
        np.multiply(J, self._mask, out=J)
        return np.matmul(self._BT @ J.T, self._RT)

    def grasp(self, plant_context) -> GraspModel:
        """A validated :class:`GraspModel` at ``plant_context`` (slower than :meth:`update`)."""
        G, H = self.update(plant_context)
        return GraspModel(G, H, self.mu, self.tau_min, self.tau_max, self.contact_names, self.contacts)
