"""The robot layer: a policy decided from what a robot observes (`Navigator`), its frames, and
the simulator seen as a robot's senses (`elevnav.robot.sim`)."""

from __future__ import annotations

from elevnav.robot.frames import DoorPose
from elevnav.robot.navigator import PEOPLE_COLUMNS, STATUSES, Command, Navigator

__all__ = ["Command", "DoorPose", "Navigator", "PEOPLE_COLUMNS", "STATUSES"]
