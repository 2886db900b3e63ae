"""Enums for the choices that used to be typed out as strings.

They are ``StrEnum``s: a member equals its CLI spelling (``ControlMode.OFFBOARD_MOTORS ==
"offboard-motors"``), so configs, JSON and the command line keep their words, while code
compares against members instead of hand-typed strings.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum


class ControlMode(StrEnum):
    """What the ground station commands over the link."""

    #: four motor voltages at 50 Hz (the seed's chapter 8.6 set-up)
    OFFBOARD_MOTORS = "offboard-motors"
    #: attitude and thrust; the vehicle's on-board attitude loop closes the inner loops
    OFFBOARD_ATTITUDE = "offboard-attitude"


class ControllerName(StrEnum):
    """The ground station's flight controllers."""

    PID = "pid"
    #: the same PID cascade, its gains found by the closed-loop tuner (``configs/controllers/
    #: pid-tuned.yaml``, ``gcs train``)
    PID_TUNED = "pid-tuned"
    #: the imitation target of the fuzzy-neural networks (``fnn.hierarchy.TeacherLaws``) flown
    #: directly
    TEACHER = "teacher"
    FNN = "fnn"
    FNN_STATIC = "fnn-static"


class OnboardName(StrEnum):
    """The vehicle's on-board loops (``auto``: the FNN's when the ground flies an FNN)."""

    AUTO = "auto"
    PID = "pid"
    FNN = "fnn"


class PlantModel(StrEnum):
    """The plant's equations of motion."""

    THESIS = "thesis"
    FULL = "full"


class Phase(IntEnum):
    """Phases of a flight, in the order they happen."""

    CONNECT = 0
    ARM = 1
    TAKEOFF = 2
    HOVER_SETTLE = 3
    LEG = 4
    HOLD = 5
    LAND = 6
    DONE = 7

    @classmethod
    def parse(cls, value: object) -> Phase:
        if isinstance(value, str):
            text = value.strip()
            return cls(int(text)) if text.lstrip("-").isdigit() else cls[text.upper()]
        return cls(int(value))  # type: ignore[call-overload]


def choices(enum: type[StrEnum]) -> str:
    """``a, b or c``: an enum's spellings for error messages."""
    words = [m.value for m in enum]
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " or " + words[-1]
