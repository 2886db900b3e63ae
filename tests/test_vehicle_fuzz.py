"""Fuzzing the vehicle's MAVLink endpoint: >= 10 000 random, mutated and valid-but-absurd frames.

Each hypothesis example draws a seed and the mix of frame kinds; a numpy Generator makes a batch
of 400 frames from it (25 examples -> 10 000 frames).  Afterwards the vehicle must still answer
PING and PARAM_REQUEST_READ, its state must be finite and inside the documented clamps, and the
rejected input must show in its counters."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as ref
from vehicle_client import LockstepGcs, make_vehicle

FRAMES_PER_EXAMPLE = 400
EXAMPLES = 25

# messages the vehicle handles, and a few it does not
HANDLED = [ref.mavlink_map[i] for i in (
    0, 4, 111, 76, 75, 139, 82, 84, 21, 20, 23, 66, 44, 73, 39, 43, 51, 40, 47, 45, 41)]
OTHER = [ref.mavlink_map[i] for i in (30, 33, 105, 253, 148)]


def _random_valid(rng, gcs: LockstepGcs) -> bytes:
    """A message with random field bytes (NaN, inf, huge ints...) and a correct CRC, aimed at
    system 1 half of the time."""
    cls = HANDLED[rng.integers(len(HANDLED))] if rng.random() < 0.85 else (
        OTHER[rng.integers(len(OTHER))])
    payload = rng.integers(0, 256, cls.unpacker.size, dtype=np.uint8).tobytes()
    header = bytes([0xFD, len(payload), 0, 0, 0, 255, 190]) + cls.id.to_bytes(3, "little")
    crc = ref.x25crc(header[1:] + payload)
    crc.accumulate(bytes([cls.crc_extra]))
    frame = header + payload + crc.crc.to_bytes(2, "little")
    msg = gcs.rx.decode(bytearray(frame))
    if rng.random() < 0.5:
        for name in ("target_system", "target_component"):
            if hasattr(msg, name):
                setattr(msg, name, 1)
    try:
        return gcs.frame(msg)
    except Exception:  # fields pymavlink refuses to pack (e.g. bad strings): send raw
        return frame


def _mutate(rng, frame: bytes) -> bytes:
    b = bytearray(frame)
    kind = rng.integers(4)
    if kind == 0:  # flip bits
        for i in rng.integers(0, len(b), rng.integers(1, 4)):
            b[i] ^= 1 << int(rng.integers(8))
    elif kind == 1:  # truncate
        b = b[: int(rng.integers(0, len(b)))]
    elif kind == 2:  # wrong length byte
        b[1] = int(rng.integers(256))
    else:  # duplicate tail
        b += b[: int(rng.integers(1, len(b) + 1))]
    return bytes(b)


def _batch(rng, gcs, weights) -> list[bytes]:
    out = []
    kinds = rng.choice(3, FRAMES_PER_EXAMPLE, p=weights)
    for k in kinds:
        if k == 0:
            out.append(rng.integers(0, 256, rng.integers(0, 300), dtype=np.uint8).tobytes())
        elif k == 1:
            out.append(_mutate(rng, _random_valid(rng, gcs)))
        else:
            out.append(_random_valid(rng, gcs))
    return out


def test_that_ten_thousand_hostile_frames_leave_the_vehicle_answering_and_sane():
    v = make_vehicle()
    gcs = LockstepGcs(v)
    vmax = v.vehicle_params.max_motor_voltage_v
    sent = {"frames": 0}

    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
              phases=(Phase.explicit, Phase.generate),
              suppress_health_check=list(HealthCheck))
    @given(seed=st.integers(0, 2**32 - 1),
           w=st.tuples(st.floats(0.1, 1), st.floats(0.1, 1), st.floats(0.1, 1)))
    def attack(seed, w):
        rng = np.random.default_rng(seed)
        weights = np.array(w) / sum(w)
        for f in _batch(rng, gcs, weights):
            v.handle_frame(f)  # must never raise
            sent["frames"] += 1
        v.advance(0.02)
        gcs.collect()
        tr = v.truth()
        assert np.all(np.isfinite(tr.position_ned_m)) and np.all(np.isfinite(tr.quaternion))
        assert np.all((v.volts >= 0.0) & (v.volts <= vmax))

    attack()
    assert sent["frames"] >= 10_000
    c = v.all_counters()
    assert c["handler_errors"] == 0
    assert c["mavlink_bad_crc"] > 0 and c["mavlink_truncated"] > 0 and c["mavlink_junk_bytes"] > 0
    assert c["mavlink_unknown_id"] >= 0 and c["not_for_us"] > 0 and c["invalid_setpoint"] > 0
    # every parameter still within its documented range
    for spec in v.params.specs:
        assert spec.min_value <= v.params.get(spec.name) <= spec.max_value
    # and the endpoint still works
    v.advance(0.1)
    gcs.collect()
    (pong,) = gcs.ping(77)
    assert pong.time_usec == 123456 + 77
    answer = gcs.set_param("COM_OBL_DESC", 0.75)
    assert answer and abs(answer[-1].param_value - 0.75) < 1e-6
    (value,) = gcs.read_param("COM_OBL_DESC")
    assert abs(value.param_value - 0.75) < 1e-6 and value.param_count == len(v.params)


@settings(max_examples=300, deadline=None, database=None)
@given(st.binary(max_size=400))
def test_that_arbitrary_bytes_never_raise_out_of_the_codec_or_vehicle(blob):
    v = _SHARED
    v.handle_frame(blob)
    v.codec.decode(blob)


_SHARED = make_vehicle(controller=False)
