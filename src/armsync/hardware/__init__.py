"""What real hardware puts between the arms and the laws, as pure functions on records.

:mod:`armsync.hardware.sensors` (joint encoders: quantization, noise, drops, delay,
velocity), :mod:`armsync.hardware.actuators` (drives: rate limit, saturation) and
:mod:`armsync.hardware.link` (the leader-to-follower network link). Their settings are
configuration: :mod:`armsync.config.hardware`.

``armsync.hardware`` held those settings before the layout of folders: their names stay
importable from here for one release, resolved when first used (PEP 562).
"""

from typing import Any

#: The settings classes of the former ``armsync.hardware`` module.
MOVED_NAMES = ("PlantSettings", "SensorSettings", "ActuatorSettings", "SafetySettings",
               "PlantBackend", "VelocitySource")


def __getattr__(name: str) -> Any:
    if name not in MOVED_NAMES:
        raise AttributeError(f"module 'armsync.hardware' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module("armsync.config.hardware"), name)
