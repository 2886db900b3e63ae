"""The fuzzy-neural controller's sub-controller names and groups (shared by
``fnn.hierarchy``, ``fnn.adaptation``, ``fnn.flight`` and the training tools)."""

from __future__ import annotations

#: sub-controller names, in the order of every array of the hierarchy
POSITION_LOOPS = ("north", "east", "down")
ATTITUDE_LOOPS = ("throttle", "roll", "pitch", "yaw")
LOOPS = POSITION_LOOPS + ATTITUDE_LOOPS
#: the networks are evaluated in three batched groups (slices of LOOPS)
GROUPS = {"position": slice(0, 3), "throttle": slice(3, 4), "rotation": slice(4, 7)}
#: the attitude networks of the on-board loop (``fnn.flight.FnnOnboard``, 250 Hz, no link in
#: its loop): roll, pitch and yaw again, trained on the ``onboard`` teacher of the config
ONBOARD_LOOPS = ("roll", "pitch", "yaw")
ONBOARD_GROUP = "onboard_rotation"

__all__ = ["ATTITUDE_LOOPS", "GROUPS", "LOOPS", "ONBOARD_GROUP", "ONBOARD_LOOPS",
           "POSITION_LOOPS"]
