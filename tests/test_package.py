"""The package's public surface: every exported name, and the deprecated module aliases."""

import importlib
import sys
import warnings

import pytest

import drake_grasp


def test_every_exported_name_exists():
    missing = [name for name in drake_grasp.__all__ if not hasattr(drake_grasp, name)]
    assert not missing
    assert len(set(drake_grasp.__all__)) == len(drake_grasp.__all__)


@pytest.mark.parametrize("module, names", [
    ("drake_grasp.plant", ["make_grasp_scene", "find_contacts", "grasp_from_plant", "ContactKinematics",
                           "BUILTIN_MODELS", "models_dir", "package_xml_path", "configure_parser"]),
    ("drake_grasp.problems", ["optimize_forces", "ForceProgram", "active_force_closure", "mu_threshold"]),
])
def test_deprecated_aliases_warn_and_still_work(module, names):
    sys.modules.pop(module, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(module)
    assert any(issubclass(w.category, DeprecationWarning) and module in str(w.message) for w in caught)
    for name in names:
        assert getattr(mod, name) is getattr(drake_grasp, name, getattr(mod, name))
