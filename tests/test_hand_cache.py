"""The third-party hand cache as users meet it: relative and empty settings, damaged entries."""

import os

import pytest

pytest.importorskip("trimesh")
pytest.importorskip("mujoco")
pytest.importorskip("gymnasium_robotics")

from drake_grasp.errors import ModelError  # noqa: E402
from drake_grasp.hands import make_hand_scene  # noqa: E402
from drake_grasp.mjcf import cache_dir  # noqa: E402


def test_relative_and_empty_cache_settings(tmp_path, monkeypatch):
    """A relative DRAKE_GRASP_CACHE broke every run (MuJoCo read the meshes relative to the model's
    folder); an empty one wrote the cache into the current folder."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DRAKE_GRASP_CACHE", "relcache")
    assert cache_dir() == tmp_path / "relcache"
    scene = make_hand_scene("shadow_hand", object="sphere")
    assert scene.mjcf.path.is_absolute() and scene.mjcf.path.parent == tmp_path / "relcache"
    monkeypatch.setenv("DRAKE_GRASP_CACHE", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "drake_grasp"


def test_damaged_cache_entries_are_made_again(tmp_path):
    """An emptied .obj or a truncated model file (an interrupted copy, a full disk) failed every later run."""
    cache = tmp_path / "c"
    first = make_hand_scene("shadow_hand", object="sphere", cache=cache)
    objs = sorted((cache / "meshes").glob("*.obj"))
    good = {p: p.read_bytes() for p in objs}
    objs[0].write_bytes(b"")
    objs[1].write_bytes(good[objs[1]][: len(good[objs[1]]) // 2])
    xml = first.mjcf.path
    text = xml.read_bytes()
    xml.write_bytes(text[: len(text) // 3])
    again = make_hand_scene("shadow_hand", object="sphere", cache=cache)
    assert again.plant.num_actuators() == first.plant.num_actuators()
    assert {p: p.read_bytes() for p in objs} == good and xml.read_bytes() == text
    assert not [p for p in cache.rglob("*") if ".tmp" in p.name]


def test_an_unwritable_cache_says_what_to_set(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ModelError, match="set DRAKE_GRASP_CACHE"):
        cache_dir(blocker / "sub")
    assert os.path.isfile(blocker)
    # A file where the cache's meshes folder goes: the error names it and the way on (it was a bare
    # "[Errno 17] File exists" from the CLI; a packaging user's find).
    cache = tmp_path / "c"
    cache.mkdir()
    (cache / "meshes").write_text("")
    with pytest.raises(ModelError, match=r"meshes cannot be created.*remove what is there, or set DRAKE_GRASP_CACHE"):
        make_hand_scene("shadow_hand", object="sphere", cache=cache)
