"""Drake's parser warnings: collected while a model loads, summarized in one warning.

Drake's parsers log one line per feature they skip: the Shadow hand's MJCF gives ~90 of them
(``frictionloss`` and ``user`` on every joint, ``site``, ``sensor``, ``condim=4``, and the
contype/conaffinity and ``<tendon>`` lines for what :mod:`drake_grasp.hands` restores itself).
:func:`collect_parser_warnings` takes them out of the ``drake`` log while a model loads;
:func:`warn_parser_summary` then issues one :class:`ParserWarning` that counts them by kind and
says which ones drake_grasp restores. The scenes keep every line (``scene.parser_warnings``).

``drake_grasp.parser_log.ECHO = True`` (the CLI's ``--debug``) lets Drake's lines through as well.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import sys
import warnings
from collections import Counter

__all__ = ["ECHO", "ParserWarning", "collect_parser_warnings", "summarize_parser_warnings", "warn_parser_summary"]

ECHO = False  # also log Drake's own lines (the CLI sets it with --debug)

# What drake_grasp restores of what Drake's MuJoCo parser skips (only said of a MuJoCo hand, which
# make_hand_scene prepares: mjcf.prepare_mjcf, hands._mujoco_filters).
MJCF_RESTORED = (
    ("collision filter groups are not yet implemented", "contype/conaffinity (as collision filters)"),
    ("The tag 'tendon'", "<tendon> (a fixed tendon to an unactuated joint as a coupling: scene.changes)"),
    ("The tag 'equality'", "<equality> (joint equalities as couplings)"),
    ("The attribute 'actuatorfrcrange'", "joint actuatorfrcrange (in the torque limits)"),
)

_PREFIX = re.compile(r"^.*?:\d+: (warning|error): ")
_NAMED = re.compile(r"^(geom|body|joint|site|actuator|tendon|material|mesh) \S+ ")


class ParserWarning(UserWarning):
    """Drake's parser skipped features of a model file (one summary per load)."""


class _Collect(logging.Filter):
    def __init__(self):
        super().__init__()
        self.lines: list[str] = []

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno != logging.WARNING:
            return True
        self.lines.append(record.getMessage())
        return ECHO


@contextlib.contextmanager
def collect_parser_warnings():
    """Collects the ``drake`` logger's WARNING lines in the block (a list, filled as they come) and
    keeps them out of the log (unless :data:`ECHO`); other levels pass."""
    import pydrake.common  # noqa: F401  (pydrake's spdlog -> logging hook)

    collector = _Collect()
    logger = logging.getLogger("drake")
    logger.addFilter(collector)
    try:
        yield collector.lines
    finally:
        logger.removeFilter(collector)


_SHORTER = (  # Drake's two commonest phrasings, shortened
    (re.compile(r"^The attribute '(\S+)' found in a '(\S+)' tag is currently unsupported and will be ignored$"),
     r"\2 attribute '\1'"),
    (re.compile(r"^The tag '(\S+)' found as a child of '(\S+)' is currently unsupported and will be ignored$"),
     r"<\1> in <\2>"),
)


def _kind(line: str) -> str:
    text = _PREFIX.sub("", line.strip())
    text = _NAMED.sub(lambda m: f"{m.group(1)} <name> ", text)
    text = text.split(", see https://")[0].rstrip(".")
    for pattern, short in _SHORTER:
        text = pattern.sub(short, text)
    return text


def summarize_parser_warnings(lines, mujoco: bool = False) -> tuple[Counter, list[str]]:
    """(count of each kind of skipped feature, the restored ones' descriptions). A kind is the
    line without its ``file:line:`` prefix and element names; ``mujoco``: a MuJoCo hand that
    :func:`~drake_grasp.hands.make_hand_scene` prepared (its contype/conaffinity and tendon lines
    are what it restores, listed apart)."""
    kinds, restored = Counter(), []
    for line in lines:
        kind = _kind(line)
        fix = next((what for key, what in MJCF_RESTORED if key in line), None) if mujoco else None
        if fix is None:
            kinds[kind] += 1
        elif fix not in restored:
            restored.append(fix)
    return kinds, restored


def _outside_stacklevel() -> int:
    """The ``stacklevel`` of the first frame outside drake_grasp (the user's call)."""
    package, frame, level = os.path.dirname(os.path.abspath(__file__)), sys._getframe(1), 1
    while frame is not None and os.path.dirname(os.path.abspath(frame.f_code.co_filename)) == package:
        frame, level = frame.f_back, level + 1
    return level


_SAID: set = set()  # the ParserWarning texts said in this process (each once: a notebook printed one 8 times)


def warn_parser_summary(lines, source, mujoco: bool = False, key=None) -> None:
    """One :class:`ParserWarning` for the collected ``lines`` of ``source``, at the user's call
    (none if every line is something drake_grasp restores), once per process for the same text
    (close_hand and simulate load the model again; ``scene.parser_warnings`` keeps every line);
    ``key``: the file's full path (two files of one name are two warnings)."""
    kinds, restored = summarize_parser_warnings(lines, mujoco)
    if not kinds:
        return
    parts, total = [f"{kind} (x{n})" if n > 1 else kind for kind, n in kinds.most_common()], sum(kinds.values())
    lines_said = f"{total} line" + ("s" if total != 1 else "")
    if total != len(lines):  # the rest are what drake_grasp restores
        lines_said = f"{total} of {len(lines)} lines; the others are restored"
    text = f"{source}: Drake's parser ignores or changes these model features ({lines_said}): "
    text += "; ".join(parts) + "."
    if restored:
        text += " drake_grasp restores " + " and ".join(restored) + "."
    said = (os.fspath(key) if key is not None else source, text)
    if said in _SAID:
        return
    _SAID.add(said)
    warnings.warn(text + " Every line: scene.parser_warnings.", ParserWarning, stacklevel=_outside_stacklevel())
