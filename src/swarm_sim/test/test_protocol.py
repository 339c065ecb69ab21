"""Radio protocol v1: known byte vectors, round trips, receiver bookkeeping.

Expected bytes are written out by hand from docs/radio-protocol.md; the CRC is checked against
the published CRC-16/CCITT-FALSE check value and a bit-by-bit reference written here; COBS
against the worked examples of Cheshire & Baker's scheme (as listed on Wikipedia).
"""

import math

import numpy as np
import pytest

from swarm_sim.core import protocol as P


def crc16_bitwise(data: bytes) -> int:
    """CRC-16/CCITT-FALSE computed the slow way, independently of binascii."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def test_crc_check_value_and_reference():
    assert P.crc16_ccitt(b'123456789') == 0x29B1          # the catalogue's check value
    rng = np.random.default_rng(1)
    for n in (0, 1, 7, 32, 45):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert P.crc16_ccitt(data) == crc16_bitwise(data)


R = bytes(range(1, 255))   # 01..FE


@pytest.mark.parametrize('raw, enc', [
    (b'\x00', b'\x01\x01'),
    (b'\x00\x00', b'\x01\x01\x01'),
    (b'\x00\x11\x00', b'\x01\x02\x11\x01'),
    (b'\x11\x22\x00\x33', b'\x03\x11\x22\x02\x33'),
    (b'\x11\x22\x33\x44', b'\x05\x11\x22\x33\x44'),
    (b'\x11\x00\x00\x00', b'\x02\x11\x01\x01\x01'),
    (R, b'\xff' + R),
    (b'\x00' + R, b'\x01\xff' + R),
    (R + b'\xff', b'\xff' + R + b'\x02\xff'),
    (bytes(range(2, 256)) + b'\x00', b'\xff' + bytes(range(2, 256)) + b'\x01\x01'),
    (bytes(range(3, 256)) + b'\x00\x01', b'\xfe' + bytes(range(3, 256)) + b'\x02\x01'),
])
def test_cobs_worked_examples(raw, enc):
    assert P.cobs_encode(raw) == enc
    assert P.cobs_decode(enc) == raw


@pytest.mark.parametrize('bad', [b'', b'\x00', b'\x05\x11\x22', b'\x03\x11\x00'])
def test_cobs_rejects_malformed(bad):
    with pytest.raises(P.ProtocolError) as e:
        P.cobs_decode(bad)
    assert e.value.reason == 'cobs'


def test_wheel_cmd_bytes_by_hand():
    # v = 0.05 m/s = 500 x 0.1 mm/s, omega = -1 rad/s = -1000 mrad/s, timeout 1000 ms
    msg = P.WheelCmd(robot_id=3, seq=258, v=500, omega=-1000, timeout_ms=1000)
    want = bytes.fromhex('18 03 0201 f401 18fc e803')
    assert P.encode_payload(msg) == want
    assert P.decode_payload(want) == msg
    assert msg.v_mps == pytest.approx(0.05)
    assert msg.omega_rad_s == pytest.approx(-1.0)


def test_accel_mag_full_payload_is_32_bytes_by_hand():
    msg = P.AccelMag(robot_id=1, seq=0xABCD, tick=0x0102, mag=tuple(range(16384, 16397)))
    b = P.encode_payload(msg)
    assert len(b) == 32                                   # 4 header + 2 tick + 13 x 2
    assert b[:6] == bytes.fromhex('11 01 cdab 0201')
    assert b[6:8] == (16384).to_bytes(2, 'little')
    assert b[-2:] == (16396).to_bytes(2, 'little')
    assert P.decode_payload(b) == msg
    with pytest.raises(ValueError, match=r'len\(mag\)=14 is out of range'):
        P.AccelMag(1, 0, 0, tuple(range(14)))


def test_tof_and_xyz_bytes_by_hand():
    tof = P.Tof(robot_id=5, seq=1, tick=7, range_mm=(80, 0xFFFF, 1000))
    assert P.encode_payload(tof) == bytes.fromhex('13 05 0100 0700 5000 ffff e803')
    xyz = P.AccelXyz(robot_id=2, seq=0, tick=0, xyz=(1, -1, 16384, 0, 0, -32768))
    assert P.encode_payload(xyz) == bytes.fromhex('12 02 0000 0000 0100 ffff 0040 0000 0000 0080')
    assert len(P.encode_payload(P.AccelXyz(2, 0, 0, (0,) * 12))) == 30


def test_serial_frame_layout_by_hand():
    frame = P.RadioTx(P.Stop(robot_id=1, seq=0))
    body = bytes.fromhex('01 02 1b 01 0000')
    crc = crc16_bitwise(body)
    assert P.encode_body(frame) == body + bytes([crc & 0xFF, crc >> 8])
    wire = P.encode_frame(frame)
    assert wire[0] == 0 and wire[-1] == 0 and 0 not in wire[1:-1]
    assert P.decode_frame(wire[1:-1]) == frame


def test_radio_rx_round_trip_and_direction_check():
    st = P.Status(4, 9, 123456, 3700, P.STATE_RUNNING, P.ACCEL_MAG, P.GATE_ALWAYS, 1, 2, 3,
                  4, 1)
    rx = P.RadioRx(st, gw_us=0xFFFFFFFF, pipe=3, flags=P.RX_FLAG_RPD)
    assert P.decode_frame(P.encode_frame(rx)[1:-1]) == rx
    gs = P.GatewayStatus(1, 2, 3, 4, 5, 6, 7)
    assert P.decode_frame(P.encode_frame(gs)[1:-1]) == gs
    with pytest.raises(ValueError, match='not an uplink type'):
        P.RadioRx(P.Stop(1, 0))
    # a downlink payload smuggled into a radio_rx frame, with a valid CRC
    body = bytes([1, P.K_RADIO_RX]) + bytes(6) + P.encode_payload(P.Stop(1, 0))
    body += P.crc16_ccitt(body).to_bytes(2, 'little')
    with pytest.raises(P.ProtocolError) as e:
        P.decode_frame(P.cobs_encode(body))
    assert e.value.reason == 'payload_direction'


@pytest.mark.parametrize('cls, kw, name', [
    (P.WheelCmd, dict(robot_id=0, seq=0, v=0, omega=0, timeout_ms=0), 'robot_id=0'),
    (P.WheelCmd, dict(robot_id=1, seq=0, v=40000, omega=0, timeout_ms=0), 'v=40000'),
    (P.Ping, dict(robot_id=1, seq=70000, pc_us=0), 'seq=70000'),
    (P.Start, dict(robot_id=1, seq=0, tof_hz=51), 'tof_hz=51'),
    (P.Status, dict(robot_id=1, seq=0, tick=0, battery_mv=0, state=3, accel_mode=0,
                    accel_gate=0, tx_retries=0, tx_failed=0, rx_ok=0, rx_lost=0,
                    fw_version=0), 'state=3'),
])
def test_field_validation_names_field_value_and_range(cls, kw, name):
    with pytest.raises(ValueError, match=rf'{name} is out of range: must be in \['):
        cls(**kw)


@pytest.mark.parametrize('data, reason', [
    (b'\x11\x01\x00', 'payload_length'),                   # shorter than the header
    (bytes([0x21, 1, 0, 0, 0, 0, 1, 0]), 'payload_version'),
    (bytes([0x1F, 1, 0, 0]), 'payload_type'),
    (bytes([0x13, 1, 0, 0, 0, 0, 1, 0]), 'payload_length'),  # tof too short
    (bytes([0x11, 1, 0, 0, 0, 0, 1]), 'payload_length'),     # odd accel_mag body
    (bytes([0x1B, 0, 0, 0]), 'payload_value'),               # stop to robot 0
    (bytes(33), 'payload_length'),
])
def test_payload_rejections(data, reason):
    with pytest.raises(P.ProtocolError) as e:
        P.decode_payload(data)
    assert e.value.reason == reason


def test_decoder_counts_reasons():
    good = P.encode_frame(P.RadioTx(P.Ping(1, 0, 5)))
    flipped = bytearray(good)
    flipped[5] ^= 0x40
    stream = (good + bytes(flipped) + b'\x00\x07\x00' + b'\x00' + b'\x01' * 80 + b'\x00'
              + good)
    dec = P.FrameDecoder()
    out = dec.feed(stream)
    assert [d.error for d in out] == [None, 'crc', 'cobs', 'overlong', None]
    assert dec.stats.frames_ok == 2 and dec.stats.frames_bad == 3
    assert dec.stats.errors['crc'] == 1 and dec.stats.errors['overlong'] == 1


def test_air_time_by_hand():
    # 1 preamble + 5 address + 32 payload + 2 CRC bytes, 9 PCF bits: 329 bits; bare ACK 73 bits
    assert P.packet_bits(32) == 329
    assert P.packet_bits(0) == 73
    assert P.transaction_time_s(32) == pytest.approx(130e-6 + 329 / 250e3 + 130e-6 + 73 / 250e3)
    no_ack = P.AirParams(auto_ack=False)
    assert P.transaction_time_s(10, air=no_ack) == pytest.approx(130e-6 + 153 / 250e3)
    with pytest.raises(ValueError, match='bitrate_bps=300000'):
        P.AirParams(bitrate_bps=300000.0)


def test_unit_conversions():
    assert P.accel_to_counts([9.80665, -19.6133, 100.0]).tolist() == [16384, -32768, 32767]
    assert P.magnitude_counts(np.array([3, 4, 0])) == 5
    assert P.range_to_mm(0.0805) == 80 or P.range_to_mm(0.0805) == 81
    assert P.range_to_mm(math.inf) == P.TOF_NO_TARGET
    assert P.range_to_mm(70.0) == P.TOF_MAX_MM
    assert P.mm_to_range(P.TOF_NO_TARGET) == math.inf
    assert P.quantise_twist(0.05, -4.0) == (500, -4000)
    assert P.quantise_twist(10.0, math.nan) == (32767, 0)


@pytest.mark.parametrize('value, ref, want', [
    (5, 65530, 65541), (65530, 5, -6), (100, 100, 100), (0, 32768, 0), (0, 32769, 65536),
    (3, 2**20 + 1, 2**20 + 3),
])
def test_unwrap_by_hand(value, ref, want):
    assert P.unwrap(value, ref) == want


def test_seq_tracker_by_hand():
    t = P.SeqTracker()
    got = [t.update(s) for s in (65534, 65535, 2, 2, 1, 3)]
    # 65534 first, 65535 in order, 2 skips 0 and 1, 2 again = duplicate, 1 late, 3 in order
    assert got == [(True, 0), (True, 0), (True, 2), (False, 0), (False, 0), (True, 0)]
    assert (t.lost, t.duplicates, t.late, t.received) == (2, 1, 1, 6)
    assert t.count == 65536 + 3
    r = P.SeqTracker(resync_after=3)
    for s in (1000, 1001, 5, 6):
        r.update(s)
    assert r.update(7) == (True, 0) and r.resyncs == 1 and r.update(8) == (True, 0)


def test_robot_clock_min_filter_recovers_offset():
    rng = np.random.default_rng(3)
    clk = P.RobotClock(rate_hz=350.0, window_s=5.0)
    offset = 123.456                      # receiver time of robot tick 0
    for k in range(0, 350 * 4, 13):
        delay = 0.002 + rng.exponential(0.004)
        clk.observe(k + 12, offset + (k + 12) / 350.0 + delay)
    clk.observe(2000, offset + 2000 / 350.0 + 0.002)   # one packet at the minimum delay
    assert clk.to_local(0) == pytest.approx(offset + 0.002, abs=1e-9)
    # unwrapping a 16-bit tick after 100 s of silence, from the elapsed receiver time
    t = offset + 100.0 + 2000 / 350.0
    assert clk.full_tick((2000 + 35000) & 0xFFFF, t) == 2000 + 35000


def test_robot_clock_stamps_never_step_back_more_than_the_slew():
    """Delays jump between 1 ms and 12 ms: the window minimum moves by ms, the stamps of a
    contiguous 13-sample stream move by at most max_slew_s per packet."""
    rng = np.random.default_rng(5)
    clk = P.RobotClock(rate_hz=350.0, window_s=1.0, max_slew_s=1e-4)
    prev_end = None
    worst = 0.0
    for j in range(2000):
        k = 13 * j
        delay = 0.001 + (0.011 if rng.random() < 0.5 or 400 < j < 600 else 0.0)
        clk.observe(k + 12, 50.0 + (k + 12) / 350.0 + delay)
        t_first = clk.to_local(k)
        if prev_end is not None:
            worst = max(worst, prev_end - t_first)
        prev_end = clk.to_local(k + 13)
    assert worst <= 1e-4 + 1e-12
    assert clk.offset == pytest.approx(50.001, abs=1e-4)


def _rx(msg, t_us=0):
    return P.RadioRx(msg, t_us)


def test_endpoint_accel_events_loss_and_link_report():
    ep = P.BridgeEndpoint([1, 2])
    t = 10.0
    events = []
    seqs = [0, 1, 3, 4]                  # accel packet 2 lost
    for s in seqs:
        tick = 1000 + 13 * s
        mag = tuple([16384] * 13)
        events += ep.on_frame(_rx(P.AccelMag(1, s, tick, mag)), t + (tick + 12) / 350.0)
    assert [e.chunk_seq for e in events] == seqs
    e = events[-1]
    assert e.magnitude_only and e.rate_hz == 350.0
    np.testing.assert_allclose(e.az, 9.80665, rtol=1e-6)
    assert not e.ax.any() and not e.ay.any()
    # equal delays: every stamp is exact up to the subtracted air time of a 32-byte packet
    assert e.t_first == pytest.approx(t + (1000 + 52) / 350.0 - P.transaction_time_s(32))
    rep = {r.robot_id: r for r in ep.link_report(20.0)}
    assert rep[1].received == 4 and rep[1].lost == 1 and rep[1].loss == pytest.approx(0.2)
    assert not rep[2].heard and rep[2].age_s == math.inf
    ep.on_frame(_rx(P.AccelMag(1, 5, 1000 + 65, mag)), 21.0)
    assert ep.link_report(21.0)[0].loss == 0.0          # interval since the last report
    assert ep.on_frame(_rx(P.AccelMag(9, 0, 0, (1,))), 21.0) == [] and ep.unknown == 1


def test_endpoint_xyz_tof_heartbeat_status():
    ep = P.BridgeEndpoint([3])
    ev = ep.on_frame(_rx(P.AccelXyz(3, 0, 50, (16384, 0, -16384, 1, 2, 3))), 1.0)
    np.testing.assert_allclose(ev[0].ax, [9.80665, P.ACCEL_LSB_MPS2], rtol=1e-6)
    np.testing.assert_allclose(ev[0].az, [-9.80665, 3 * P.ACCEL_LSB_MPS2], rtol=1e-6)
    assert not ev[0].magnitude_only
    ev = ep.on_frame(_rx(P.Tof(3, 0, 51, (80, 0xFFFF, 1000))), 1.0)
    assert ev[0].ranges_m == (0.08, math.inf, 1.0)
    # ping sent at 5.000 s, answered after 3 ms held on the robot, heard at 5.020 s
    ping = ep.ping(3, 5.0).message
    assert ping.pc_us == 5_000_000
    ep.on_frame(_rx(P.Heartbeat(3, 0, 60, ping.pc_us, 3000)), 5.020)
    assert ep.link_report(5.1)[0].rtt_ms == pytest.approx(17.0)
    st = P.Status(3, 0, 70, 3800, P.STATE_RUNNING, 1, 0, 0, 0, 0, 0, 1)
    ev = ep.on_frame(_rx(st), 5.2)
    assert ev[0].status == st and ep.link_report(5.2)[0].state == P.STATE_RUNNING


def test_endpoint_detects_robot_restart():
    ep = P.BridgeEndpoint([1])
    st = P.Status(1, 40, 350 * 600, 3800, 1, 1, 0, 0, 0, 0, 0, 1)
    ep.on_frame(_rx(st), 100.0)
    ep.on_frame(_rx(P.AccelMag(1, 500, (350 * 600 + 10) & 0xFFFF, (1,))), 100.1)
    # the robot reboots: its tick counter and its sequence numbers start again
    ep.on_frame(_rx(P.Status(1, 0, 35, 3800, 0, 0, 0, 0, 0, 0, 0, 1)), 101.0)
    ev = ep.on_frame(_rx(P.AccelMag(1, 0, 40, (1,))), 101.1)
    link = ep.links[1]
    assert link.restarts == 1 and link.lost == 0 and ev[0].chunk_seq == 0


def test_endpoint_downlink_frames_count_per_type():
    ep = P.BridgeEndpoint([1])
    a = ep.wheel(1, 0.05, 1.0).message
    b = ep.wheel(1, -0.02, 0.0, timeout_s=0.5).message
    s = ep.start(1, P.ACCEL_XYZ).message
    assert (a.seq, b.seq, s.seq) == (0, 1, 0)
    assert (a.v, a.omega, a.timeout_ms) == (500, 1000, 1000)
    assert (b.v, b.timeout_ms) == (-200, 500)
    assert ep.stop(1).message == P.Stop(1, 0)


def test_bridge_params_validation():
    assert P.BridgeParams().robot_ids == [1, 2, 3, 4, 5]
    with pytest.raises(ValueError, match=r"accel_mode='raw' is not allowed: must be one of"):
        P.BridgeParams(accel_mode='raw')
    with pytest.raises(ValueError, match=r'tof_hz=60 is out of range: must be in \[0, 50\]'):
        P.BridgeParams(tof_hz=60)
    with pytest.raises(ValueError, match=r'lost_after_s=0.5 is out of range'):
        P.BridgeParams(silent_after_s=1.0, lost_after_s=0.5)
    with pytest.raises(ValueError, match=r'cmd_refresh_hz=1.0 is out of range: with '
                                         r'deadman_ms=1000 it must be >= 2'):
        P.BridgeParams(cmd_refresh_hz=1.0)
    P.BridgeParams(cmd_refresh_hz=0.0, deadman_ms=0)


def test_command_hold_refresh_and_timeout():
    h = P.CommandHold([1, 2], refresh_hz=5.0, timeout_s=1.0)
    assert h.due(0.0) == []
    h.set(1, 0.05, 0.5, 0.0)
    assert h.due(0.0) == [(1, 0.05, 0.5)]
    assert h.due(0.1) == []                          # next refresh at 0.2
    assert h.due(0.2) == [(1, 0.05, 0.5)]
    assert h.due(1.2) == [(1, 0.0, 0.0)] and h.timeouts == 1   # 1.2 s after the last set
    assert h.due(1.4) == [(1, 0.0, 0.0)] and h.timeouts == 1
    h.set(2, -0.01, 0.0, 1.5)
    h.resend_all(1.5)
    assert h.due(1.5) == [(1, 0.0, 0.0), (2, -0.01, 0.0)]
    never = P.CommandHold([1], refresh_hz=0.0)
    never.set(1, 0.1, 0.0, 0.0)
    assert never.due(0.0) == [(1, 0.1, 0.0)] and never.due(100.0) == []


def test_link_levels():
    base = dict(robot_id=1, heard=True, age_s=0.1, received=10, lost=0, loss=0.0,
                loss_total=0.0, rtt_ms=5.0, delay_p50_ms=1.0, delay_p99_ms=2.0, restarts=0,
                state=1)
    lvl = lambda **kw: P.link_level(P.LinkReport(**{**base, **kw}), 1.0, 5.0)  # noqa: E731
    assert lvl() == (P.LEVEL_OK, 'ok')
    assert lvl(age_s=2.0) == (P.LEVEL_WARN, 'silent for 2.0 s')
    assert lvl(age_s=6.0) == (P.LEVEL_ERROR, 'lost: silent for 6.0 s')
    assert lvl(heard=False, age_s=math.inf) == (P.LEVEL_ERROR, 'never heard')
    assert lvl(loss=0.5) == (P.LEVEL_WARN, 'loss 50 %')
    assert lvl(loss=math.nan) == (P.LEVEL_OK, 'ok')


def test_starts_due_until_the_robot_reports_running():
    ep = P.BridgeEndpoint([1, 2])
    assert ep.starts_due(0.0) == [1, 2]
    assert ep.starts_due(0.5) == []
    assert ep.starts_due(1.0) == [1, 2]              # no status yet: assume idle
    ep.on_frame(_rx(P.Status(1, 0, 10, 3800, P.STATE_RUNNING, 1, 0, 0, 0, 0, 0, 1)), 1.1)
    assert ep.starts_due(2.5) == [2]
    ep.forget_starts()
    assert ep.starts_due(2.6) == [1, 2]
