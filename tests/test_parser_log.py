"""Drake's parser warnings: collected while a model loads and summed up in one ParserWarning."""

from __future__ import annotations

import importlib.util
import logging
import warnings

import pytest

from drake_grasp import parser_log
from drake_grasp.parser_log import ParserWarning, collect_parser_warnings, summarize_parser_warnings
from drake_grasp.scene import make_grasp_scene, models_dir

SHADOW_LIKE = [
    "/c/shadow.xml:261: warning: The attribute 'frictionloss' found in a 'joint' tag is currently unsupported "
    "and will be ignored.",
    "/c/shadow.xml:265: warning: The attribute 'frictionloss' found in a 'joint' tag is currently unsupported "
    "and will be ignored.",
    "/c/shadow.xml:277: warning: geom robot0:C_ffdistal specified condim=4, which is not supported. condim=3 will "
    "be used instead.",
    "/c/shadow.xml:302: warning: geom robot0:C_mfdistal specified condim=4, which is not supported. condim=3 will "
    "be used instead.",
    "/c/shadow.xml:267: warning: geom robot0:C_ffproximal specified contype=1 and conaffinity=0; but collision "
    "filter groups are not yet implemented for the mujoco parser.",
    "/c/shadow.xml:53: warning: The tag 'tendon' found as a child of 'mujoco' is currently unsupported and will "
    "be ignored.",
    "/c/fourier.xml:80: warning: The attribute 'actuatorfrcrange' found in a 'joint' tag is currently unsupported "
    "and will be ignored.",
]


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records = []

    def emit(self, record):
        self.records.append(record)


@pytest.fixture
def drake_log():
    """What reaches the handlers of Drake's logger."""
    import pydrake.common  # noqa: F401

    handler, logger = _Records(), logging.getLogger("drake")
    logger.addHandler(handler)
    yield handler.records
    logger.removeHandler(handler)


def _parser_warnings(record):
    return [w for w in record if issubclass(w.category, ParserWarning)]


def test_kinds_are_counted_without_names_and_prefixes():
    kinds, restored = summarize_parser_warnings(SHADOW_LIKE, mujoco=True)
    assert kinds == {"joint attribute 'frictionloss'": 2,
                     "geom <name> specified condim=4, which is not supported. condim=3 will be used instead": 2}
    assert len(restored) == 3 and restored[0].startswith("contype/conaffinity") and restored[1].startswith("<tendon>")
    assert "actuatorfrcrange" in restored[2]  # used as the torque limit (a helper's Fourier hand)
    # Not a MuJoCo hand drake_grasp prepared: nothing is called restored.
    kinds, restored = summarize_parser_warnings(SHADOW_LIKE)
    assert sum(kinds.values()) == len(SHADOW_LIKE) and restored == []
    assert kinds["<tendon> in <mujoco>"] == 1


def test_a_user_file_gives_one_warning_naming_it(tmp_path, drake_log, monkeypatch):
    monkeypatch.setattr(parser_log, "_SAID", set())
    ball = (models_dir() / "sphere_object.sdf").read_text().replace(
        '<link name="sphere">',
        '<link name="sphere"><velocity_decay><linear>0.1</linear></velocity_decay><sensor name="s" type="contact"/>')
    (tmp_path / "ball.sdf").write_text(ball)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        scene = make_grasp_scene(models_dir() / "paper_hand.urdf", object_body="sphere",
                                 object_model=tmp_path / "ball.sdf")
    found = _parser_warnings(record)
    assert len(found) == 1, [str(w.message) for w in found]
    text = str(found[0].message)
    assert text.startswith("ball.sdf: ") and "velocity_decay" in text and "sensor" in text
    assert found[0].filename == __file__  # at the user's call, not inside drake_grasp
    assert len(scene.parser_warnings) == 2 and all("ball.sdf:" in line for line in scene.parser_warnings)
    assert not [r for r in drake_log if r.levelno == logging.WARNING]  # no line of Drake's own


def test_echo_lets_drakes_lines_through(tmp_path, drake_log, monkeypatch):
    monkeypatch.setattr(parser_log, "ECHO", True)
    with collect_parser_warnings() as lines:
        logging.getLogger("drake").warning("x.sdf:1: warning: Ignoring unsupported SDFormat element in link: foo")
        logging.getLogger("drake").info("an info line")
    assert len(lines) == 1 and [r.levelno for r in drake_log] == [logging.WARNING, logging.INFO]
    monkeypatch.setattr(parser_log, "ECHO", False)
    with collect_parser_warnings() as lines:
        logging.getLogger("drake").warning("x.sdf:1: warning: again")
        logging.getLogger("drake").info("an info line")
    assert len(lines) == 1 and [r.levelno for r in drake_log[2:]] == [logging.INFO]  # other levels pass


def test_the_built_in_hands_load_without_one():
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        scene = make_grasp_scene("paper_hand")
    assert not _parser_warnings(record) and scene.parser_warnings == ()


@pytest.mark.skipif(any(importlib.util.find_spec(m) is None for m in ("trimesh", "mujoco", "gymnasium_robotics")),
                    reason="the hands extra is not installed")
def test_the_shadow_hand_sums_up_dozens_of_lines(tmp_path, drake_log, monkeypatch):
    monkeypatch.setattr(parser_log, "_SAID", set())  # (other tests loaded it already: said once per process)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        scene = make_grasp_scene("shadow_hand", cache=tmp_path)
    found = _parser_warnings(record)
    assert len(found) == 1
    text = str(found[0].message)
    assert text.startswith("shadow_hand: ") and "joint attribute 'frictionloss' (x" in text
    assert "drake_grasp restores contype/conaffinity" in text and "<tendon>" in text
    assert len(scene.parser_warnings) > 50  # every line kept on the scene
    assert not [r for r in drake_log if r.levelno == logging.WARNING]


def test_ros_package_path_is_crawled_only_when_a_package_is_missing(monkeypatch):
    """A stale $ROS_PACKAGE_PATH gave the built-in paper hand 'Unable to open directory' parser warnings (a
    reviewer's find): it was crawled on every load."""
    monkeypatch.setenv("ROS_PACKAGE_PATH", "/nonexistent/ws/src")
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        scene = make_grasp_scene("paper_hand")
    assert not _parser_warnings(record) and scene.parser_warnings == ()


def test_the_same_summary_is_said_once_per_process(tmp_path, monkeypatch):
    """close_hand and simulate load a hand again: notebook 05 printed the Shadow hand's ~700-character
    summary 8 times. Said once; every load still keeps its lines."""
    monkeypatch.setattr(parser_log, "_SAID", set())
    ball = (models_dir() / "sphere_object.sdf").read_text().replace(
        '<link name="sphere">', '<link name="sphere"><velocity_decay><linear>0.1</linear></velocity_decay>')
    (tmp_path / "ball.sdf").write_text(ball)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        scenes = [make_grasp_scene(models_dir() / "paper_hand.urdf", object_body="sphere",
                                   object_model=tmp_path / "ball.sdf") for _ in range(3)]
    assert len(_parser_warnings(record)) == 1 and all(len(s.parser_warnings) == 1 for s in scenes)



def test_two_files_of_one_name_are_two_warnings(tmp_path, monkeypatch):
    """Said once per FILE (its full path): Gazebo-style trees name every model model.sdf."""
    monkeypatch.setattr(parser_log, "_SAID", set())
    ball = (models_dir() / "sphere_object.sdf").read_text().replace(
        '<link name="sphere">', '<link name="sphere"><velocity_decay><linear>0.1</linear></velocity_decay>')
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "model.sdf").write_text(ball)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        for folder in ("a", "b", "a"):
            make_grasp_scene(models_dir() / "paper_hand.urdf", object_body="sphere",
                             object_model=tmp_path / folder / "model.sdf")
    assert len(_parser_warnings(record)) == 2
