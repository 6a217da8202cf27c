"""The URDF arms known by a short name: those shipped by ``example-robot-data``.

A scenario's ``urdf = "ur5"`` resolves here; any other value is a path to a URDF file.
"""

from __future__ import annotations

from pathlib import Path


def robots_dir() -> Path:
    """Folder of the URDFs shipped by the ``example-robot-data`` package."""
    import cmeel  # ships with example-robot-data's dependencies

    return Path(cmeel.__path__[0]).parent / "cmeel.prefix" / "share" / "example-robot-data" \
        / "robots"


#: Short names of the example-robot-data arms usable here, to their URDF files.
ROBOTS = {
    "ur3": "ur_description/urdf/ur3_robot.urdf",  # ur3.urdf in the package is an empty stub
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "panda": "panda_description/urdf/panda.urdf",  # 7 joints + 2 fingers (lock those)
    "so101": "so_arm_description/urdf/so101.urdf",  # 5 joints + gripper (lock that)
}


def resolve_urdf(urdf: str) -> Path:
    """A short robot name of :data:`ROBOTS` or a path, as an existing URDF file."""
    if urdf in ROBOTS:
        path = robots_dir() / ROBOTS[urdf]
    else:
        path = Path(urdf).expanduser()
    if not path.is_file():
        raise ValueError(f"urdf: {urdf!r} is neither one of {', '.join(ROBOTS)} nor a file")
    return path
