"""Saving and loading grasps and subspaces (``.npz``, MATLAB ``.mat``) and JSON-friendly values.

:func:`save_grasp` / :func:`load_grasp` (also ``GraspModel.save`` / ``GraspModel.load``)
and :func:`save_subspaces` / :func:`load_subspaces` (``Subspaces.save`` / ``.load``)
round-trip exactly: arrays bit for bit, names, mu, torque limits including ``±inf``.
The format follows the file's suffix: ``.npz`` (numpy, no pickling) or ``.mat``
(MATLAB 5, through ``scipy.io``, a core dependency).

Variables of a grasp file (the same names in both formats; MATLAB gets row vectors
as 1×k and ``contact_names`` as a cell array of char):

======================  ==========  ===========================================================
name                    shape       meaning
======================  ==========  ===========================================================
``G``                   6 × 3n      grasp map, rows ``[torque; force]`` (Drake's order) in W about
                                    the object origin: ``G x + w_ext = 0``
``G_syngrasp``          6 × 3n      the same map with rows ``[force; torque]``, SynGrasp's order
                                    (``G_syngrasp = G([4:6, 1:3], :)`` in MATLAB)
``H``                   q × 3n      ``tau = H x`` [N·m], rows in the plant's actuator order
                                    (SynGrasp's ``J`` is ``H'`` for a hand without synergies)
``mu``                  n           friction coefficient per contact
``tau_min, tau_max``    q           torque limits [N·m] (``-Inf`` / ``Inf``: none)
``contact_names``       n           one name per contact, in the order of x
``drake_grasp_kind``    string      ``"GraspModel"`` (``"Subspaces"`` for a subspaces file)
``drake_grasp_format``  scalar      format version (1)
======================  ==========  ===========================================================

``x`` stacks ``x_i = (t1, t2, n)``, the force the hand applies ON the object in contact
frame C_i with ``n`` INTO the object; SynGrasp's λ is the same force (hand on object), so
only the wrench rows differ. Contacts found on a plant (:class:`~drake_grasp.contacts.Contact`)
are kept as plain arrays ``contact_body_name`` (n), ``contact_body_index`` (n),
``contact_p_WC, contact_n_W, contact_p_BC, contact_n_B, contact_p_OC`` (n × 3) [m],
``contact_R_WC, contact_R_OC`` (n × 3 × 3), ``contact_distance`` (n) [m] and
``contact_mu`` (n, NaN if unknown), and rebuilt as ``Contact`` objects on load (their
geometry ids, which belong to one SceneGraph, are dropped). Any other contact
metadata is dropped.

A subspaces file holds ``V_AO, V_PO, V_AI, V_PI`` (3n × d, orthonormal columns),
``V_G`` (basis of Ker G), ``V_H`` (basis of Ker H), ``rank_G``, ``rank_H``,
``strict_dims`` (4: AO, PO, AI, PI), ``principal_angles`` [rad] and ``rtol``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import warnings
from pathlib import Path

import numpy as np

from drake_grasp._records import suffix_repeats
from drake_grasp.errors import GraspInputError, check_output_path
from drake_grasp.grasp import GraspModel
from drake_grasp.subspaces import Subspaces

__all__ = [
    "FORMAT_VERSION",
    "grasp_arrays",
    "load_grasp",
    "load_subspaces",
    "matrices_section",
    "save_grasp",
    "save_subspaces",
    "subspace_arrays",
    "to_jsonable",
]

FORMAT_VERSION = 1
PARTS = ("AO", "PO", "AI", "PI")
_CONTACT_VECTORS = ("p_WC", "n_W", "p_BC", "n_B", "p_OC")
_CONTACT_ROTATIONS = ("R_WC", "R_OC")


def to_jsonable(value):
    """Numpy scalars/arrays, tuples, paths, result records and non-finite floats → JSON-friendly values.

    NaN becomes ``None`` and ``±inf`` the strings ``"inf"`` / ``"-inf"`` (JSON has neither);
    dict keys become strings; a result record (a dataclass: ForceSolution, ClosureReport, ...) becomes
    the dict of its fields (its ``to_dict()`` where it has one). Anything else is returned as it is.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):  # (a ForceSolution came back as itself)
        to_dict = getattr(value, "to_dict", None)
        return to_jsonable(to_dict() if callable(to_dict) else
                           {f.name: getattr(value, f.name) for f in dataclasses.fields(value)})
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    return value


# ---------------------------------------------------------------------------------------------------------------------
# arrays


def grasp_arrays(grasp: GraspModel, *, contacts: bool = True) -> dict:
    """The variables of a grasp file (see the module docstring) as numpy arrays."""
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    out = {
        "drake_grasp_kind": np.array("GraspModel"),
        "drake_grasp_format": np.array(FORMAT_VERSION),
        "G": np.array(grasp.G),
        "G_syngrasp": np.concatenate([grasp.G[3:], grasp.G[:3]]),
        "H": np.array(grasp.H),
        "mu": np.array(grasp.mu),
        "tau_min": np.array(grasp.tau_min),
        "tau_max": np.array(grasp.tau_max),
        "contact_names": np.array(grasp.contact_names, dtype=str),
    }
    if contacts and _all_plant_contacts(grasp.contacts):
        cs = grasp.contacts
        out["contact_body_name"] = np.array([c.body_name for c in cs], dtype=str)
        out["contact_body_index"] = np.array([int(c.body_index) for c in cs], dtype=np.int64)
        for key in _CONTACT_VECTORS:
            out[f"contact_{key}"] = np.array([np.asarray(getattr(c, key), dtype=float) for c in cs]).reshape(-1, 3)
        for key in _CONTACT_ROTATIONS:
            out[f"contact_{key}"] = np.array([np.asarray(getattr(c, key), dtype=float) for c in cs]).reshape(-1, 3, 3)
        out["contact_distance"] = np.array([float(c.distance) for c in cs])
        out["contact_mu"] = np.array([np.nan if c.mu is None else float(c.mu) for c in cs])
    return out


def subspace_arrays(sub: Subspaces) -> dict:
    """The variables of a subspaces file (see the module docstring) as numpy arrays."""
    if not isinstance(sub, Subspaces):
        raise GraspInputError(f"subspaces must be a Subspaces; got {type(sub).__name__}")
    out = {"drake_grasp_kind": np.array("Subspaces"), "drake_grasp_format": np.array(FORMAT_VERSION)}
    for key in (*(f"V_{p}" for p in PARTS), "V_G", "V_H"):
        out[key] = np.array(getattr(sub, key))
    out["rank_G"] = np.array(int(sub.rank_G))
    out["rank_H"] = np.array(int(sub.rank_H))
    out["strict_dims"] = np.array([int(sub.strict_dims[p]) for p in PARTS], dtype=np.int64)
    out["principal_angles"] = np.array(sub.principal_angles, dtype=float)
    out["rtol"] = np.array(float(sub.rtol))
    return out


def matrices_section(grasp: GraspModel, sub: Subspaces | None = None) -> dict:
    """G, G_syngrasp, H, mu, limits, names (and the four bases ``V_AO..V_PI`` if ``sub`` is given) as JSON lists,
    for ``--json --matrices``; the names are those of a grasp file (see the module docstring)."""
    out = {k: v for k, v in grasp_arrays(grasp, contacts=False).items() if not k.startswith("drake_grasp_")}
    if sub is not None:
        out.update({k: v for k, v in subspace_arrays(sub).items() if k.startswith("V_")})
    return to_jsonable(out)


def _all_plant_contacts(contacts) -> bool:
    if not contacts:
        return False
    fields = ("body_name", "body_index", *_CONTACT_VECTORS, *_CONTACT_ROTATIONS, "distance", "mu")
    return all(all(hasattr(c, f) for f in fields) for c in contacts)


# ---------------------------------------------------------------------------------------------------------------------
# files


def _format(path) -> str:
    if not isinstance(path, (str, os.PathLike)) or isinstance(os.fspath(path), bytes):  # (None, 5, b"x": TypeError)
        raise GraspInputError(f"path must be a file path (str or os.PathLike) ending in .npz or .mat; got {path!r}")
    suffix = Path(os.fspath(path)).suffix.lower()
    if suffix not in (".npz", ".mat"):
        raise GraspInputError(f"path must end in .npz or .mat (the format follows the suffix); got {os.fspath(path)!r}")
    return suffix[1:]


def _scipy_io():
    import scipy.io  # a core dependency, imported only when a .mat file is read or written

    return scipy.io


def _write(path, arrays: dict) -> str:
    fmt = _format(path)
    path = check_output_path(path, "path")
    if fmt == "npz":
        try:
            fh = open(path, "wb")  # np.savez would append .npz to a name without it
        except OSError as exc:  # (/proc/x.npz, a name too long: writable by the check, not by the system)
            raise GraspInputError(f"path {os.fspath(path)!r}: cannot be written ({exc.strerror})") from None
        with fh:
            np.savez(fh, **arrays)
    else:
        mat = dict(arrays)
        for key, value in arrays.items():
            if value.dtype.kind == "U" and value.ndim == 1:  # names → a cell array (no space padding)
                mat[key] = np.array(list(value), dtype=object).reshape(-1, 1)
            elif value.dtype.kind == "U":
                mat[key] = str(value)
        _scipy_io().savemat(str(path), mat, do_compression=False, oned_as="row")
    return str(path)


def _read(path, kind: str) -> dict:
    fmt = _format(path)
    path = Path(os.fspath(path)).expanduser()
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    try:
        if fmt == "npz":
            with np.load(path, allow_pickle=False) as data:
                raw = {k: data[k] for k in data.files}
        else:
            raw = {k: v for k, v in _scipy_io().loadmat(str(path), squeeze_me=False).items() if not k.startswith("__")}
    except Exception as exc:  # not a zip / MAT file (numpy's message blames pickles; scipy's MatReadError)
        what = "not a NumPy .npz archive" if fmt == "npz" else f"{type(exc).__name__}: {exc}"
        raise GraspInputError(f"{path} is not a readable .{fmt} file ({what})") from exc
    if not isinstance(raw, dict) or "drake_grasp_kind" not in raw:
        raise GraspInputError(f"{path} is not a drake_grasp file (no variable 'drake_grasp_kind')")
    try:
        found = _string(raw["drake_grasp_kind"])
    except (IndexError, TypeError, ValueError):  # (an empty array: a raw IndexError)
        found = None
    if found is None:
        raise GraspInputError(f"{path}: its 'drake_grasp_kind' is not a name")
    if found != kind:
        raise GraspInputError(f"{path} holds a {found}, not a {kind}")
    missing = [k for k in _REQUIRED.get(kind, ()) if k not in raw]
    if missing:
        raise GraspInputError(f"{path}: the {kind} file has no variable(s) {missing}")
    return raw


_REQUIRED = {"GraspModel": ("G", "H", "mu", "tau_min", "tau_max", "contact_names"),
             "Subspaces": ("V_AO", "V_PO", "V_AI", "V_PI", "V_G", "V_H", "rank_G", "rank_H", "strict_dims",
                           "principal_angles", "rtol")}


def _string(value) -> str:
    a = np.asarray(value)
    if a.dtype.kind == "U":
        return str(a.reshape(-1)[0]) if a.ndim else str(a)
    return str(a.reshape(-1)[0])


def _strings(value) -> tuple[str, ...]:
    a = np.asarray(value)
    if a.dtype == object:  # a MATLAB cell array: each cell a (1, k) char array (empty: (0,))
        return tuple(str(c.reshape(-1)[0]) if np.asarray(c).size else "" for c in a.reshape(-1))
    return tuple(str(s) for s in a.reshape(-1))


def _vector(value) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(-1)


def _matrix(value, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim != 2:
        a = a.reshape(rows if rows is not None else -1, cols if cols is not None else -1)
    return a


def _scalar(value):
    return np.asarray(value).reshape(-1)[0]


def save_grasp(grasp: GraspModel, path) -> str:
    """Writes ``grasp`` to ``path`` (``.npz`` or ``.mat``; see the module docstring); returns the path."""
    return _write(path, grasp_arrays(grasp))


def load_grasp(path) -> GraspModel:
    """Reads a grasp written by :func:`save_grasp` (``.npz`` or ``.mat``).

    Raises:
        GraspInputError: the suffix is not .npz/.mat, the file is not readable, or it holds no
            GraspModel or a malformed one (a variable of the wrong shape, non-finite G or H).
        FileNotFoundError: no such file.
    """
    raw = _read(path, "GraspModel")
    with _malformed(path, "GraspModel"):
        G = _matrix(raw["G"])
        n3 = G.shape[1]
        H = _matrix(raw["H"], cols=n3)
        contacts = _contacts_from(raw) if "contact_p_WC" in raw else None
        names = list(_strings(raw["contact_names"]))
        if len(set(names)) != len(names):  # a file saved before names had to be distinct: made so, with a word
            names = suffix_repeats(names)
            warnings.warn(f"{os.fspath(path)}: repeated contact names, renamed {names}", UserWarning, stacklevel=2)
            if contacts is not None:
                contacts = [dataclasses.replace(c, name=nm) for c, nm in zip(contacts, names, strict=True)]
        return GraspModel(G, H, _vector(raw["mu"]), _vector(raw["tau_min"]), _vector(raw["tau_max"]), names, contacts)


@contextlib.contextmanager
def _malformed(path, kind: str):
    """A variable of the wrong shape or type in a file: a GraspInputError naming the file."""
    try:
        yield
    except (ValueError, TypeError, IndexError, KeyError) as exc:
        raise GraspInputError(f"{os.fspath(path)}: not a well-formed {kind} file ({exc})") from exc


def _contacts_from(raw: dict):
    from drake_grasp.contacts import Contact  # imports pydrake: only when the file holds contacts

    names = _strings(raw["contact_names"])
    bodies = _strings(raw["contact_body_name"])
    n = len(names)
    vec = {k: np.asarray(raw[f"contact_{k}"], dtype=float).reshape(n, 3) for k in _CONTACT_VECTORS}
    rot = {k: np.asarray(raw[f"contact_{k}"], dtype=float).reshape(n, 3, 3) for k in _CONTACT_ROTATIONS}
    index = np.asarray(raw["contact_body_index"]).reshape(-1)
    dist = _vector(raw["contact_distance"])
    mu = _vector(raw["contact_mu"])
    return tuple(
        Contact(name=names[i], body_name=bodies[i], body_index=int(index[i]),
                **{k: vec[k][i].copy() for k in _CONTACT_VECTORS}, **{k: rot[k][i].copy() for k in _CONTACT_ROTATIONS},
                distance=float(dist[i]), mu=None if np.isnan(mu[i]) else float(mu[i]))
        for i in range(n)
    )


def save_subspaces(sub: Subspaces, path) -> str:
    """Writes ``sub`` to ``path`` (``.npz`` or ``.mat``; see the module docstring); returns the path."""
    return _write(path, subspace_arrays(sub))


def load_subspaces(path) -> Subspaces:
    """Reads subspaces written by :func:`save_subspaces` (``.npz`` or ``.mat``).

    Raises:
        GraspInputError: the suffix is not .npz/.mat, the file is not readable, or it holds no
            Subspaces or malformed ones.
        FileNotFoundError: no such file.
    """
    raw = _read(path, "Subspaces")
    with _malformed(path, "Subspaces"):
        n3 = np.asarray(raw["V_G"]).shape[0]
        bases = {key: _matrix(raw[key], rows=n3) for key in (*(f"V_{p}" for p in PARTS), "V_G", "V_H")}
        strict = np.asarray(raw["strict_dims"]).reshape(-1)
        return Subspaces(**bases, rank_G=int(_scalar(raw["rank_G"])), rank_H=int(_scalar(raw["rank_H"])),
                         strict_dims={p: int(strict[k]) for k, p in enumerate(PARTS)},
                         principal_angles=_vector(raw["principal_angles"]), rtol=float(_scalar(raw["rtol"])))
