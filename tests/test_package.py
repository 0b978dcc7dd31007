"""The package's public surface: every exported name, and the deprecated module aliases."""

import importlib
import subprocess
import sys
import warnings

import pytest

import drake_grasp


def test_every_exported_name_exists():
    missing = [name for name in drake_grasp.__all__ if not hasattr(drake_grasp, name)]
    assert not missing
    assert len(set(drake_grasp.__all__)) == len(drake_grasp.__all__)


def test_exports_are_the_defining_modules_objects_loaded_on_first_use():
    assert set(drake_grasp._MODULE_OF) == set(drake_grasp.__all__)
    for name, module in drake_grasp._MODULE_OF.items():
        assert getattr(drake_grasp, name) is getattr(importlib.import_module(f"drake_grasp.{module}"), name)
    assert set(drake_grasp.__all__) <= set(dir(drake_grasp))
    with pytest.raises(AttributeError, match="no_such_name"):
        drake_grasp.no_such_name  # noqa: B018
    assert drake_grasp.regulation is importlib.import_module("drake_grasp.regulation")  # submodules too


def test_a_batch_worker_imports_only_what_batch_needs():
    # What a spawned worker of evaluate_grasps imports (it unpickles drake_grasp.batch's chunk
    # function): not the controller, the plant code or pydrake's systems framework.
    code = ("import sys, drake_grasp.batch; print(sorted(m for m in sys.modules if m.startswith("
            "('drake_grasp.controller', 'drake_grasp.scene', 'drake_grasp.simulation', 'pydrake.systems', "
            "'pydrake.multibody'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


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
