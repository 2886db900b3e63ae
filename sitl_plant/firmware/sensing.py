"""The vehicle's sensors, fed once per on-board tick from the truth (``SensorSuite``).

Each sensor (``sitl_plant.sensors``) has its own Generator, spawned from the vehicle's in the
fixed order ``SENSOR_STREAMS``, so a vehicle's noise depends on its seed only.  The specific
force is the mean over the tick (delta-v / dt - g, body axes at the tick's end), as an IMU's
delta-velocity output gives it; sensors faster than the on-board rate sample once per tick.
The motion-capture velocity is the truth at the mocap sample plus white noise of what
differencing the noisy positions gives (sqrt 2 * sigma_pos * rate).
"""

from __future__ import annotations

import math

import numpy as np

from core.rotations import quat_to_matrix_normalised
from core.vehicle import VehicleParams
from sitl_plant.model import Truth
from sitl_plant.sensors import (
    Battery,
    BatteryConfig,
    BatteryReading,
    BlockNormals,
    Imu,
    ImuConfig,
    ImuReading,
    Mocap,
    MocapConfig,
    MocapReading,
    MotorSpeedConfig,
    MotorSpeedReading,
    MotorSpeedSensor,
    PlantSample,
)

#: the order in which the sensors' Generators are spawned from the vehicle's
SENSOR_STREAMS = ("imu", "mocap", "mocap_velocity", "motor_speed", "battery")


class SensorSuite:
    """IMU, motion capture (+ its velocity), motor speed and battery, and their latest
    readings (every reading exists from the first ``sample``)."""

    def __init__(self, imu: ImuConfig, mocap: MocapConfig, motor: MotorSpeedConfig,
                 battery: BatteryConfig, params: VehicleParams, rng: np.random.Generator,
                 initial_velocity_ned_mps: np.ndarray) -> None:
        rngs = dict(zip(SENSOR_STREAMS, rng.spawn(len(SENSOR_STREAMS)), strict=True))
        # each Generator is this suite's alone: its normals may be drawn in blocks
        self.imu = Imu(imu, rngs["imu"], block_draws=True)
        self.mocap = Mocap(mocap, rngs["mocap"], block_draws=True)
        self._mocap_velocity_normals = BlockNormals(rngs["mocap_velocity"])
        #: velocity noise of a motion-capture system that differentiates its positions
        self.mocap_velocity_noise_mps = math.sqrt(2.0) * mocap.position_noise_m * mocap.rate_hz
        self.motor_speed_sensor = MotorSpeedSensor(motor, rngs["motor_speed"], block_draws=True)
        self.battery = Battery(battery, params, rngs["battery"], block_draws=True)
        self._prev_vel = np.array(initial_velocity_ned_mps, dtype=float)
        #: the body -> NED rotation of the last sample's truth, and that truth's quaternion
        self.rotation: np.ndarray = np.eye(3)
        self.rotation_of: np.ndarray | None = None
        self.imu_reading: ImuReading
        self.mocap_reading: MocapReading
        self.mocap_velocity_ned_mps = np.zeros(3)
        self.motor_speed_reading: MotorSpeedReading
        self.battery_reading: BatteryReading

    def rotation_for(self, quaternion: np.ndarray) -> np.ndarray:
        """``quat_to_matrix_normalised(quaternion)``, reusing the last sample's when it is that
        truth's."""
        if quaternion is self.rotation_of:
            return self.rotation
        return quat_to_matrix_normalised(np.asarray(quaternion, dtype=float))

    def sample(self, t_s: float, truth: Truth, volts: np.ndarray, tick_s: float,
               gravity_mps2: float) -> None:
        """Feed the sensors the state at the end of a tick of ``tick_s``."""
        vel = np.asarray(truth.velocity_ned_mps, dtype=float)
        acc_ned = (vel - self._prev_vel) / tick_s
        acc_ned[2] -= gravity_mps2
        self._prev_vel = vel
        rot = quat_to_matrix_normalised(truth.quaternion)
        self.rotation, self.rotation_of = rot, truth.quaternion
        f_frd = rot.T @ acc_ned
        sample = PlantSample(t_s, truth, f_frd, volts)
        r = self.imu.update(sample)
        if r is not None:
            self.imu_reading = r
        r = self.mocap.update(sample)
        if r is not None:
            self.mocap_reading = r
            self.mocap_velocity_ned_mps = vel.copy()
            if self.mocap_velocity_noise_mps > 0:
                self.mocap_velocity_ned_mps += (self.mocap_velocity_noise_mps
                                                * self._mocap_velocity_normals.take(3))
        r = self.motor_speed_sensor.update(sample)
        if r is not None:
            self.motor_speed_reading = r
        r = self.battery.update(sample)
        if r is not None:
            self.battery_reading = r
