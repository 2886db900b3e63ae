"""Issue 12 fuzz: >= 10 000 well-formed frames (valid CRC, packed by pymavlink) of every message
kind the vehicle handles, with hostile field values (NaN, +-inf, +-3.4e38, denormals, integer
extremes, real parameter names with absurd values), into an armed, flying vehicle.  Afterwards:
no NaN in any telemetry, every parameter finite, in its range and inside the model's region,
and the vehicle answering."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as ref
from vehicle_client import LockstepGcs, make_vehicle

from sitl_plant.firmware.ranges import vehicle_problem

FRAMES = 10_400
FLOATS = [math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e-45, 0.0, -0.0, 1.0, -1.0, 1e6]
INT_RANGES = {"B": (0, 255), "b": (-128, 127), "H": (0, 65535), "h": (-32768, 32767),
              "I": (0, 2**32 - 1), "i": (-2**31, 2**31 - 1), "Q": (0, 2**64 - 1),
              "q": (-2**63, 2**63 - 1)}


def _value(rng, fmt: str, length: int, name: str, names: list[str]):
    if fmt == "c" or fmt.endswith("s") or fmt == "char":
        if name == "param_id" and rng.random() < 0.8:
            return names[rng.integers(len(names))].encode()
        return bytes(rng.integers(0, 256, rng.integers(0, 17), dtype=np.uint8))
    if fmt in ("f", "d"):
        pick = lambda: (FLOATS[rng.integers(len(FLOATS))] if rng.random() < 0.7  # noqa: E731
                        else float(rng.normal(0, 10 ** rng.integers(0, 12))))
    else:
        lo, hi = INT_RANGES[fmt]
        pick = lambda: int(rng.choice([lo, hi, 0, 1])) if rng.random() < 0.6 else \
            int(rng.integers(max(lo, -2**62), min(hi, 2**62)))  # noqa: E731
    return [pick() for _ in range(length)] if length > 1 else pick()


def _hostile(rng, cls, names: list[str]):
    fields = {}
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    for name, fmt in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        length = lengths[name]
        if name in ("target_system", "target_component") and rng.random() < 0.9:
            fields[name] = 1 if name == "target_system" else int(rng.choice([0, 1]))
            continue
        code = {"float": "f", "double": "d", "uint8_t": "B", "int8_t": "b", "uint16_t": "H",
                "int16_t": "h", "uint32_t": "I", "int32_t": "i", "uint64_t": "Q",
                "int64_t": "q", "char": "char", "uint8_t_mavlink_version": "B"}[fmt]
        fields[name] = _value(rng, code, length if fmt != "char" else 1, name, names)
        if fmt == "char":
            fields[name] = fields[name][:length]
    return cls(**fields)


def test_that_hostile_well_formed_frames_of_every_handled_kind_leave_the_vehicle_sane():
    v = make_vehicle()
    g = LockstepGcs(v)
    names = list(v.params.names())
    kinds = sorted(v.link._handlers)
    classes = [ref.mavlink_map[ref.__dict__[f"MAVLINK_MSG_ID_{k}"]] for k in kinds]
    rng = np.random.default_rng(12)
    g.run(0.2)
    sent = {}
    packed_failures = 0
    for i in range(FRAMES):
        if i % 400 == 0:  # keep it armed and flying, so setpoints and commands matter
            g.arm()
            g.command(ref.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan)
        cls = classes[i % len(classes)]
        try:
            frame = g.frame(_hostile(rng, cls, names))
        except Exception:  # a value pymavlink refuses to pack: draw again next time
            packed_failures += 1
            continue
        v.handle_frame(frame)
        sent[cls.msgname] = sent.get(cls.msgname, 0) + 1
        if i % 50 == 0:
            g.run(0.02)
    g.run(1.0)
    assert sum(sent.values()) >= 10_000 and set(sent) == set(kinds)
    c = v.counters
    assert c["handler_errors"] == 0
    # the hostile values reached the checks
    assert c["param_rejected"] > 100 and c["invalid_setpoint"] > 100
    assert c["mission_items_refused"] > 0 and c["clamped_setpoint"] > 0
    # no NaN / inf in any telemetry
    for m in g.received:
        for key, val in m.to_dict().items():
            vals = val if isinstance(val, list) else [val]
            assert all(math.isfinite(x) for x in vals if isinstance(x, float)), (m, key)
    assert np.all(np.isfinite(v.plant.x))
    for spec in v.params.specs:
        value = v.params.get(spec.name)
        assert math.isfinite(value) and spec.min_value <= value <= spec.max_value, spec.name
    assert vehicle_problem(v.vehicle_params, v.physics_dt_s, v.tick_s) is None
    (pong,) = g.ping(5)
    assert pong.seq == 5
    (value,) = g.read_param("NAV_ACC_RAD")
    assert math.isfinite(value.param_value)
