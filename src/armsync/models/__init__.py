"""Arm models: kinematics and joint-space dynamics behind one interface."""

from armsync.models.base import ArmModel, coordinate_groups
from armsync.models.planar2 import Planar2

__all__ = ["ArmModel", "Planar2", "coordinate_groups"]
