"""Control laws: leader tracker, virtual manipulator, follower synchronization law."""

from armsync.control.follower import FollowerOutput, follower_torque
from armsync.control.leader import leader_torque
from armsync.control.virtual import VirtualOutput, virtual_manipulator

__all__ = ["FollowerOutput", "VirtualOutput", "follower_torque", "leader_torque",
           "virtual_manipulator"]
