"""Arm models: kinematics and joint-space dynamics behind one interface."""

from armsync.models.base import ArmModel
from armsync.models.planar2 import Planar2

__all__ = ["ArmModel", "Planar2"]
