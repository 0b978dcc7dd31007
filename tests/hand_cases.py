"""Shared by the third-party-hand tests: the extra's guard and the Shadow hand's tendon ratio."""

import importlib.util

import pytest

R_J0 = 0.00805 / 0.00705  # Shadow's T_FFJ1c: q_J0 = 1.1418 q_J1


def require_hands_extra():
    """Skips the calling test module when the hands extra (trimesh, mujoco, gymnasium-robotics) is missing."""
    for module in ("trimesh", "mujoco", "gymnasium_robotics"):
        if importlib.util.find_spec(module) is None:
            pytest.skip(f"{module} (the hands extra) is not installed", allow_module_level=True)
