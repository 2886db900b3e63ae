"""A Fleet steps N vehicles' physics in one batched kernel call per tick; each vehicle evolves
exactly as it does alone (same config, same seed), whatever N."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ref
from vehicle_client import LockstepGcs, make_vehicle

from sitl_plant.errors import PlantConfigError
from sitl_plant.fleet import Fleet

NAN = float("nan")


def _fly(vehicles, step):
    """Arm each vehicle, take off, and advance with ``step`` (a fleet's or a vehicle's)."""
    gcs = [LockstepGcs(v, target=v.config.system_id) for v in vehicles]
    for g in gcs:
        g.run(0.0)
    step(0.2)
    for g in gcs:
        g.send(g.mav.command_long_encode(g.target, 1, ref.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                         1, 0, 0, 0, 0, 0, 0))
    step(0.1)
    for g in gcs:  # a take-off altitude of its own: 0.5 m + sysid
        alt = 0.5 + g.target + vehicles[0].config.home_alt_m
        g.send(g.mav.command_long_encode(g.target, 1, ref.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0,
                                         0, 0, alt))
    step(3.0)
    for g in gcs:
        g.collect()
    return gcs


def test_that_fleet_vehicles_evolve_bit_for_bit_as_they_do_alone():
    kw = [dict(system_id=1), dict(system_id=2, start_east_m=3.0),
          dict(system_id=3, start_north_m=-2.0, model="full")]
    fleet = Fleet([make_vehicle(**k) for k in kw])
    _fly(fleet.vehicles, fleet.advance)
    for k, fv in zip(kw, fleet, strict=True):
        solo = make_vehicle(**k)
        _fly([solo], solo.advance)
        assert solo.t_s == fv.t_s
        np.testing.assert_array_equal(fv.plant.x, solo.plant.x)
        np.testing.assert_array_equal(fv.imu_reading.gyro_frd_rad_s,
                                      solo.imu_reading.gyro_frd_rad_s)
        assert fv.armed and fv.truth().position_ned_m[2] < -1.0  # it did fly
    # they flew different flights (different take-off altitudes and starts)
    assert fleet[0].truth().position_ned_m[2] != fleet[1].truth().position_ned_m[2]
    assert fleet[1].truth().position_ned_m[1] == pytest.approx(3.0, abs=0.1)


def test_that_each_fleet_vehicle_answers_as_its_own_sysid():
    fleet = Fleet([make_vehicle(system_id=s) for s in (4, 7)])
    fleet.advance(1.0)
    for v in fleet:
        hb = [m for m in LockstepGcs(v).mav.parse_buffer(b"".join(v.outgoing())) or []
              if m.get_type() == "HEARTBEAT"]
        assert hb and {m.get_srcSystem() for m in hb} == {v.config.system_id}
    assert fleet.by_sysid(7) is fleet[1]


@pytest.mark.parametrize(("kw", "field"), [
    ([dict(system_id=1), dict(system_id=1)], "system_id"),
    ([dict(system_id=1), dict(system_id=2, model="thesis")], "model"),
    ([dict(system_id=1), dict(system_id=2, onboard_rate_hz=100.0)], "physics_rate_hz"),
])
def test_that_a_fleet_refuses_vehicles_it_cannot_batch(kw, field):
    with pytest.raises(PlantConfigError) as err:
        Fleet([make_vehicle(**k) for k in kw])
    assert err.value.args and field in str(err.value) + str(getattr(err.value, "field", ""))
