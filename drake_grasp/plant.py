"""Deprecated: ``drake_grasp.plant`` was split into :mod:`drake_grasp.scene`,
:mod:`drake_grasp.contacts` and :mod:`drake_grasp.kinematics`; this alias goes in the next release."""

import warnings

from drake_grasp.contacts import Contact, DeclaredContact, find_contacts, grasp_from_plant
from drake_grasp.kinematics import ContactKinematics
from drake_grasp.scene import (
    BUILTIN_MODELS,
    GraspScene,
    configure_parser,
    make_grasp_scene,
    models_dir,
    package_xml_path,
)

warnings.warn(
    "drake_grasp.plant is deprecated; import from drake_grasp.scene, drake_grasp.contacts or "
    "drake_grasp.kinematics (or from drake_grasp)",
    DeprecationWarning,
    stacklevel=2,
)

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
