"""Leg reference profiles: continuity, end points, and the derivatives they claim."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.ground.mission import Leg
from gcs.ground.trajectory import LegProfile


@pytest.mark.parametrize(("length", "speed", "accel"), [(66.15, 3.5, 1.75), (2.0, 3.5, 1.75),
                                                        (100.0, 15.0, 3.0)])
def test_that_the_profile_starts_and_stops_on_the_leg(length, speed, accel):
    leg = Leg(np.zeros(3), np.array([length, 0.0, -1.0]) * 0 + np.array([length, 0, 0]), speed)
    prof = LegProfile(leg, accel)
    p0, v0, a0 = prof.reference(0.0)
    p1, v1, a1 = prof.reference(prof.duration_s)
    np.testing.assert_allclose(p0, 0.0, atol=1e-12)
    np.testing.assert_allclose(p1, leg.end_ned_m, atol=1e-9)
    assert np.linalg.norm(v0) == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(v1) == pytest.approx(0.0, abs=1e-9)
    assert np.linalg.norm(a0) == pytest.approx(0.0, abs=1e-9)  # zero jerk start: no tilt step


def test_that_velocity_and_acceleration_are_the_derivatives_of_position():
    leg = Leg(np.zeros(3), np.array([0.0, 30.0, 0.0]), 4.0)
    prof = LegProfile(leg, 2.0)
    t = np.linspace(0, prof.duration_s, 4001)
    pos = np.array([prof.reference(x)[0] for x in t])
    vel = np.array([prof.reference(x)[1] for x in t])
    acc = np.array([prof.reference(x)[2] for x in t])
    np.testing.assert_allclose(np.gradient(pos[:, 1], t), vel[:, 1], atol=2e-3)
    np.testing.assert_allclose(np.gradient(vel[:, 1], t), acc[:, 1], atol=5e-3)
    assert vel[:, 1].max() == pytest.approx(4.0, rel=1e-9)
    # the cruise speed is reached after speed / accel seconds, as the mission timing assumes
    assert prof.reference(2.0)[1][1] == pytest.approx(4.0, rel=1e-9)
