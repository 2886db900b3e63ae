"""Issue 12, signing that means something (rows 4 and 6): on a signed vehicle the udpin reply
address moves only on an authenticated frame, and the last timestamps survive a restart, so a
captured frame cannot be replayed after it.  The transport side of row 4 (``peer_filter``) is in
tests/test_transport_exposure.py; here it is the vehicle's wiring, end to end on loopback."""

from __future__ import annotations

import json
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as ref
from vehicle_client import LockstepGcs, make_vehicle

from core.errors import BadInput
from links import mavlink as mv
from links.clock import RealTimeClock
from links.signing_state import MARGIN_TICKS, SigningStateError
from links.transport import open_transport
from sitl_plant.vehicle_runner import VehicleThread, vehicle_peer_filter

KEY = bytes.fromhex("5a" * 32)
ARM = ref.MAV_CMD_COMPONENT_ARM_DISARM


class _Sink:
    def write(self, data) -> None:
        pass


def _signed_mav(key: bytes, sysid: int = 255) -> ref.MAVLink:
    mav = ref.MAVLink(_Sink(), srcSystem=sysid, srcComponent=190)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = mv.signing_timestamp(time.time())
    return mav


# ---- row 4 ------------------------------------------------------------------------------------
@pytest.mark.realtime
def test_row4_a_stranger_without_the_key_cannot_take_a_signed_vehicles_telemetry():
    v = make_vehicle(controller=False, signing_key=KEY)
    with open_transport("udpin:127.0.0.1:0", peer_filter=vehicle_peer_filter(KEY)) as tr:
        port = tr.local_address[1]
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        gcs.bind(("127.0.0.1", 0))
        gcs.setblocking(False)
        bad = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        bad.bind(("127.0.0.1", 0))
        bad.setblocking(False)
        mav = _signed_mav(KEY)
        captured = None
        counts = {"gcs": 0, "stranger": 0}
        try:
            with VehicleThread(v, [tr], RealTimeClock()):
                t0 = time.monotonic()
                k = 0
                while time.monotonic() - t0 < 3.0:
                    if k % 4 == 0:  # the GCS: a signed heartbeat at 5 Hz
                        f = mav.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(mav)
                        captured = captured or f
                        gcs.sendto(f, ("127.0.0.1", port))
                    # the stranger: one junk byte, and the GCS's own captured frame, replayed
                    bad.sendto(b"\x00", ("127.0.0.1", port))
                    if captured is not None:
                        bad.sendto(captured, ("127.0.0.1", port))
                    time.sleep(0.05)
                    k += 1
                    for name, s in (("gcs", gcs), ("stranger", bad)):
                        while True:
                            try:
                                counts[name] += len(s.recv(65535)) > 0
                            except BlockingIOError:
                                break
        finally:
            gcs.close()
            bad.close()
        assert counts["stranger"] == 0
        assert counts["gcs"] > 100 * 2.5  # ~190 msgs/s at the default rates
        assert tr.unauthenticated_datagrams > 50


def test_row4_the_peer_filter_accepts_only_fresh_frames_signed_with_the_key():
    f = mv.SignedPeerFilter(KEY)
    mav = _signed_mav(KEY)
    frame = mav.ping_encode(1, 0, 0, 0).pack(mav)
    other = _signed_mav(bytes(32))
    assert not f(b"\x00") and not f(other.ping_encode(1, 0, 0, 0).pack(other))
    unsigned = ref.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    assert not f(unsigned.ping_encode(1, 0, 0, 0).pack(unsigned))
    assert f(frame) and not f(frame)  # once; its replay does not move the peer
    assert f(mav.ping_encode(2, 1, 0, 0).pack(mav))


# ---- row 6 ------------------------------------------------------------------------------------
def _arm_frame(g: LockstepGcs) -> bytes:
    return g.frame(g.mav.command_long_encode(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))


def test_row6_a_signed_arm_replayed_after_a_restart_is_refused(tmp_path):
    state = tmp_path / "signing.json"
    v = make_vehicle(signing_key=KEY, signing_state_path=str(state))
    g = LockstepGcs(v, key=KEY)
    g.mav.signing.timestamp = mv.signing_timestamp(time.time())
    captured = _arm_frame(g)
    v.handle_frame(captured)
    assert v.armed
    assert json.loads(state.read_text())["streams"]  # written before the frame was accepted
    # the vehicle restarts; the captured ARM is replayed
    v2 = make_vehicle(signing_key=KEY, signing_state_path=str(state))
    v2.handle_frame(captured)
    assert not v2.armed and v2.codec.counters["replayed"] == 1
    # the GCS's next frames (its clock moved on) are accepted
    g2 = LockstepGcs(v2, key=KEY)
    g2.mav.signing.timestamp = g.mav.signing.timestamp + MARGIN_TICKS + 1
    v2.handle_frame(_arm_frame(g2))
    assert v2.armed
    # without a state file (the old behaviour) the same replay arms a restarted vehicle
    v3 = make_vehicle(signing_key=KEY)
    v3.handle_frame(captured)
    assert v3.armed


def test_row6_a_corrupt_signing_state_file_is_an_error_naming_it(tmp_path):
    state = tmp_path / "signing.json"
    state.write_text("{not json")
    with pytest.raises(SigningStateError, match="signing.json") as e:
        make_vehicle(signing_key=KEY, signing_state_path=str(state))
    assert isinstance(e.value, BadInput)
    state.write_text(json.dumps({"version": 1, "own": 0, "streams": [[0, 999, 0, 5]]}))
    with pytest.raises(SigningStateError):
        make_vehicle(signing_key=KEY, signing_state_path=str(state))
