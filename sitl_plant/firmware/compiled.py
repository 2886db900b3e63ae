"""The compiled tick's state with the Python objects' interface (``CompiledSensing``).

``SensorSuite`` (+ its sensors) and ``OnboardEstimator`` keep their state in Python objects and
advance it in Python, ~50-90 us a tick; ``CompiledSensing`` keeps the same state in one float64
array that ``sitl_plant.tick_kernel.after_physics`` advances in one call (with the state guard
and the truth), and shows it through the attributes the rest of the firmware, the telemetry
and the tests read (``imu_reading``, ``mocap_reading``, ``battery.drawn_mah``,
``estimator.gyro_bias``, ``estimator.health()``, ...).  Readings are built on first access
after each sample.  The Generators are spawned from the vehicle's in ``SENSOR_STREAMS``' order,
as ``SensorSuite`` spawns them, and their normals drawn in the same order: the compiled and the
Python vehicle see the same noise (``tests/test_tick_kernel.py``).
"""

from __future__ import annotations

import math

import numpy as np

from core.estimate import StateEstimate
from core.rotations import quat_to_euler_scalar, quat_to_matrix_normalised
from core.vehicle import VehicleParams
from sitl_plant import native
from sitl_plant import tick_layout as tk
from sitl_plant.firmware.estimation import EstimatorConfig
from sitl_plant.firmware.guard import Envelope
from sitl_plant.firmware.sensing import SENSOR_STREAMS
from sitl_plant.model import Truth
from sitl_plant.sensors import (
    BatteryConfig,
    BatteryReading,
    ImuConfig,
    ImuReading,
    MocapConfig,
    MocapReading,
    MotorSpeedConfig,
    MotorSpeedReading,
    lipo_cell_ocv_v,
)

S, P = tk.S_OFFSETS, tk.P_OFFSETS


class _Sensor:
    def __init__(self, config, rng: np.random.Generator) -> None:
        self.config = config
        self.rate_hz = config.rate_hz
        self._rng = rng


class _Imu(_Sensor):
    def __init__(self, config: ImuConfig, rng: np.random.Generator, s: np.ndarray) -> None:
        super().__init__(config, rng)
        self._s = s

    @property
    def gyro_bias_rad_s(self) -> np.ndarray:
        return self._s[tk.GB:tk.GB + 3].copy()

    @property
    def accel_bias_mps2(self) -> np.ndarray:
        return self._s[tk.AB:tk.AB + 3].copy()


class _Battery(_Sensor):
    """``sitl_plant.sensors.Battery``'s interface over the compiled state."""

    def __init__(self, suite: CompiledSensing, config: BatteryConfig,
                 params: VehicleParams, rng: np.random.Generator) -> None:
        self._suite = suite
        super().__init__(config, rng)
        self.config = config
        self.params = params

    def __setattr__(self, name, value) -> None:
        object.__setattr__(self, name, value)
        if name in ("config", "params") and getattr(self._suite, "battery", None) is self:
            self._suite.load_params()

    @property
    def drawn_mah(self) -> float:
        return float(self._suite.S[tk.BAT_DRAWN])

    @drawn_mah.setter
    def drawn_mah(self, value: float) -> None:
        self._suite.S[tk.BAT_DRAWN] = value

    @property
    def current_a(self) -> float:
        return float(self._suite.S[tk.BAT_I])

    @property
    def state_of_charge(self) -> float:
        return max(0.0, 1.0 - self.drawn_mah / self.config.capacity_mah)

    @property
    def open_circuit_voltage_v(self) -> float:
        return float(self.config.n_cells * lipo_cell_ocv_v(self.state_of_charge))

    @property
    def voltage_v(self) -> float:
        return self.open_circuit_voltage_v - self.config.internal_resistance_ohm * self.current_a


class CompiledEstimator:
    """``OnboardEstimator``'s interface over the compiled state (advanced by the suite)."""

    def __init__(self, config: EstimatorConfig, gravity_mps2: float, s: np.ndarray) -> None:
        self.config = config
        self.gravity_mps2 = float(gravity_mps2)
        self._s = s

    def _vec(self, at: int, n: int) -> np.ndarray:
        return self._s[at:at + n].copy()

    q = property(lambda self: self._vec(tk.E_Q, 4))
    p = property(lambda self: self._vec(tk.E_P, 3))
    v = property(lambda self: self._vec(tk.E_V, 3))
    gyro_bias = property(lambda self: self._vec(tk.E_B, 3))
    rates = property(lambda self: self._vec(tk.E_R, 3))
    motor_speed = property(lambda self: self._vec(tk.E_W, 4))
    position_innovation_m = property(lambda self: float(self._s[tk.E_PI]))
    attitude_innovation_rad = property(lambda self: float(self._s[tk.E_AI]))
    t_s = property(lambda self: float(self._s[tk.E_TS]))

    @property
    def _mocap_t(self) -> float | None:
        return float(self._s[tk.E_MT]) if self._s[tk.E_HAS_MT] else None

    @_mocap_t.setter
    def _mocap_t(self, value: float | None) -> None:
        self._s[tk.E_HAS_MT] = 0.0 if value is None else 1.0
        self._s[tk.E_MT] = 0.0 if value is None else value

    def estimate(self, t_s: float) -> StateEstimate:
        s = self._s
        q = s[tk.E_Q:tk.E_Q + 4].copy()
        w, x, y, z = q.tolist()
        return StateEstimate(t_s=t_s, position_ned_m=s[tk.E_P:tk.E_P + 3].copy(),
                             velocity_ned_mps=s[tk.E_V:tk.E_V + 3].copy(), quaternion=q,
                             euler_rad=np.array(quat_to_euler_scalar(w, x, y, z)),
                             rates_frd_rad_s=s[tk.E_R:tk.E_R + 3].copy(),
                             motor_speed_rad_s=s[tk.E_W:tk.E_W + 4].copy())

    def health(self) -> tuple[bool, float, float]:
        """(position good, position ratio, attitude ratio): ``OnboardEstimator.health``."""
        c = self.config
        pos_ratio = float(self._s[tk.E_PI]) / c.position_gate_m
        att_ratio = float(self._s[tk.E_AI]) / c.attitude_gate_rad
        mt = self._mocap_t
        fresh = mt is not None and self.t_s - mt <= c.timeout_s
        return fresh and pos_ratio < 1.0 and att_ratio < 1.0, pos_ratio, att_ratio


class CompiledSensing:
    """``SensorSuite`` + ``OnboardEstimator`` + guard + truth, one kernel call a tick."""

    def __init__(self, imu: ImuConfig, mocap: MocapConfig, motor: MotorSpeedConfig,
                 battery: BatteryConfig, params: VehicleParams, rng: np.random.Generator,
                 initial_velocity_ned_mps: np.ndarray, estimator: EstimatorConfig,
                 tick_s: float, envelope: Envelope = Envelope()) -> None:
        rngs = dict(zip(SENSOR_STREAMS, rng.spawn(len(SENSOR_STREAMS)), strict=True))
        self._rngs = [rngs[name] for name in SENSOR_STREAMS]
        self.S = np.zeros(tk.S_SIZE)
        self.P = np.zeros(tk.P_SIZE)
        self.NB = np.zeros((len(SENSOR_STREAMS), tk.NB_CAP))
        self.imu = _Imu(imu, rngs["imu"], self.S)
        self.mocap = _Sensor(mocap, rngs["mocap"])
        self.motor_speed_sensor = _Sensor(motor, rngs["motor_speed"])
        self.mocap_velocity_noise_mps = math.sqrt(2.0) * mocap.position_noise_m * mocap.rate_hz
        self._envelope = envelope
        self._tick_s = tick_s
        self._estimator_config = estimator
        self.estimator = CompiledEstimator(estimator, params.gravity_mps2, self.S)
        self.battery = _Battery(self, battery, params, rngs["battery"])
        self._kernel = native.after_physics_kernel()  # ahead of time, or numba's JIT
        self.load_params()
        s = self.S
        s[tk.PREV_VEL:tk.PREV_VEL + 3] = initial_velocity_ned_mps
        s[tk.GB:tk.GB + 3] = imu.gyro_bias_rad_s
        s[tk.AB:tk.AB + 3] = imu.accel_bias_mps2
        s[tk.BAT_DRAWN] = (1.0 - battery.initial_charge_fraction) * battery.capacity_mah
        self.refill()
        self._seqs = [-1.0] * 4
        self._readings: list = [None] * 4
        self._mc_vel: np.ndarray | None = None
        self._mc_vel_seq = -1.0
        self.rotation_of: np.ndarray | None = None

    def load_params(self) -> None:
        """``P`` from the configs and the plant's parameters (again after a change)."""
        p, pp = self.P, self.battery.params
        imu, mocap = self.imu.config, self.mocap.config
        motor, bat = self.motor_speed_sensor.config, self.battery.config
        e, env = self._estimator_config, self._envelope
        lipo_soc, lipo_ocv = tk.lipo_table()
        values = {
            "tick_s": self._tick_s, "g_sensors": pp.gravity_mps2,
            "g_est": self.estimator.gravity_mps2,
            "imu_rate": imu.rate_hz, "gyro_noise": imu.gyro_noise_rad_s,
            "gyro_walk": imu.gyro_bias_walk_rad_s_per_sqrt_s,
            "acc_noise": imu.accel_noise_mps2, "acc_walk": imu.accel_bias_walk_mps2_per_sqrt_s,
            "mc_rate": mocap.rate_hz, "mc_pos_noise": mocap.position_noise_m,
            "mc_att_noise": mocap.attitude_noise_rad,
            "mc_vel_noise": self.mocap_velocity_noise_mps,
            "ms_rate": motor.rate_hz, "ms_noise": motor.noise_rad_s,
            "bat_rate": bat.rate_hz, "bat_cells": bat.n_cells, "bat_capacity": bat.capacity_mah,
            "bat_r_int": bat.internal_resistance_ohm, "bat_noise": bat.voltage_noise_v,
            "vmax": pp.max_motor_voltage_v, "ke": pp.motor_speed_constant_v_s_per_rad,
            "r_motor": pp.motor_resistance_ohm,
            "e_att_gain": e.attitude_gain, "e_bias_gain": e.bias_gain,
            "e_wn": e.position_wn_rad_s, "e_zeta": e.position_zeta,
            "env_pos": env.position_m, "env_speed": env.speed_mps, "env_rate": env.rate_rad_s,
            "env_rotor": env.rotor_speed_factor, "env_qlo": env.quaternion_norm[0],
            "env_qhi": env.quaternion_norm[1], "max_w": pp.max_motor_speed_rad_s,
        }
        for name, value in values.items():
            p[P[name]] = value
        p[tk.SOC0:tk.SOC0 + tk.N_LIPO] = lipo_soc
        p[tk.OCV0:tk.OCV0 + tk.N_LIPO] = lipo_ocv

    def refill(self) -> None:
        """Append a block of draws to every row running low (``BlockNormals``' order)."""
        s, nb = self.S, self.NB
        for row, rng in enumerate(self._rngs):
            i, n = int(s[tk.NB_I + row]), int(s[tk.NB_N + row])
            if n - i >= tk.LOW_WATER:
                continue
            left = n - i
            nb[row, :left] = nb[row, i:n].copy()
            nb[row, left:left + tk.NB_BLOCK] = rng.normal(size=tk.NB_BLOCK)
            s[tk.NB_I + row] = 0
            s[tk.NB_N + row] = left + tk.NB_BLOCK

    def run(self, x: np.ndarray, volts: np.ndarray, t_s: float, mode: int) -> tuple[int, Truth]:
        """One kernel call: (guard code, the truth at ``t_s``; None after a fault)."""
        T = np.empty(tk.T_SIZE)
        code = self._kernel(x, volts, t_s, self.S, self.P, self.NB, T, mode)
        if code & tk.REFILL:
            self.refill()
            code &= ~tk.REFILL
        if code:
            return code, None
        truth = Truth(T[tk.TP:tk.TP + 3], T[tk.TV:tk.TV + 3], T[tk.TQ:tk.TQ + 4],
                      T[tk.TE:tk.TE + 3], T[tk.TR:tk.TR + 3], T[tk.TW:tk.TW + 4])
        self.rotation_of = truth.quaternion
        return 0, truth

    # ---- SensorSuite's interface --------------------------------------------------------------
    def rotation_for(self, quaternion: np.ndarray) -> np.ndarray:
        if quaternion is self.rotation_of:
            return self.S[tk.ROT:tk.ROT + 9].reshape(3, 3).copy()
        return quat_to_matrix_normalised(np.asarray(quaternion, dtype=float))

    @property
    def rotation(self) -> np.ndarray:
        return self.S[tk.ROT:tk.ROT + 9].reshape(3, 3).copy()

    def _reading(self, k: int, seq_at: int, build):
        seq = self.S[seq_at]
        if self._seqs[k] != seq:
            self._readings[k] = build(self.S)
            self._seqs[k] = seq
        return self._readings[k]

    @property
    def imu_reading(self) -> ImuReading:
        return self._reading(0, tk.IMU_SEQ, lambda s: ImuReading(
            float(s[tk.IMU_T]), s[tk.IMU_GYRO:tk.IMU_GYRO + 3].copy(),
            s[tk.IMU_ACC:tk.IMU_ACC + 3].copy()))

    @property
    def mocap_reading(self) -> MocapReading:
        return self._reading(1, tk.MC_SEQ, lambda s: MocapReading(
            float(s[tk.MC_T]), s[tk.MC_POS:tk.MC_POS + 3].copy(), s[tk.MC_Q:tk.MC_Q + 4].copy(),
            s[tk.MC_EUL:tk.MC_EUL + 3].copy()))

    @property
    def motor_speed_reading(self) -> MotorSpeedReading:
        return self._reading(2, tk.MS_SEQ, lambda s: MotorSpeedReading(
            float(s[tk.MS_T]), s[tk.MS_W:tk.MS_W + 4].copy()))

    @property
    def battery_reading(self) -> BatteryReading:
        return self._reading(3, tk.BAT_SEQ, lambda s: BatteryReading(
            float(s[tk.BAT_RT]), float(s[tk.BAT_V]), float(s[tk.BAT_RI]),
            float(s[tk.BAT_PCT])))

    @property
    def mocap_velocity_ned_mps(self) -> np.ndarray:
        seq = self.S[tk.MC_SEQ]
        if self._mc_vel_seq != seq:
            self._mc_vel = self.S[tk.MC_VEL:tk.MC_VEL + 3].copy()
            self._mc_vel_seq = seq
        return self._mc_vel
