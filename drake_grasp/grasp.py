"""The grasp as matrices: :class:`GraspModel` and the contact-frame helpers.

Conventions (used everywhere in drake_grasp):

* Contact force of contact ``i``: ``x_i = (t1, t2, n)`` [N], the force the hand
  applies ON the object, expressed in the contact frame ``C_i`` whose third axis
  ``n`` is the unit normal pointing INTO the object. A pushing force has
  ``x_i[2] > 0``. ``x`` stacks the contacts in a fixed order (``contact_names``);
  the paper's example puts the palm first.
* Wrenches are 6-vectors in Drake's ``SpatialForce`` order ``[torque; force]``
  [N·m; N], expressed in the world frame W, taken about the object frame's
  origin Bo.
* Equilibrium: ``G @ x + w_ext = 0`` with ``w_ext`` the external wrench on the
  object (its weight included).
* Joint torques: ``tau = H @ x`` [N·m], rows in the plant's actuator order;
  palm contacts give zero columns of ``H``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drake_grasp.errors import GraspInputError

__all__ = [
    "GraspModel",
    "cone_residual",
    "contact_frame_from_normal",
    "contact_grasp_block",
    "float_array",
    "friction_cone_ratio",
    "nonnegative_vector",
    "number_or_nan",
    "real_array",
    "real_number",
    "skew",
    "weight_wrench",
    "weight_wrench_map",
]

# The widest friction cone a grasp may have (mu); Clarabel and SCS fail on 1e12 (DualInfeasible).
MU_MAX = 1e6


def real_array(name: str, value) -> None:
    """Strings, booleans and complex numbers are not the real numbers the analysis takes (numpy would
    convert "1.0" and True, and drop an imaginary part with only a warning)."""
    try:
        kind = np.asarray(value).dtype.kind if not isinstance(value, (str, bytes)) else "U"
    except ValueError:  # ragged nested lists: numpy's "inhomogeneous shape"
        raise GraspInputError(f"{name} must be a rectangular array of numbers; got {value!r}") from None
    if kind in "USbc" or (kind == "O" and any(isinstance(v, (str, bytes, bool, complex))
                                               for v in np.asarray(value, dtype=object).ravel())):
        raise GraspInputError(f"{name} must hold real numbers; got {value!r}")


def number_or_nan(value) -> float:
    """:func:`real_number`'s float, or NaN for what it refuses: for checks that then test the range
    and raise their own error (a ModelError naming the argument, say)."""
    try:
        return real_number("value", value)
    except GraspInputError:
        return math.nan


def float_array(name: str, value) -> np.ndarray:
    """``value`` as a float array, or a GraspInputError naming ``name`` (strings, booleans and complex
    values refused; never numpy's conversion error). Shape and finiteness are the caller's to check."""
    real_array(name, value)
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GraspInputError(f"{name} must be numeric; got {value!r}") from None


def real_number(name: str, value, unit: str = "") -> float:
    """``value`` as a float, or a GraspInputError naming ``name`` for a non-number: booleans
    (``float(True)`` is 1.0), strings (``float("2")`` is 2.0), complex numbers and arrays are refused."""
    if isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)) or np.ndim(value) != 0:
        raise GraspInputError(f"{name} must be a number{unit}; got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be a number{unit}; got {value!r}") from exc


def _finite_matrix(name: str, value, shape_hint: str) -> np.ndarray:
    real_array(name, value)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be a numeric {shape_hint} array; got {value!r}") from exc
    if array.ndim != 2:
        raise GraspInputError(f"{name} must be a 2-D {shape_hint} array; got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise GraspInputError(f"{name} has non-finite entries (NaN or inf); shape {array.shape}")
    return array


def _finite_vector(name: str, value, size: int) -> np.ndarray:
    real_array(name, value)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be numeric; got {value!r}") from exc
    if array.ndim == 0:
        array = np.full(size, float(array))
    array = array.reshape(-1) if array.ndim == 2 and 1 in array.shape else array
    if array.shape != (size,):
        raise GraspInputError(f"{name} must have shape ({size},); got shape {np.shape(value)}")
    if np.any(np.isnan(array)):
        raise GraspInputError(f"{name} has NaN entries")
    return array


def nonnegative_vector(name: str, value, size: int, *, allow_zero: bool = True) -> np.ndarray:
    """``value`` as a finite (size,) array >= 0 (> 0 without ``allow_zero``); a scalar is broadcast.

    Raises:
        GraspInputError: naming ``name``, for a non-numeric, wrongly shaped, non-finite or negative value.
    """
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be numeric; got {value!r}") from exc
    if v.ndim == 0:
        v = np.full(size, float(v))
    v = v.reshape(-1)
    if v.shape != (size,):
        raise GraspInputError(f"{name} must be a scalar or have shape ({size},); got shape {np.shape(value)}")
    if not np.all(np.isfinite(v)) or np.any(v < 0) or (not allow_zero and np.any(v == 0)):
        bound = ">= 0" if allow_zero else "> 0"
        raise GraspInputError(f"{name} must be finite and {bound}; got {v.tolist()}")
    return v


def _shaped(name: str, value, shape: tuple, what: str, finite: bool = False) -> np.ndarray:
    """``value`` as a float array of ``shape`` (-1: any length; a (3,)/(3, 3) also taken flat), or a
    GraspInputError naming it (never numpy's reshape or matmul message); ``finite``: NaN/inf refused."""
    array = _shaped_any(name, value, shape, what)
    if finite and not np.all(np.isfinite(array)):
        raise GraspInputError(f"{name} must be finite; got {array.tolist()}")
    return array


def _shaped_any(name: str, value, shape: tuple, what: str) -> np.ndarray:
    real_array(name, value)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GraspInputError(f"{name} must be {what}; got {value!r}") from None
    if -1 in shape:  # (as reshape(shape) did: a (n, 3) or stacked rows are taken too)
        if array.ndim == 0 or (shape == (-1, 3) and array.size % 3):
            raise GraspInputError(f"{name} must be {what}; got shape {array.shape}")
        return array.reshape(shape)
    if array.size != int(np.prod(shape)) or array.ndim > len(shape):
        raise GraspInputError(f"{name} must be {what}; got shape {array.shape}")
    return array.reshape(shape)


def skew(v) -> np.ndarray:
    """The cross-product matrix ``[v]×`` (so ``skew(v) @ w == np.cross(v, w)``).

    Args:
        v: (3,) or (m, 3).

    Returns:
        (3, 3), or (m, 3, 3) for stacked rows.
    """
    real_array("v", v)
    try:
        v = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise GraspInputError(f"v must be numbers of shape (3,) or (m, 3); got {v!r}") from None
    if v.shape[-1:] != (3,):
        raise GraspInputError(f"v must have shape (3,) or (m, 3); got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise GraspInputError("v must be finite (NaN or inf given)")
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return S


def weight_wrench(R_WO, p_BoBcm_B, f_W) -> np.ndarray:
    """A body's weight as ``[torque; force]`` about its origin Bo, in W (6,).

    Args:
        R_WO: (3, 3) the body's orientation in W.
        p_BoBcm_B: (3,) its centre of mass from Bo, in its own frame [m].
        f_W: (3,) its weight ``m g`` in W [N] (pointing down for ``g`` down).
    """
    f = _shaped("f_W", f_W, (3,), "a (3,) force [N]", finite=True)
    R = _shaped("R_WO", R_WO, (3, 3), "a (3, 3) rotation", finite=True)
    r = R @ _shaped("p_BoBcm_B", p_BoBcm_B, (3,), "a (3,) point [m]", finite=True)
    return np.concatenate([np.cross(r, f), f])


def weight_wrench_map(p_BoBcm_B, f_W) -> tuple[np.ndarray, np.ndarray]:
    """``(A, c)`` with ``weight_wrench(R, p, f) == A @ R.ravel() + c`` for every rotation R.

    The torque ``(R p) × f = -[f]× R p`` is linear in R (row-major ravel), so a
    controller evaluates the weight at a new orientation with one (6, 9) product.
    """
    f = _shaped("f_W", f_W, (3,), "a (3,) force [N]", finite=True)
    A = np.zeros((6, 9))
    A[:3] = -skew(f) @ np.kron(np.eye(3), _shaped("p_BoBcm_B", p_BoBcm_B, (3,), "a (3,) point [m]", finite=True)[None])
    return A, np.concatenate([np.zeros(3), f])


def cone_residual(x, mu) -> np.ndarray:
    """``mu_i n_i - |f_t,i|`` per contact [N] for stacked forces ``x`` (3n,); >= 0 inside the cones.

    Args:
        x: (3n,) contact forces ``(t1, t2, n)`` per contact [N].
        mu: scalar or (n,) friction coefficients of the cones.
    """
    x = _shaped("x", x, (-1, 3), "a (3n,) stack of contact forces [N]")
    mu = _shaped("mu", mu, (-1,), f"a scalar or ({x.shape[0]},)") if np.ndim(mu) else _shaped("mu", mu, (), "a number")
    if mu.ndim and mu.size == 1:  # a (1,) mu broadcasts, as it always did
        mu = mu.reshape(())
    if mu.ndim and mu.shape != (x.shape[0],):
        raise GraspInputError(f"mu must be a scalar or ({x.shape[0]},) (one per contact); got shape {mu.shape}")
    if not np.all(np.isfinite(mu)) or np.any(mu <= 0):
        raise GraspInputError(f"mu must be finite and > 0; got {mu.tolist()}")
    return mu * x[:, 2] - np.hypot(x[:, 0], x[:, 1])


def contact_frame_from_normal(n_W, t1_hint_W=None) -> np.ndarray:
    """Returns ``R_WC`` (3×3) whose columns are ``(t1, t2, n)`` expressed in W.

    Args:
        n_W: (3,) normal pointing INTO the object; normalized here.
        t1_hint_W: optional (3,) direction projected onto the tangent plane to
            give ``t1``. The default picks a world axis least aligned with ``n``,
            so the frame is deterministic.
    """
    n = _shaped("n_W", n_W, (3,), "a (3,) normal")
    norm = np.linalg.norm(n)
    if not np.isfinite(norm) or norm < 1e-12:
        raise GraspInputError(f"n_W must be a finite nonzero 3-vector; got {n_W!r}")
    n = n / norm
    if t1_hint_W is None:
        t1_hint_W = np.eye(3)[int(np.argmin(np.abs(n)))]
    t1 = _shaped("t1_hint_W", t1_hint_W, (3,), "a (3,) direction", finite=True)
    t1 = t1 / max(float(np.abs(t1).max()), 1e-300)  # scaled first: a hint of 1e300 overflowed to a zero frame
    t1 = t1 - n * (n @ t1)
    if np.linalg.norm(t1) < 1e-9:
        raise GraspInputError("t1_hint_W is parallel to the normal n_W")
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    return np.column_stack([t1, t2, n])


def contact_grasp_block(p_BoC_W, R_WC) -> np.ndarray:
    """The 6×3 block ``G_i`` mapping ``x_i`` (in C) to the wrench on the object.

    Args:
        p_BoC_W: (3,) contact point relative to the object origin Bo, in W [m].
        R_WC: (3, 3) contact frame orientation (columns t1, t2, n in W).

    Returns:
        ``[[p× R_WC], [R_WC]]``: rows ``[torque; force]`` about Bo, in W.
    """
    R = _shaped("R_WC", R_WC, (3, 3), "a (3, 3) contact frame", finite=True)
    return np.vstack([skew(_shaped("p_BoC_W", p_BoC_W, (3,), "a (3,) point [m]", finite=True)) @ R, R])


def friction_cone_ratio(x, n_contacts: int | None = None, floor: float = 0.0) -> np.ndarray:
    """``|f_t| / f_n`` per contact for stacked contact forces ``x`` (3n,).

    Returns ``inf`` where ``f_n <= 0`` and the tangential part is nonzero
    (a pulling or purely tangential force lies outside every cone). A contact whose
    force has norm ``<= floor`` [N] carries none: ratio 0 (a solver's ~1e-11 N of noise
    at an unloaded contact is not a pulling force).
    """
    x = _shaped("x", x, (-1, 3), "a (3n,) stack of contact forces [N]")
    floor = real_number("floor", floor, " [N]")
    if not (math.isfinite(floor) and floor >= 0):
        raise GraspInputError(f"floor must be finite and >= 0 [N]; got {floor!r}")
    if n_contacts is not None and x.shape[0] != n_contacts:
        raise GraspInputError(f"x must have {3 * n_contacts} entries; got {x.size}")
    ft = np.linalg.norm(x[:, :2], axis=1)
    fn = x[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(fn > 0, ft / np.where(fn > 0, fn, 1.0), np.where(ft > 0, np.inf, 0.0))
    if floor > 0:
        ratio[np.hypot(ft, fn) <= floor] = 0.0
    return ratio


@dataclass(frozen=True, eq=False)
class GraspModel:
    """A grasp at one configuration, as matrices (knows nothing of plants).

    Args:
        G: (6, 3n) grasp map; ``G @ x`` is the wrench ``[torque; force]`` the
            contact forces apply on the object, about its origin, in W.
        H: (q, 3n) contact-force-to-joint-torque map, ``tau = H @ x`` [N·m],
            rows in actuator order. Zero columns for palm contacts.
        mu: Coulomb friction coefficient, a positive scalar or one per contact.
        tau_min, tau_max: (q,) joint-torque limits [N·m], or ``None`` for
            unlimited; ``-inf``/``inf`` entries are allowed.
        contact_names: n names in the order of ``x``; defaults to ``c0..``.
        contacts: optional per-contact metadata (e.g. body, point and normal
            from a plant query); kept as given.

    Raises:
        GraspInputError: (a ``ValueError``) naming the argument and the shapes.
    """

    G: np.ndarray
    H: np.ndarray
    mu: Any = 1.0
    tau_min: Any = None
    tau_max: Any = None
    contact_names: Sequence[str] | None = None
    contacts: Sequence[Any] | None = field(default=None, compare=False)

    def __post_init__(self):
        G = _finite_matrix("G", self.G, "6×3n")
        if G.shape[0] != 6 or G.shape[1] == 0 or G.shape[1] % 3 != 0:
            raise GraspInputError(
                f"G must have shape (6, 3n) for n >= 1 contacts; got shape {G.shape}"
            )
        n = G.shape[1] // 3
        H = _finite_matrix("H", self.H, "q×3n")
        if H.shape[1] != G.shape[1]:
            raise GraspInputError(
                f"H must have as many columns as G (3n = {G.shape[1]}); got H shape {H.shape} "
                f"and G shape {G.shape}"
            )
        if self.mu is not None:
            real_array("mu", self.mu)
        try:
            mu = np.asarray(self.mu, dtype=float) if self.mu is not None else None
        except (TypeError, ValueError):
            raise GraspInputError(f"mu must be a number or ({n},) numbers (one per contact); got {self.mu!r}") from None
        if mu is None or mu.ndim > 1 or (mu.ndim == 1 and mu.shape != (n,)):
            raise GraspInputError(
                f"mu must be a scalar or have shape ({n},) (one per contact); got {self.mu!r}"
            )
        mu = np.broadcast_to(mu, (n,)).astype(float)
        if not np.all(np.isfinite(mu)) or np.any(mu <= 0) or np.any(mu > MU_MAX):
            raise GraspInputError(f"mu must be finite and > 0, at most {MU_MAX:g} (a wider cone is a half-space the "
                                  f"conic solvers fail on: closure at mu = 1e12), for every contact; got {self.mu!r}")
        q = H.shape[0]
        tau_min = (
            np.full(q, -np.inf) if self.tau_min is None else _finite_vector("tau_min", self.tau_min, q)
        )
        tau_max = (
            np.full(q, np.inf) if self.tau_max is None else _finite_vector("tau_max", self.tau_max, q)
        )
        bad = np.flatnonzero(~(tau_min < tau_max))
        if bad.size:
            raise GraspInputError(
                f"tau_min must be < tau_max for every actuator; violated at index {bad.tolist()} "
                f"(tau_min={tau_min[bad].tolist()}, tau_max={tau_max[bad].tolist()})"
            )
        if self.contact_names is None:
            names = tuple(f"c{i}" for i in range(n))
        elif isinstance(self.contact_names, (str, bytes)):
            raise GraspInputError(f"contact_names must be a sequence of {n} names, not one string; got "
                                  f"{self.contact_names!r}")
        else:
            try:
                names = tuple(str(s) for s in self.contact_names)
            except TypeError:
                raise GraspInputError(f"contact_names must be a sequence of {n} names; got {self.contact_names!r}") \
                    from None
            if len(names) != n or len(set(names)) != n:  # (names key lost_contacts and the logs: each once)
                raise GraspInputError(f"contact_names must be {n} distinct names (one per contact); got {names!r}")
        if self.contacts is not None and (isinstance(self.contacts, (str, bytes))
                                          or not hasattr(self.contacts, "__len__")):
            raise GraspInputError(f"contacts must be a sequence of {n} contact records; got {self.contacts!r}")
        if self.contacts is not None and len(self.contacts) != n:
            raise GraspInputError(f"contacts must have {n} entries; got {len(self.contacts)}")
        for key, value in (("G", G), ("H", H), ("mu", mu), ("tau_min", tau_min), ("tau_max", tau_max)):
            value = value.copy()  # frozen here: never the caller's array (or a view of one), which stays writable
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        object.__setattr__(self, "contact_names", names)
        if self.contacts is not None:
            object.__setattr__(self, "contacts", tuple(self.contacts))

    def __eq__(self, other) -> bool:
        """Equal G, H, mu, torque limits (exactly, as arrays) and contact names; ``contacts`` (the plant's
        records) are not compared. Unhashable, as its arrays are."""
        if not isinstance(other, GraspModel):
            return NotImplemented
        return self.contact_names == other.contact_names and all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in ("G", "H", "mu", "tau_min", "tau_max"))

    __hash__ = None

    def __repr__(self) -> str:
        """A summary (sizes, friction, limits, names), not the matrices: print ``G``/``H`` for those."""
        mu = np.unique(self.mu)
        mu_text = f"{mu[0]:g}" if mu.size == 1 else f"{mu.min():g}..{mu.max():g}"
        lim = (f"{np.min(self.tau_min):g}..{np.max(self.tau_max):g} N·m" if self.has_torque_limits else "none")
        names = ", ".join(self.contact_names[:4]) + (", ..." if self.num_contacts > 4 else "")
        return (f"GraspModel({self.num_contacts} contacts [{names}], {self.num_actuators} actuators, mu {mu_text}, "
                f"torque limits {lim}, G {self.G.shape}, H {self.H.shape})")

    def __reduce__(self):
        """Pickles by its constructor's arguments, so an unpickled copy is checked and read-only too."""
        return GraspModel, (self.G, self.H, self.mu, self.tau_min, self.tau_max, self.contact_names, self.contacts)

    @property
    def num_contacts(self) -> int:
        """n, the number of contacts."""
        return self.G.shape[1] // 3

    @property
    def num_forces(self) -> int:
        """3n, the dimension of the contact-force space."""
        return self.G.shape[1]

    @property
    def num_actuators(self) -> int:
        """q, the number of rows of H."""
        return self.H.shape[0]

    @property
    def has_torque_limits(self) -> bool:
        """True if any torque limit is finite."""
        return bool(np.any(np.isfinite(self.tau_min)) or np.any(np.isfinite(self.tau_max)))

    def check_wrench(self, w_ext, name: str = "w_ext") -> np.ndarray:
        """Validates an external wrench ``[torque; force]`` (6,) and returns it as floats."""
        real_array(name, w_ext)
        try:
            w = np.asarray(w_ext, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise GraspInputError(f"{name} must be a numeric 6-vector; got {w_ext!r}") from exc
        if w.shape != (6,):
            raise GraspInputError(
                f"{name} must have shape (6,) ([torque; force]); got shape {np.shape(w_ext)}"
            )
        if not np.all(np.isfinite(w)):
            raise GraspInputError(f"{name} has non-finite entries: {w.tolist()}")
        return w

    def check_force(self, x, name: str = "x") -> np.ndarray:
        """Validates a stacked contact force (3n,) and returns it as floats."""
        real_array(name, x)
        try:
            x = np.asarray(x, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise GraspInputError(f"{name} must be a numeric ({self.num_forces},) array; got {x!r}") from exc
        if x.shape != (self.num_forces,):
            raise GraspInputError(f"{name} must have shape ({self.num_forces},); got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise GraspInputError(f"{name} has non-finite entries")
        return x

    def object_force(self, w_ext) -> np.ndarray:
        """``x0 = -G^+ w_ext``, the unique part of any equilibrium force in Ker(G)^⊥."""
        return -np.linalg.pinv(self.G) @ self.check_wrench(w_ext)

    def with_limits(self, tau_min=None, tau_max=None) -> GraspModel:
        """A copy with other torque limits (``None`` keeps the current ones)."""
        return GraspModel(
            self.G,
            self.H,
            self.mu,
            self.tau_min if tau_min is None else tau_min,
            self.tau_max if tau_max is None else tau_max,
            self.contact_names,
            self.contacts,
        )

    def with_mu(self, mu) -> GraspModel:
        """A copy with another friction coefficient."""
        return GraspModel(self.G, self.H, mu, self.tau_min, self.tau_max, self.contact_names, self.contacts)

    def save(self, path) -> str:
        """Writes this grasp to ``path`` (``.npz`` or MATLAB ``.mat``, by suffix); returns the path.

        The variable names (``G``, ``G_syngrasp`` with SynGrasp's ``[force; torque]`` rows, ``H``,
        ``mu``, ``tau_min``, ``tau_max``, ``contact_names``, contact arrays) are listed in
        :mod:`drake_grasp.export`.
        """
        from drake_grasp.export import save_grasp  # export imports this module

        return save_grasp(self, path)

    @classmethod
    def load(cls, path) -> GraspModel:
        """Reads a grasp written by :meth:`save` (``.npz`` or ``.mat``); exact round trip."""
        from drake_grasp.export import load_grasp

        return load_grasp(path)
