"""Control laws: leader tracker, virtual manipulator, follower synchronization law.

The follower side is composed once, in :mod:`armsync.control.sync`, and driven through
:class:`armsync.SyncController` or the simulator (issue 24 removed the numpy-only
``follower_torque``, a second assembly of it).
"""

from armsync.control.leader import leader_torque
from armsync.control.virtual import VirtualOutput, virtual_manipulator

__all__ = ["VirtualOutput", "leader_torque", "virtual_manipulator"]
