"""Tests of drake_grasp.export: GraspModel / Subspaces save and load (.npz, .mat) and to_jsonable."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drake_grasp.errors import GraspInputError
from drake_grasp.example import paper_example
from drake_grasp.export import grasp_arrays, load_grasp, save_grasp, to_jsonable
from drake_grasp.grasp import GraspModel
from drake_grasp.subspaces import Subspaces, decompose

scipy_io = pytest.importorskip("scipy.io")

FORMATS = ["npz", "mat"]


@pytest.fixture(scope="module")
def paper():
    grasp, _ = paper_example(0.8)
    # a mix of finite and infinite limits, per-contact mu, names with spaces
    tau_min = np.r_[-np.inf, -2.0 * np.ones(grasp.num_actuators - 1)]
    tau_max = np.r_[2.0 * np.ones(grasp.num_actuators - 1), np.inf]
    mu = np.linspace(0.5, 1.3, grasp.num_contacts)
    names = [f"{n} x" for n in grasp.contact_names]
    return GraspModel(grasp.G, grasp.H, mu, tau_min, tau_max, names)


@pytest.fixture(scope="module")
def plant_grasp():
    from drake_grasp.scene import make_grasp_scene

    return make_grasp_scene("three_finger_hand").grasp()


def _assert_same_grasp(a: GraspModel, b: GraspModel):
    for key in ("G", "H", "mu", "tau_min", "tau_max"):
        x, y = getattr(a, key), getattr(b, key)
        assert x.shape == y.shape and x.dtype == y.dtype, key
        assert np.array_equal(x, y), key  # bit-equal, ±inf included
    assert a.contact_names == b.contact_names


@pytest.mark.parametrize("fmt", FORMATS)
def test_grasp_round_trip_is_exact(paper, tmp_path, fmt):
    path = paper.save(tmp_path / f"grasp.{fmt}")
    loaded = GraspModel.load(path)
    _assert_same_grasp(paper, loaded)
    assert np.isneginf(loaded.tau_min[0]) and np.isposinf(loaded.tau_max[-1])
    assert loaded.contacts is None


@pytest.mark.parametrize("fmt", FORMATS)
def test_plant_contacts_kept_as_arrays(plant_grasp, tmp_path, fmt):
    loaded = load_grasp(save_grasp(plant_grasp, tmp_path / f"hand.{fmt}"))
    _assert_same_grasp(plant_grasp, loaded)
    assert len(loaded.contacts) == plant_grasp.num_contacts
    for c, d in zip(plant_grasp.contacts, loaded.contacts, strict=True):
        assert (c.name, c.body_name, c.body_index, c.distance, c.mu) == (d.name, d.body_name, d.body_index,
                                                                          d.distance, d.mu)
        for key in ("p_WC", "n_W", "R_WC", "p_BC", "n_B", "p_OC", "R_OC"):
            assert np.array_equal(getattr(c, key), getattr(d, key)), key
        assert d.hand_geometry is None  # geometry ids belong to one SceneGraph: dropped


@pytest.mark.parametrize("fmt", FORMATS)
def test_subspaces_round_trip_is_exact(paper, plant_grasp, tmp_path, fmt):
    for grasp in (paper, plant_grasp):
        sub = decompose(grasp)
        loaded = Subspaces.load(sub.save(tmp_path / f"sub.{fmt}"))
        for key in ("V_AO", "V_PO", "V_AI", "V_PI", "V_G", "V_H", "principal_angles"):
            assert getattr(sub, key).shape == getattr(loaded, key).shape, key
            assert np.array_equal(getattr(sub, key), getattr(loaded, key)), key
        assert (loaded.rank_G, loaded.rank_H, loaded.rtol) == (sub.rank_G, sub.rank_H, sub.rtol)
        assert loaded.strict_dims == sub.strict_dims and loaded.dims == sub.dims


def test_mat_file_has_the_documented_variables(paper, tmp_path):
    path = paper.save(tmp_path / "g.mat")
    data = scipy_io.loadmat(path)
    assert {"G", "G_syngrasp", "H", "mu", "tau_min", "tau_max", "contact_names"} <= set(data)
    assert data["G"].shape == (6, 27) and data["H"].shape == (8, 27)
    # SynGrasp's rows are [force; torque]
    np.testing.assert_array_equal(data["G_syngrasp"][:3], paper.G[3:])
    np.testing.assert_array_equal(data["G_syngrasp"][3:], paper.G[:3])
    assert str(data["contact_names"][0, 0][0]) == paper.contact_names[0]


def test_bad_paths_and_kinds(paper, tmp_path):
    with pytest.raises(GraspInputError, match=r"\.npz or \.mat"):
        paper.save(tmp_path / "g.txt")
    (tmp_path / "adir.npz").mkdir()
    with pytest.raises(GraspInputError, match="is a directory"):
        paper.save(tmp_path / "adir.npz")
    with pytest.raises(GraspInputError, match="does not exist"):
        paper.save(tmp_path / "missing" / "g.npz")
    with pytest.raises(FileNotFoundError):
        GraspModel.load(tmp_path / "missing.npz")
    sub_path = decompose(paper).save(tmp_path / "s.npz")
    with pytest.raises(GraspInputError, match="holds a Subspaces, not a GraspModel"):
        GraspModel.load(sub_path)
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(GraspInputError, match="not a drake_grasp file"):
        load_grasp(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_text("not a zip")  # numpy's own message would blame pickled data
    with pytest.raises(GraspInputError, match="is not a readable .npz file"):
        load_grasp(tmp_path / "junk.npz")
    good = paper.save(tmp_path / "g.npz")
    with np.load(good) as data:
        np.savez(tmp_path / "no_mu.npz", **{k: data[k] for k in data.files if k != "mu"})
    with pytest.raises(GraspInputError, match=r"has no variable\(s\) \['mu'\]"):
        load_grasp(tmp_path / "no_mu.npz")


def test_grasp_arrays_and_to_jsonable(paper):
    arrays = grasp_arrays(paper)
    data = json.loads(json.dumps(to_jsonable({k: v for k, v in arrays.items()})))
    assert data["tau_min"][0] == "-inf" and data["tau_max"][-1] == "inf"
    assert np.array(data["G"]).shape == (6, 27)
    assert to_jsonable({"a": np.float64("nan"), 1: (np.int64(2), np.bool_(True))}) == {"a": None, "1": [2, True]}


def test_paths_that_are_no_paths_or_cannot_be_written(tmp_path):
    """None / 5 / bytes raised TypeError, /proc/x.npz FileNotFoundError, a 300-character name OSError, and an
    empty drake_grasp_kind IndexError (a fuzzer's runs)."""
    from drake_grasp import paper_example
    from drake_grasp.errors import GraspInputError
    from drake_grasp.grasp import GraspModel

    grasp, _ = paper_example()
    for path in (None, 5, b"x.npz"):
        with pytest.raises(GraspInputError, match="path must be a file path"):
            grasp.save(path)
        with pytest.raises(GraspInputError, match="path must be a file path"):
            GraspModel.load(path)
    with pytest.raises(GraspInputError, match="cannot be written|does not exist|not writable|no file can be made"):
        grasp.save("/proc/x.npz")
    with pytest.raises(GraspInputError, match="path '"):
        grasp.save(tmp_path / ("a" * 300 + ".npz"))
    np.savez(tmp_path / "odd.npz", drake_grasp_kind=np.array([], dtype=str))
    with pytest.raises(GraspInputError, match="'drake_grasp_kind' is not a name"):
        GraspModel.load(tmp_path / "odd.npz")


def test_an_output_folder_where_no_file_can_be_made_is_named_first(tmp_path):
    """os.access said /sys was writable (root), so an .npz table failed only after the whole batch (a cluster
    user's find): a file is made and removed there before any work."""
    import os

    from drake_grasp.errors import check_output_path

    if os.path.isdir("/sys") and os.access("/sys", os.W_OK):
        with pytest.raises(GraspInputError, match="no file can be made in '/sys'"):
            check_output_path("/sys/x.npz", "out")
    assert check_output_path(tmp_path / "x.npz", "out") == tmp_path / "x.npz"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".drake_grasp_probe_")]  # the probe removed


def test_to_jsonable_takes_result_records_and_paths():
    """dg.to_jsonable(optimize_forces(...)) came back as the ForceSolution itself, which json.dumps refuses (an
    API reviewer's find)."""
    import json
    from pathlib import Path

    import drake_grasp as dg

    g, w = dg.paper_example()
    sol = dg.optimize_forces(g, w)
    data = json.loads(json.dumps(dg.to_jsonable({"sol": sol, "closure": dg.active_force_closure(g),
                                                 "where": Path("/tmp/x")})))
    assert data["sol"]["cost"] == pytest.approx(sol.cost) and len(data["sol"]["x"]) == 27
    assert data["closure"]["closed"] is True and data["where"] == "/tmp/x"


def test_a_grasp_file_with_repeated_contact_names_loads_renamed(tmp_path):
    """A file saved before names had to be distinct (two unnamed declared pads on one body) still loads: its
    repeated names are made distinct, with a warning."""
    import drake_grasp as dg

    g, _ = dg.paper_example()
    path = tmp_path / "g.npz"
    dg.save_grasp(g, path)
    data = dict(np.load(path, allow_pickle=False))
    names = data["contact_names"].copy()
    names[1] = names[0]
    data["contact_names"] = names
    np.savez(path, **data)
    with pytest.warns(UserWarning, match="repeated contact names, renamed"):
        loaded = dg.load_grasp(path)
    assert loaded.contact_names[:2] == (f"{names[0]}[1]", f"{names[0]}[2]")
    np.testing.assert_array_equal(loaded.G, g.G)
