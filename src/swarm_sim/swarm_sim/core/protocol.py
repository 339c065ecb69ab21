"""The swarm radio protocol, version 1: pure encode / decode, framing, CRC (no I/O).

Two layers, specified in docs/radio-protocol.md:

* **Radio payloads** (at most 32 bytes, one nRF24L01+ packet): a 4-byte header
  ``ver_type:u8 robot_id:u8 seq:u16`` (high nibble of ``ver_type`` = protocol version, low
  nibble = message type; ``seq`` counts per robot, per direction and per message type), then
  the type's fields. Uplink (robot -> PC): :class:`AccelMag`, :class:`AccelXyz`, :class:`Tof`,
  :class:`Heartbeat`, :class:`Status`. Downlink (PC -> robot): :class:`WheelCmd`,
  :class:`Ping`, :class:`Start`, :class:`Stop`.
* **Serial frames** between the PC and the USB gateway: ``version:u8 kind:u8`` + fields + a
  radio payload where there is one + CRC-16/CCITT-FALSE (little-endian), COBS-encoded and sent
  as ``0x00 <cobs> 0x00``. Kinds: :class:`RadioRx` (gateway -> PC: a payload heard from a
  robot), :class:`RadioTx` (PC -> gateway: a payload for a robot), :class:`GatewayStatus`.

Every multi-byte field is little-endian (``struct`` format ``'<'``). :class:`FrameDecoder`
turns an arbitrary byte stream into frames; a malformed frame is rejected and counted by
reason, never raises, and costs at most the frame it hits (a frame has a delimiter of its own
on both sides, so even a lost delimiter does not merge two frames).

Receiver-side bookkeeping, also pure (time is always an argument): :class:`SeqTracker` (loss,
duplicates, reordering from the per-type sequence numbers), :func:`unwrap` (16-bit counters),
:class:`RobotClock` (maps a robot's IMU tick counter to the receiver's clock by a sliding
minimum-delay filter), :class:`BridgeEndpoint` (the PC side of the protocol: decodes frames into
SI-unit events, keeps per-robot link statistics, builds downlink frames) and the air-time model
(:class:`AirParams`, :func:`transaction_time_s`) used by the link budget and the virtual radio.
"""

from __future__ import annotations

import binascii
from collections import deque
from dataclasses import dataclass, field
import math
import struct
from typing import ClassVar, NamedTuple, Union

import numpy as np

from swarm_robot.core.params import N_ROBOTS, ParamSpec, Validated

# ---------------------------------------------------------------------------------------------
# Constants

PROTOCOL_VERSION = 1          #: radio payload version (high nibble of byte 0)
SERIAL_VERSION = 1            #: serial frame version (byte 0 of a frame)
MAX_PAYLOAD = 32              #: nRF24L01+ payload limit, bytes
HEADER = struct.Struct('<BBH')  # ver_type, robot_id, seq
MIN_ROBOT_ID = 1
MAX_ROBOT_ID = 250
DELIMITER = 0x00

# Radio message types (low nibble of byte 0). Uplink 0x1-0x7, downlink 0x8-0xF.
T_ACCEL_MAG = 0x1
T_ACCEL_XYZ = 0x2
T_TOF = 0x3
T_HEARTBEAT = 0x4
T_STATUS = 0x5
T_WHEEL_CMD = 0x8
T_PING = 0x9
T_START = 0xA
T_STOP = 0xB

# Serial frame kinds (byte 1 of a frame).
K_RADIO_RX = 0x01
K_RADIO_TX = 0x02
K_GATEWAY_STATUS = 0x03

# Accelerometer: MPU6050 at +-2 g full scale, 16384 LSB per g.
STANDARD_GRAVITY = 9.80665
ACCEL_LSB_MPS2 = STANDARD_GRAVITY / 16384.0   #: m/s^2 per LSB (axes and magnitude)
IMU_RATE_HZ = 350.0
MAG_PER_PACKET = 13           #: uint16 magnitudes in a full AccelMag payload (6 + 26 = 32 B)
XYZ_PER_PACKET = 4            #: int16 xyz samples in a full AccelXyz payload (6 + 24 = 30 B)

# ToF: three VL53L1X, order center (0 deg), left (+25 deg), right (-25 deg); mm.
TOF_NO_TARGET = 0xFFFF
TOF_MAX_MM = 0xFFFE

# Wheel command units.
V_UNIT_MPS = 1e-4             #: linear speed LSB: 0.1 mm/s
OMEGA_UNIT_RAD_S = 1e-3       #: turn rate LSB: 1 mrad/s

# Start: accelerometer stream modes and gates.
ACCEL_OFF = 0
ACCEL_MAG = 1
ACCEL_XYZ = 2
ACCEL_MODES = {'off': ACCEL_OFF, 'mag': ACCEL_MAG, 'xyz': ACCEL_XYZ}
GATE_ALWAYS = 0
GATE_STOPPED = 1              #: stream accel only while the commanded speed is zero
ACCEL_GATES = {'always': GATE_ALWAYS, 'stopped': GATE_STOPPED}

# Robot states reported in Status.
STATE_IDLE = 0
STATE_RUNNING = 1
STATE_FAULT = 2

# RadioRx flags.
RX_FLAG_RPD = 0x01            #: received power above -64 dBm
RX_FLAG_ACK_PAYLOAD = 0x02    #: the gateway attached a downlink payload to the ACK

MAX_BODY = 2 + 6 + MAX_PAYLOAD + 2          # largest decoded frame body (RadioRx), bytes
MAX_ENCODED = 64              #: longer chunks between delimiters are rejected as 'overlong'

# ---------------------------------------------------------------------------------------------
# Errors


class ProtocolError(ValueError):
    """A frame or payload that does not decode; ``reason`` is a short counter key."""

    def __init__(self, reason: str, detail: str = ''):
        super().__init__(f'{reason}: {detail}' if detail else reason)
        self.reason = reason


#: Every reason :class:`FrameDecoder` counts, in check order.
ERROR_REASONS = ('overlong', 'cobs', 'short', 'crc', 'version', 'kind', 'length',
                 'payload_version', 'payload_type', 'payload_length', 'payload_value',
                 'payload_direction')

# ---------------------------------------------------------------------------------------------
# CRC and COBS


def crc16_ccitt(data: bytes, init: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor.

    Check value: ``crc16_ccitt(b'123456789') == 0x29B1``.
    """
    return binascii.crc_hqx(bytes(data), init)


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: the result holds no zero byte (no delimiter added)."""
    data = bytes(data)
    out = bytearray()
    block = bytearray()
    last = len(data) - 1
    for i, b in enumerate(data):
        if b == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(b)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
                if i == last:           # a full block ends the input: no final code byte
                    return bytes(out)
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Invert :func:`cobs_encode`; raise ``ProtocolError('cobs')`` on a malformed input."""
    data = bytes(data)
    out = bytearray()
    i = 0
    n = len(data)
    if n == 0:
        raise ProtocolError('cobs', 'empty')
    while i < n:
        code = data[i]
        if code == 0:
            raise ProtocolError('cobs', f'zero byte at {i}')
        end = i + code
        if end > n:
            raise ProtocolError('cobs', f'block at {i} runs past the end')
        block = data[i + 1:end]
        if 0 in block:
            raise ProtocolError('cobs', 'zero byte inside a block')
        out += block
        i = end
        if code < 255 and i < n:
            out.append(0)
    return bytes(out)

# ---------------------------------------------------------------------------------------------
# Radio messages


def _check(name: str, value: int, lo: int, hi: int) -> None:
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
        raise ValueError(f'{name}={value!r} is not an integer')
    if not lo <= value <= hi:
        raise ValueError(f'{name}={value} is out of range: must be in [{lo}, {hi}]')


def _check_header(robot_id: int, seq: int) -> None:
    _check('robot_id', robot_id, MIN_ROBOT_ID, MAX_ROBOT_ID)
    _check('seq', seq, 0, 0xFFFF)


@dataclass(frozen=True)
class AccelMag:
    """Uplink: 1-13 accelerometer magnitudes, uint16 LSB (``ACCEL_LSB_MPS2``), from ``tick``.

    ``tick`` is the low 16 bits of the robot's IMU sample counter of the first sample; sample
    ``k`` of the batch is tick ``tick + k``.
    """

    robot_id: int
    seq: int
    tick: int
    mag: tuple[int, ...]

    TYPE = T_ACCEL_MAG

    def __post_init__(self):
        _check_header(self.robot_id, self.seq)
        _check('tick', self.tick, 0, 0xFFFF)
        _check('len(mag)', len(self.mag), 1, MAG_PER_PACKET)
        for v in self.mag:
            _check('mag', v, 0, 0xFFFF)

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.mag)


@dataclass(frozen=True)
class AccelXyz:
    """Uplink: 1-4 accelerometer samples, int16 LSB per axis, flat ``(x0, y0, z0, x1, ...)``."""

    robot_id: int
    seq: int
    tick: int
    xyz: tuple[int, ...]

    TYPE = T_ACCEL_XYZ

    def __post_init__(self):
        _check_header(self.robot_id, self.seq)
        _check('tick', self.tick, 0, 0xFFFF)
        if len(self.xyz) % 3:
            raise ValueError(f'len(xyz)={len(self.xyz)} is not a multiple of 3')
        _check('len(xyz) / 3', len(self.xyz) // 3, 1, XYZ_PER_PACKET)
        for v in self.xyz:
            _check('xyz', v, -0x8000, 0x7FFF)

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.xyz) // 3


@dataclass(frozen=True)
class Tof:
    """Uplink: one ToF triple (center, left +25 deg, right -25 deg) in mm; 0xFFFF = no target."""

    robot_id: int
    seq: int
    tick: int
    range_mm: tuple[int, int, int]

    TYPE = T_TOF

    def __post_init__(self):
        _check_header(self.robot_id, self.seq)
        _check('tick', self.tick, 0, 0xFFFF)
        _check('len(range_mm)', len(self.range_mm), 3, 3)
        for v in self.range_mm:
            _check('range_mm', v, 0, 0xFFFF)


@dataclass(frozen=True)
class Heartbeat:
    """Uplink: the answer to a :class:`Ping`.

    ``tick``: full 32-bit IMU tick counter when sent; ``echo_us``: the ping's ``pc_us``;
    ``hold_us``: time the robot held the ping before this answer left.
    """

    robot_id: int
    seq: int
    tick: int
    echo_us: int
    hold_us: int

    TYPE = T_HEARTBEAT

    def __post_init__(self):
        _check_header(self.robot_id, self.seq)
        _check('tick', self.tick, 0, 0xFFFFFFFF)
        _check('echo_us', self.echo_us, 0, 0xFFFFFFFF)
        _check('hold_us', self.hold_us, 0, 0xFFFFFFFF)


@dataclass(frozen=True)
class Status:
    """Uplink: the robot's state and counters, sent at ``status_hz``.

    ``state``: STATE_*; ``accel_mode``/``accel_gate``: what it streams; ``tx_retries``: radio
    retransmissions, ``tx_failed``: packets given up, ``rx_ok``: downlink payloads received,
    ``rx_lost``: downlink payloads missed (sequence gaps); all uint16, wrapping.
    """

    robot_id: int
    seq: int
    tick: int
    battery_mv: int
    state: int
    accel_mode: int
    accel_gate: int
    tx_retries: int
    tx_failed: int
    rx_ok: int
    rx_lost: int
    fw_version: int

    TYPE = T_STATUS

    def __post_init__(self):
        _check_header(self.robot_id, self.seq)
        _check('tick', self.tick, 0, 0xFFFFFFFF)
        _check('battery_mv', self.battery_mv, 0, 0xFFFF)
        _check('state', self.state, STATE_IDLE, STATE_FAULT)
        _check('accel_mode', self.accel_mode, ACCEL_OFF, ACCEL_XYZ)
        _check('accel_gate', self.accel_gate, GATE_ALWAYS, GATE_STOPPED)
        for name in ('tx_retries', 'tx_failed', 'rx_ok', 'rx_lost'):
            _check(name, getattr(self, name), 0, 0xFFFF)
        _check('fw_version', self.fw_version, 0, 0xFF)


@dataclass(frozen=True)
class WheelCmd:
    """Downlink: body velocity; the robot mixes it into its two wheels.

    ``v``: int16, 0.1 mm/s; ``omega``: int16, mrad/s (counter-clockwise positive);
    ``timeout_ms``: the robot stops if no newer command arrives within it (0 = never).
    """

    robot_id: int
    seq: int
    v: int
    omega: int
    timeout_ms: int

    TYPE = T_WHEEL_CMD

    def __post_init__(self):
        _check_header(self.robot_id, self.seq)
        _check('v', self.v, -0x8000, 0x7FFF)
        _check('omega', self.omega, -0x8000, 0x7FFF)
        _check('timeout_ms', self.timeout_ms, 0, 0xFFFF)

    @property
    def v_mps(self) -> float:
        """Linear speed, m/s."""
        return self.v * V_UNIT_MPS

    @property
    def omega_rad_s(self) -> float:
        """Turn rate, rad/s."""
        return self.omega * OMEGA_UNIT_RAD_S


@dataclass(frozen=True)
class Ping:
    """Downlink: ``pc_us`` = the sender's clock in microseconds, modulo 2**32."""

    robot_id: int
    seq: int
    pc_us: int

    TYPE = T_PING

    def __post_init__(self):
        _check_header(self.robot_id, self.seq)
        _check('pc_us', self.pc_us, 0, 0xFFFFFFFF)


@dataclass(frozen=True)
class Start:
    """Downlink: start streaming (accel mode ACCEL_*, gate GATE_*, ToF and status rates, Hz)."""

    robot_id: int
    seq: int
    accel_mode: int = ACCEL_MAG
    accel_gate: int = GATE_ALWAYS
    tof_hz: int = 20
    status_hz: int = 1

    TYPE = T_START

    def __post_init__(self):
        _check_header(self.robot_id, self.seq)
        _check('accel_mode', self.accel_mode, ACCEL_OFF, ACCEL_XYZ)
        _check('accel_gate', self.accel_gate, GATE_ALWAYS, GATE_STOPPED)
        _check('tof_hz', self.tof_hz, 0, 50)
        _check('status_hz', self.status_hz, 0, 10)


@dataclass(frozen=True)
class Stop:
    """Downlink: stop the motors and all streaming except status."""

    robot_id: int
    seq: int

    TYPE = T_STOP

    def __post_init__(self):
        _check_header(self.robot_id, self.seq)


UplinkMessage = Union[AccelMag, AccelXyz, Tof, Heartbeat, Status]
DownlinkMessage = Union[WheelCmd, Ping, Start, Stop]
RadioMessage = Union[UplinkMessage, DownlinkMessage]

UPLINK_TYPES = {c.TYPE: c for c in (AccelMag, AccelXyz, Tof, Heartbeat, Status)}
DOWNLINK_TYPES = {c.TYPE: c for c in (WheelCmd, Ping, Start, Stop)}
MESSAGE_TYPES = {**UPLINK_TYPES, **DOWNLINK_TYPES}

# Fixed-layout bodies after the 4-byte header.
_BODY = {
    T_TOF: struct.Struct('<H3H'),
    T_HEARTBEAT: struct.Struct('<III'),
    T_STATUS: struct.Struct('<IHBBBHHHHB'),
    T_WHEEL_CMD: struct.Struct('<hhH'),
    T_PING: struct.Struct('<I'),
    T_START: struct.Struct('<BBBB'),
    T_STOP: struct.Struct('<'),
}
_TICK = struct.Struct('<H')


def encode_payload(msg: RadioMessage) -> bytes:
    """Encode a radio message into its nRF24 payload (at most 32 bytes)."""
    head = HEADER.pack((PROTOCOL_VERSION << 4) | msg.TYPE, msg.robot_id, msg.seq)
    t = msg.TYPE
    if t == T_ACCEL_MAG:
        body = _TICK.pack(msg.tick) + struct.pack(f'<{len(msg.mag)}H', *msg.mag)
    elif t == T_ACCEL_XYZ:
        body = _TICK.pack(msg.tick) + struct.pack(f'<{len(msg.xyz)}h', *msg.xyz)
    elif t == T_TOF:
        body = _BODY[t].pack(msg.tick, *msg.range_mm)
    elif t == T_HEARTBEAT:
        body = _BODY[t].pack(msg.tick, msg.echo_us, msg.hold_us)
    elif t == T_STATUS:
        body = _BODY[t].pack(msg.tick, msg.battery_mv, msg.state, msg.accel_mode,
                             msg.accel_gate, msg.tx_retries, msg.tx_failed, msg.rx_ok,
                             msg.rx_lost, msg.fw_version)
    elif t == T_WHEEL_CMD:
        body = _BODY[t].pack(msg.v, msg.omega, msg.timeout_ms)
    elif t == T_PING:
        body = _BODY[t].pack(msg.pc_us)
    elif t == T_START:
        body = _BODY[t].pack(msg.accel_mode, msg.accel_gate, msg.tof_hz, msg.status_hz)
    elif t == T_STOP:
        body = b''
    else:  # pragma: no cover - every class has a TYPE handled above
        raise ValueError(f'unknown message type {t}')
    out = head + body
    assert len(out) <= MAX_PAYLOAD
    return out


def decode_payload(data: bytes) -> RadioMessage:
    """Decode one radio payload; raise :class:`ProtocolError` (reason ``payload_*``)."""
    data = bytes(data)
    if len(data) < HEADER.size:
        raise ProtocolError('payload_length', f'{len(data)} bytes, header needs 4')
    if len(data) > MAX_PAYLOAD:
        raise ProtocolError('payload_length', f'{len(data)} bytes > {MAX_PAYLOAD}')
    ver_type, robot_id, seq = HEADER.unpack_from(data)
    version, t = ver_type >> 4, ver_type & 0x0F
    if version != PROTOCOL_VERSION:
        raise ProtocolError('payload_version', f'version {version}')
    cls = MESSAGE_TYPES.get(t)
    if cls is None:
        raise ProtocolError('payload_type', f'type {t}')
    body = data[HEADER.size:]
    try:
        if t == T_ACCEL_MAG:
            n, rem = divmod(len(body) - 2, 2)
            if len(body) < 4 or rem or n > MAG_PER_PACKET:
                raise ProtocolError('payload_length', f'accel_mag body of {len(body)} bytes')
            tick, = _TICK.unpack_from(body)
            return AccelMag(robot_id, seq, tick, struct.unpack_from(f'<{n}H', body, 2))
        if t == T_ACCEL_XYZ:
            n, rem = divmod(len(body) - 2, 6)
            if len(body) < 8 or rem or n > XYZ_PER_PACKET:
                raise ProtocolError('payload_length', f'accel_xyz body of {len(body)} bytes')
            tick, = _TICK.unpack_from(body)
            return AccelXyz(robot_id, seq, tick, struct.unpack_from(f'<{3 * n}h', body, 2))
        s = _BODY[t]
        if len(body) != s.size:
            raise ProtocolError('payload_length', f'type {t}: {len(body)} != {s.size}')
        f = s.unpack(body)
        if t == T_TOF:
            return Tof(robot_id, seq, f[0], tuple(f[1:]))
        return cls(robot_id, seq, *f)
    except ValueError as e:
        if isinstance(e, ProtocolError):
            raise
        raise ProtocolError('payload_value', str(e)) from None

# ---------------------------------------------------------------------------------------------
# Serial frames


@dataclass(frozen=True)
class RadioRx:
    """Gateway -> PC: an uplink payload heard from a robot.

    ``gw_us``: the gateway's clock at reception (us, modulo 2**32); ``pipe``: nRF24 pipe 0-5;
    ``flags``: RX_FLAG_*.
    """

    message: UplinkMessage
    gw_us: int = 0
    pipe: int = 0
    flags: int = 0

    KIND = K_RADIO_RX

    def __post_init__(self):
        if type(self.message) not in UPLINK_TYPES.values():
            raise ValueError(f'message={type(self.message).__name__} is not an uplink type')
        _check('gw_us', self.gw_us, 0, 0xFFFFFFFF)
        _check('pipe', self.pipe, 0, 5)
        _check('flags', self.flags, 0, 0xFF)


@dataclass(frozen=True)
class RadioTx:
    """PC -> gateway: a downlink payload to deliver (by ACK payload) to ``message.robot_id``."""

    message: DownlinkMessage

    KIND = K_RADIO_TX

    def __post_init__(self):
        if type(self.message) not in DOWNLINK_TYPES.values():
            raise ValueError(f'message={type(self.message).__name__} is not a downlink type')


@dataclass(frozen=True)
class GatewayStatus:
    """Gateway -> PC, once a second: the gateway's own counters (all wrapping)."""

    gw_us: int
    rx_packets: int
    rx_overflow: int
    tx_loaded: int
    tx_dropped: int
    serial_bad: int
    fw_version: int

    KIND = K_GATEWAY_STATUS

    def __post_init__(self):
        for name, hi in (('gw_us', 0xFFFFFFFF), ('rx_packets', 0xFFFFFFFF),
                         ('rx_overflow', 0xFFFF), ('tx_loaded', 0xFFFFFFFF),
                         ('tx_dropped', 0xFFFF), ('serial_bad', 0xFFFF),
                         ('fw_version', 0xFF)):
            _check(name, getattr(self, name), 0, hi)


Frame = Union[RadioRx, RadioTx, GatewayStatus]

_FRAME_HEAD = struct.Struct('<BB')
_RX_HEAD = struct.Struct('<IBB')
_GW_STATUS = struct.Struct('<IIHIHHB')
_CRC = struct.Struct('<H')


def encode_body(frame: Frame) -> bytes:
    """The frame body before COBS: header, fields, payload, CRC-16 (little-endian)."""
    head = _FRAME_HEAD.pack(SERIAL_VERSION, frame.KIND)
    if frame.KIND == K_RADIO_RX:
        rest = _RX_HEAD.pack(frame.gw_us, frame.pipe, frame.flags) + encode_payload(frame.message)
    elif frame.KIND == K_RADIO_TX:
        rest = encode_payload(frame.message)
    else:
        rest = _GW_STATUS.pack(frame.gw_us, frame.rx_packets, frame.rx_overflow,
                               frame.tx_loaded, frame.tx_dropped, frame.serial_bad,
                               frame.fw_version)
    body = head + rest
    return body + _CRC.pack(crc16_ccitt(body))


def encode_frame(frame: Frame) -> bytes:
    """Bytes on the serial line: ``0x00 + COBS(body) + 0x00``."""
    return b'\x00' + cobs_encode(encode_body(frame)) + b'\x00'


def decode_body(body: bytes) -> Frame:
    """Decode a frame body (COBS already removed); raise :class:`ProtocolError`."""
    body = bytes(body)
    if len(body) < _FRAME_HEAD.size + _CRC.size:
        raise ProtocolError('short', f'{len(body)} bytes')
    crc, = _CRC.unpack_from(body, len(body) - 2)
    if crc16_ccitt(body[:-2]) != crc:
        raise ProtocolError('crc')
    version, kind = _FRAME_HEAD.unpack_from(body)
    if version != SERIAL_VERSION:
        raise ProtocolError('version', f'serial version {version}')
    rest = body[2:-2]
    if kind == K_RADIO_RX:
        if len(rest) < _RX_HEAD.size + HEADER.size:
            raise ProtocolError('length', f'radio_rx of {len(rest)} bytes')
        gw_us, pipe, flags = _RX_HEAD.unpack_from(rest)
        msg = decode_payload(rest[_RX_HEAD.size:])
        if msg.TYPE not in UPLINK_TYPES:
            raise ProtocolError('payload_direction', f'downlink type {msg.TYPE} in radio_rx')
        if pipe > 5:
            raise ProtocolError('payload_value', f'pipe {pipe}')
        return RadioRx(msg, gw_us, pipe, flags)
    if kind == K_RADIO_TX:
        msg = decode_payload(rest)
        if msg.TYPE not in DOWNLINK_TYPES:
            raise ProtocolError('payload_direction', f'uplink type {msg.TYPE} in radio_tx')
        return RadioTx(msg)
    if kind == K_GATEWAY_STATUS:
        if len(rest) != _GW_STATUS.size:
            raise ProtocolError('length', f'gateway_status of {len(rest)} bytes')
        return GatewayStatus(*_GW_STATUS.unpack(rest))
    raise ProtocolError('kind', f'kind {kind}')


def decode_frame(raw: bytes) -> Frame:
    """Decode the bytes between two delimiters (the COBS form); raise :class:`ProtocolError`."""
    if len(raw) > MAX_ENCODED:
        raise ProtocolError('overlong', f'{len(raw)} bytes')
    return decode_body(cobs_decode(raw))


class Decoded(NamedTuple):
    """One chunk of the stream: its raw (COBS) bytes, and the frame or the error reason."""

    raw: bytes
    frame: Frame | None
    error: str | None


@dataclass
class DecoderStats:
    """Counters of a :class:`FrameDecoder`."""

    bytes_in: int = 0
    frames_ok: int = 0
    errors: dict = field(default_factory=lambda: {r: 0 for r in ERROR_REASONS})

    @property
    def frames_bad(self) -> int:
        """Rejected chunks, all reasons."""
        return sum(self.errors.values())


class FrameDecoder:
    """Stateful splitter + decoder of the serial byte stream. Never raises on input.

    Every non-empty chunk between two delimiters is either one decoded frame or one rejected
    chunk counted under its reason; a chunk that grows past ``max_encoded`` bytes is counted
    once as ``overlong`` as soon as it does and skipped up to the next delimiter, so memory stays
    bounded whatever arrives. Empty chunks (two delimiters in a row) are not counted.
    """

    def __init__(self, max_encoded: int = MAX_ENCODED):
        self.max_encoded = int(max_encoded)
        self.stats = DecoderStats()
        self._buf = bytearray()
        self._skipping = False

    def reset(self) -> None:
        """Drop a partial chunk (call after a reconnection); counters are kept."""
        self._buf.clear()
        self._skipping = False

    def _emit(self, raw: bytes) -> Decoded:
        try:
            frame = decode_frame(raw)
        except ProtocolError as e:
            self.stats.errors[e.reason] += 1
            return Decoded(raw, None, e.reason)
        self.stats.frames_ok += 1
        return Decoded(raw, frame, None)

    def feed(self, data: bytes) -> list[Decoded]:
        """Consume bytes; return every chunk completed by them, in order."""
        data = bytes(data)
        self.stats.bytes_in += len(data)
        out: list[Decoded] = []
        start = 0
        n = len(data)
        while start <= n:
            i = data.find(b'\x00', start)
            end = n if i < 0 else i
            if not self._skipping:
                self._buf += data[start:end]
                if len(self._buf) > self.max_encoded:
                    self.stats.errors['overlong'] += 1
                    out.append(Decoded(bytes(self._buf[:self.max_encoded + 1]), None,
                                       'overlong'))
                    self._buf.clear()
                    self._skipping = True
            if i < 0:
                break
            if not self._skipping and self._buf:
                out.append(self._emit(bytes(self._buf)))
            self._buf.clear()
            self._skipping = False
            start = i + 1
        return out

# ---------------------------------------------------------------------------------------------
# Air time (nRF24L01+ Enhanced ShockBurst) and unit conversions


@dataclass(frozen=True)
class AirParams:
    """nRF24L01+ on-air framing: 1 preamble byte, address, 9-bit packet control, payload, CRC.

    ``settle_s``: the 130 us PLL settling before every transmission (and the PTX->PRX turnaround
    before the ACK); ``auto_ack``: the receiver answers every packet with an ACK packet.
    """

    bitrate_bps: float = 250_000.0
    address_bytes: int = 5
    crc_bytes: int = 2
    settle_s: float = 130e-6
    auto_ack: bool = True

    def __post_init__(self):
        if self.bitrate_bps not in (250_000.0, 1_000_000.0, 2_000_000.0):
            raise ValueError(f'bitrate_bps={self.bitrate_bps} is not allowed: must be one of '
                             '250000, 1000000, 2000000')
        _check('address_bytes', self.address_bytes, 3, 5)
        _check('crc_bytes', self.crc_bytes, 1, 2)
        if not 0.0 <= self.settle_s <= 1e-3:
            raise ValueError(f'settle_s={self.settle_s} is out of range: must be in [0, 1e-3]')


def packet_bits(payload_len: int, air: AirParams = AirParams()) -> int:
    """Bits on air for one packet with ``payload_len`` payload bytes (0 = a bare ACK)."""
    _check('payload_len', payload_len, 0, MAX_PAYLOAD)
    return 8 * (1 + air.address_bytes + payload_len + air.crc_bytes) + 9


def transaction_time_s(payload_len: int, ack_payload_len: int = 0,
                       air: AirParams = AirParams()) -> float:
    """Channel time of one transmission attempt: settle + packet (+ turnaround + ACK)."""
    t = air.settle_s + packet_bits(payload_len, air) / air.bitrate_bps
    if air.auto_ack:
        t += air.settle_s + packet_bits(ack_payload_len, air) / air.bitrate_bps
    return t


def accel_to_counts(a_mps2: np.ndarray) -> np.ndarray:
    """Quantise m/s^2 to the MPU6050's int16 counts at +-2 g (rounding, saturating)."""
    c = np.rint(np.asarray(a_mps2, dtype=float) / ACCEL_LSB_MPS2)
    return np.clip(c, -0x8000, 0x7FFF).astype(np.int64)


def magnitude_counts(xyz_counts: np.ndarray) -> np.ndarray:
    """uint16 magnitude of int16 xyz counts (last axis 3), rounded, as the firmware sends it."""
    c = np.asarray(xyz_counts, dtype=float)
    return np.clip(np.rint(np.sqrt(np.sum(c * c, axis=-1))), 0, 0xFFFF).astype(np.int64)


def range_to_mm(r_m: float) -> int:
    """ToF range in metres -> protocol mm (inf / nan / out of range -> TOF_NO_TARGET)."""
    if not math.isfinite(r_m) or r_m < 0:
        return TOF_NO_TARGET
    return min(int(round(r_m * 1000.0)), TOF_MAX_MM)


def mm_to_range(mm: int) -> float:
    """Protocol mm -> metres; TOF_NO_TARGET -> +inf (REP 117: no detection)."""
    return math.inf if mm == TOF_NO_TARGET else mm / 1000.0


def quantise_twist(v_mps: float, omega_rad_s: float) -> tuple[int, int]:
    """Body velocity in SI -> WheelCmd ``(v, omega)`` counts (rounded, saturating)."""
    def q(x: float, unit: float) -> int:
        if not math.isfinite(x):
            return 0
        return int(min(max(round(x / unit), -0x8000), 0x7FFF))
    return q(v_mps, V_UNIT_MPS), q(omega_rad_s, OMEGA_UNIT_RAD_S)

# ---------------------------------------------------------------------------------------------
# Receiver-side bookkeeping


def unwrap(value: int, reference: float, bits: int = 16) -> int:
    """The integer congruent to ``value`` modulo ``2**bits`` nearest to ``reference``.

    Precisely: the one in ``[floor(reference) - 2**(bits-1), floor(reference) + 2**(bits-1))``.
    """
    m = 1 << bits
    half = m >> 1
    d = (int(value) - int(math.floor(reference))) % m
    if d >= half:
        d -= m
    return int(math.floor(reference)) + d


class SeqTracker:
    """Loss, duplicates and reordering of one 16-bit sequence stream.

    A step of 1 is in order; a forward step of ``k`` in [2, 32767] counts ``k - 1`` lost; a step
    of 0 is a duplicate; a backward step is a late (reordered or duplicated) packet, not used.
    ``resync_after`` consecutive backward steps re-anchor the stream (a sender restart).
    """

    def __init__(self, resync_after: int = 3):
        self.resync_after = resync_after
        self.last: int | None = None     # unwrapped
        self.received = 0
        self.lost = 0
        self.duplicates = 0
        self.late = 0
        self.resyncs = 0
        self._backward = 0

    def update(self, seq: int) -> tuple[bool, int]:
        """Feed one seq; return (use it, number of packets newly counted lost)."""
        self.received += 1
        if self.last is None:
            self.last = seq
            return True, 0
        full = unwrap(seq, self.last)
        step = full - self.last
        if step > 0:
            self._backward = 0
            self.lost += step - 1
            self.last = full
            return True, step - 1
        if step == 0:
            self.duplicates += 1
            return False, 0
        self._backward += 1
        if self._backward >= self.resync_after:
            self.resyncs += 1
            self._backward = 0
            self.last = full
            return True, 0
        self.late += 1
        return False, 0

    @property
    def count(self) -> int:
        """The unwrapped value of the newest sequence number (0-based from the first seen)."""
        return 0 if self.last is None else self.last


class RobotClock:
    """Map a robot's IMU ticks to the receiver's clock.

    Every uplink data packet gives one observation ``d = t_rx - tick / rate - min_delay_s``
    (the robot clock's offset plus the part of that packet's delay not known in advance;
    ``min_delay_s`` is its air time). The target offset is the minimum of ``d`` over the last
    ``window_s`` seconds (the least-delayed packet). The offset used for stamps starts at the
    first observation and then slews towards the target by at most ``max_slew_s`` per
    observation, so consecutive stamps of a contiguous stream never step backwards by more than
    that (a consumer that rejects out-of-order chunks keeps them all). ``excess = d - target``
    is each packet's delay above the best one. Ticks arrive as 16-bit values and are unwrapped
    against the tick expected at ``t_rx``.
    """

    def __init__(self, rate_hz: float = IMU_RATE_HZ, window_s: float = 5.0,
                 max_slew_s: float = 1e-4):
        if not 0.1 <= window_s <= 600.0:
            raise ValueError(f'window_s={window_s} is out of range: must be in [0.1, 600]')
        if not 0.0 < max_slew_s <= 1.0:
            raise ValueError(f'max_slew_s={max_slew_s} is out of range: must be in (0, 1]')
        self.rate = float(rate_hz)
        self.window_s = float(window_s)
        self.max_slew_s = float(max_slew_s)
        self._mins: deque = deque()      # (t_rx, d), d increasing: sliding-window minimum
        self._offset: float | None = None
        self._last_tick: int | None = None
        self._last_t: float = 0.0

    def reset(self) -> None:
        """Forget everything (a robot restart)."""
        self._mins.clear()
        self._offset = None
        self._last_tick = None

    @property
    def synced(self) -> bool:
        """Whether a tick reference exists (from an observation or an anchor)."""
        return self._last_tick is not None

    @property
    def offset(self) -> float | None:
        """Receiver time of tick 0, as used for stamps (None before the first observation)."""
        return self._offset

    def expected_tick(self, t_rx: float) -> float:
        """The tick the robot should be at, at ``t_rx`` (needs :attr:`synced`)."""
        return self._last_tick + (t_rx - self._last_t) * self.rate

    def full_tick(self, tick16: int, t_rx: float) -> int:
        """Unwrap a 16-bit tick seen at ``t_rx`` (needs one earlier full tick or observation)."""
        if self._last_tick is None:
            return int(tick16)
        return unwrap(tick16, self.expected_tick(t_rx))

    def anchor(self, tick32: int, t_rx: float) -> None:
        """Anchor the unwrapping on a full 32-bit tick (heartbeat, status).

        If it disagrees with the ticks unwrapped so far by more than a second, those were
        unwrapped in another epoch: the filter starts again.
        """
        if self._last_tick is not None and abs(tick32 - self.expected_tick(t_rx)) > self.rate:
            self._mins.clear()
            self._offset = None
        self._last_tick = int(tick32)
        self._last_t = t_rx

    def observe(self, tick_last: int, t_rx: float, min_delay_s: float = 0.0) -> float:
        """Add one observation (full tick of the newest sample in the packet); return its excess
        delay over the current minimum, seconds."""
        d = t_rx - tick_last / self.rate - min_delay_s
        while self._mins and self._mins[-1][1] >= d:
            self._mins.pop()
        self._mins.append((t_rx, d))
        while self._mins[0][0] < t_rx - self.window_s:
            self._mins.popleft()
        target = self._mins[0][1]
        if self._offset is None:
            self._offset = target
        else:
            step = min(max(target - self._offset, -self.max_slew_s), self.max_slew_s)
            self._offset += step
        if self._last_tick is None or tick_last >= self._last_tick:
            self._last_tick = int(tick_last)
            self._last_t = t_rx
        return d - target

    def to_local(self, tick: float) -> float:
        """Receiver-clock time of a (full) tick; needs one observation."""
        return tick / self.rate + self._offset


@dataclass(frozen=True)
class AccelEvent:
    """An accelerometer batch in SI: receiver time of the first sample, m/s^2 arrays.

    In magnitude mode ``ax`` and ``ay`` are zero and ``az`` holds ``|a|``, so the magnitude a
    consumer computes is the robot's. ``chunk_seq`` counts accel packets of this robot (gaps =
    lost packets); ``delay_s`` is the packet's delay above the least-delayed recent packet.
    """

    robot_id: int
    chunk_seq: int
    t_first: float
    rate_hz: float
    ax: np.ndarray
    ay: np.ndarray
    az: np.ndarray
    magnitude_only: bool
    delay_s: float


@dataclass(frozen=True)
class TofEvent:
    """One ToF triple (center, left, right) in metres (+inf = no target) at receiver time t."""

    robot_id: int
    t: float
    ranges_m: tuple[float, float, float]


@dataclass(frozen=True)
class StatusEvent:
    """A robot's :class:`Status`, as received."""

    robot_id: int
    t: float
    status: Status


@dataclass
class RobotLink:
    """Per-robot link statistics kept by :class:`BridgeEndpoint`."""

    robot_id: int
    rate_hz: float = IMU_RATE_HZ
    seqs: dict = field(default_factory=dict)          # message type -> SeqTracker
    clock: RobotClock | None = None
    last_heard: float | None = None
    received: int = 0
    lost: int = 0
    rtt_s: deque = field(default_factory=lambda: deque(maxlen=32))
    delay_s: deque = field(default_factory=lambda: deque(maxlen=512))
    status: Status | None = None
    restarts: int = 0
    _marks: tuple = (0, 0)                             # (received, lost) at the last report

    def __post_init__(self):
        if self.clock is None:
            self.clock = RobotClock(self.rate_hz)

    def reset_streams(self) -> None:
        """A robot restart: forget sequence and clock state, keep the counters."""
        self.seqs.clear()
        self.clock.reset()
        self.restarts += 1


@dataclass(frozen=True)
class LinkReport:
    """One robot's link quality at a report time (see :meth:`BridgeEndpoint.link_report`)."""

    robot_id: int
    heard: bool
    age_s: float
    received: int
    lost: int
    loss: float
    loss_total: float
    rtt_ms: float
    delay_p50_ms: float
    delay_p99_ms: float
    restarts: int
    state: int


def _pct(values, q: float) -> float:
    return float(np.percentile(np.fromiter(values, float), q)) if values else math.nan


class BridgeEndpoint:
    """The PC side of the protocol, without I/O: frames in, SI events out, frames to send.

    Args:
        robot_ids: the roster; frames from other ids are counted in ``unknown`` and dropped.
        rate_hz: the robots' IMU rate.
        air: air-time model, used to subtract a packet's own air time from the clock filter.
        clock_window_s: window of the minimum-delay clock filter.
    """

    def __init__(self, robot_ids, rate_hz: float = IMU_RATE_HZ, air: AirParams = AirParams(),
                 clock_window_s: float = 5.0, max_slew_s: float = 1e-4):
        ids = [int(i) for i in robot_ids]
        for i in ids:
            _check('robot_id', i, MIN_ROBOT_ID, MAX_ROBOT_ID)
        if len(set(ids)) != len(ids) or not ids:
            raise ValueError(f'robot_ids={ids} must be non-empty and unique')
        self.rate = float(rate_hz)
        self.air = air
        self.links = {i: RobotLink(i, self.rate,
                                   clock=RobotClock(self.rate, clock_window_s, max_slew_s))
                      for i in ids}
        self.unknown = 0
        self.gateway: GatewayStatus | None = None
        self.gateway_heard: float | None = None
        self._tx_seq: dict = {}
        self._start_sent: dict = {}

    def starts_due(self, now: float, min_interval_s: float = 1.0) -> list[int]:
        """Robots to (re)send a Start to: never sent one, or their latest Status says idle, and
        the previous Start is at least ``min_interval_s`` old (a robot restarts idle)."""
        out = []
        for i, link in self.links.items():
            t = self._start_sent.get(i)
            idle = link.status is None or link.status.state == STATE_IDLE
            if t is None or (idle and now - t >= min_interval_s):
                out.append(i)
                self._start_sent[i] = now
        return out

    def forget_starts(self) -> None:
        """After a reconnection: every robot gets a Start again at the next :meth:`starts_due`."""
        self._start_sent.clear()

    # --- downlink -----------------------------------------------------------------------------

    def _next_seq(self, robot_id: int, t: int) -> int:
        key = (robot_id, t)
        s = self._tx_seq.get(key, 0)
        self._tx_seq[key] = (s + 1) & 0xFFFF
        return s

    def wheel(self, robot_id: int, v_mps: float, omega_rad_s: float,
              timeout_s: float = 1.0) -> RadioTx:
        """A wheel command frame (quantised, saturating)."""
        v, w = quantise_twist(v_mps, omega_rad_s)
        ms = int(min(max(round(timeout_s * 1000.0), 0), 0xFFFF))
        return RadioTx(WheelCmd(robot_id, self._next_seq(robot_id, T_WHEEL_CMD), v, w, ms))

    def ping(self, robot_id: int, now: float) -> RadioTx:
        """A ping frame carrying ``now`` (seconds) as microseconds modulo 2**32."""
        us = int(round(now * 1e6)) & 0xFFFFFFFF
        return RadioTx(Ping(robot_id, self._next_seq(robot_id, T_PING), us))

    def start(self, robot_id: int, accel_mode: int = ACCEL_MAG, accel_gate: int = GATE_ALWAYS,
              tof_hz: int = 20, status_hz: int = 1) -> RadioTx:
        """A start frame."""
        return RadioTx(Start(robot_id, self._next_seq(robot_id, T_START), accel_mode,
                             accel_gate, tof_hz, status_hz))

    def stop(self, robot_id: int) -> RadioTx:
        """A stop frame."""
        return RadioTx(Stop(robot_id, self._next_seq(robot_id, T_STOP)))

    # --- uplink -------------------------------------------------------------------------------

    def on_frame(self, frame: Frame, now: float) -> list:
        """Account for one decoded frame received at ``now``; return the events it yields."""
        if isinstance(frame, GatewayStatus):
            self.gateway = frame
            self.gateway_heard = now
            return []
        if not isinstance(frame, RadioRx):
            return []
        msg = frame.message
        link = self.links.get(msg.robot_id)
        if link is None:
            self.unknown += 1
            return []
        link.last_heard = now
        if isinstance(msg, (Heartbeat, Status)):
            self._check_restart(link, msg.tick, now)
            link.clock.anchor(msg.tick, now)
        trk = link.seqs.setdefault(msg.TYPE, SeqTracker())
        use, lost = trk.update(msg.seq)
        link.received += 1
        link.lost += lost
        if not use:
            return []
        if isinstance(msg, (AccelMag, AccelXyz)):
            return [self._accel(link, msg, trk, now)]
        if isinstance(msg, Tof):
            tick = link.clock.full_tick(msg.tick, now)
            link.clock.observe(tick, now, self._min_delay(msg))
            ranges = tuple(mm_to_range(v) for v in msg.range_mm)
            return [TofEvent(msg.robot_id, link.clock.to_local(tick), ranges)]
        if isinstance(msg, Heartbeat):
            now_us = int(round(now * 1e6)) & 0xFFFFFFFF
            rtt_us = ((now_us - msg.echo_us) & 0xFFFFFFFF) - msg.hold_us
            if 0 <= rtt_us < 10_000_000:
                link.rtt_s.append(rtt_us * 1e-6)
            return []
        link.status = msg
        return [StatusEvent(msg.robot_id, now, msg)]

    def _min_delay(self, msg: RadioMessage) -> float:
        return transaction_time_s(len(encode_payload(msg)), 0, self.air)

    def _check_restart(self, link: RobotLink, tick32: int, now: float) -> None:
        clk = link.clock
        if clk.synced and tick32 + clk.rate * 1.0 < clk.expected_tick(now):
            link.reset_streams()                     # the counter went back by > 1 s

    def _accel(self, link: RobotLink, msg, trk: SeqTracker, now: float) -> AccelEvent:
        first = link.clock.full_tick(msg.tick, now)
        excess = link.clock.observe(first + msg.n - 1, now, self._min_delay(msg))
        link.delay_s.append(excess)
        if isinstance(msg, AccelMag):
            az = np.asarray(msg.mag, dtype=np.float32) * np.float32(ACCEL_LSB_MPS2)
            ax = np.zeros_like(az)
            ay = np.zeros_like(az)
            mag_only = True
        else:
            c = np.asarray(msg.xyz, dtype=np.float32).reshape(-1, 3) * np.float32(ACCEL_LSB_MPS2)
            ax, ay, az = (np.ascontiguousarray(c[:, k]) for k in range(3))
            mag_only = False
        return AccelEvent(link.robot_id, trk.count, link.clock.to_local(first), self.rate,
                          ax, ay, az, mag_only, excess)

    # --- reports ------------------------------------------------------------------------------

    def link_report(self, now: float) -> list[LinkReport]:
        """Per-robot link quality; ``loss`` is over the interval since the previous report."""
        out = []
        for link in self.links.values():
            r0, l0 = link._marks
            dr, dl = link.received - r0, link.lost - l0
            link._marks = (link.received, link.lost)
            tot = link.received + link.lost
            out.append(LinkReport(
                robot_id=link.robot_id,
                heard=link.last_heard is not None,
                age_s=math.inf if link.last_heard is None else now - link.last_heard,
                received=link.received, lost=link.lost,
                loss=dl / (dr + dl) if dr + dl else math.nan,
                loss_total=link.lost / tot if tot else math.nan,
                rtt_ms=1e3 * _pct(link.rtt_s, 50),
                delay_p50_ms=1e3 * _pct(link.delay_s, 50),
                delay_p99_ms=1e3 * _pct(link.delay_s, 99),
                restarts=link.restarts,
                state=-1 if link.status is None else link.status.state))
        return out

# ---------------------------------------------------------------------------------------------
# Bridge configuration and policies (pure; radio_bridge declares the same names as parameters)

LEVEL_OK, LEVEL_WARN, LEVEL_ERROR = 0, 1, 2      # diagnostic_msgs/DiagnosticStatus levels


@dataclass(frozen=True)
class BridgeParams(Validated):
    """What radio_bridge is configured with (the ROS parameters of the same names).

    Rates in Hz, times in s. ``accel_mode`` / ``accel_gate``: keys of ACCEL_MODES /
    ACCEL_GATES. ``cmd_timeout_s``: with no cmd_vel for that long the robot is sent zero
    (0 = hold the last command forever, as sim_node does). ``deadman_ms``: carried in every
    wheel command; the robot stops by itself if no command arrives for that long (0 = never).
    """

    port: str = '/dev/ttyACM0'
    baudrate: int = 1_000_000
    n_robots: int = 5
    accel_mode: str = 'mag'
    accel_gate: str = 'always'
    tof_hz: int = 20
    status_hz: int = 1
    ping_hz: float = 2.0
    link_hz: float = 1.0
    cmd_refresh_hz: float = 5.0
    cmd_timeout_s: float = 0.0
    deadman_ms: int = 1000
    silent_after_s: float = 1.0
    lost_after_s: float = 5.0
    reconnect_s: float = 0.5
    clock_window_s: float = 5.0
    autostart: bool = True
    stop_on_exit: bool = True
    record_raw: bool = True
    raw_readers: int = 0

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'port': ParamSpec('str', description="the gateway's serial device"),
        'baudrate': ParamSpec('int', 1200, 12_000_000, description='serial baud rate'),
        'n_robots': N_ROBOTS._replace(description='robots 1..n (n_robots of the trial; at '
                                      'most MAX_ROBOT_ID)'),
        'accel_mode': ParamSpec('choice', choices=tuple(ACCEL_MODES), description='the '
                                "robots' accelerometer stream: off, magnitude or x, y, z"),
        'accel_gate': ParamSpec('choice', choices=tuple(ACCEL_GATES), description='when the '
                                'robots stream it: always, or only while stopped'),
        'tof_hz': ParamSpec('int', 0, 50, description='ToF report rate, Hz'),
        'status_hz': ParamSpec('int', 1, 10, description='robot status rate, Hz'),
        'ping_hz': ParamSpec('float', 0.0, 20.0, description='pings per robot, Hz'),
        'link_hz': ParamSpec('float', 0.1, 20.0, description='/radio/link rate, Hz'),
        'cmd_refresh_hz': ParamSpec('float', 0.0, 50.0, description='command re-send rate, '
                                    'Hz (at least two per dead-man time)'),
        'cmd_timeout_s': ParamSpec('float', 0.0, 3600.0, description='no cmd_vel for this '
                                   'long sends zero (0 = hold), s'),
        'deadman_ms': ParamSpec('int', 0, 0xFFFF, description='robot-side command timeout '
                                '(0 = none), ms'),
        'silent_after_s': ParamSpec('float', 0.01, 3600.0, description='WARN after this long '
                                    'unheard, s'),
        'lost_after_s': ParamSpec('float', 0.01, 3600.0, description='ERROR after this long '
                                  'unheard, s (>= silent_after_s)'),
        'reconnect_s': ParamSpec('float', 0.01, 60.0, description='retry period of a missing '
                                 'port, s'),
        'clock_window_s': ParamSpec('float', 0.1, 600.0, description='stamp clock filter '
                                    'window, s'),
        'autostart': ParamSpec('bool', description='start the robots on connection'),
        'stop_on_exit': ParamSpec('bool', description='stop the robots at shutdown'),
        'record_raw': ParamSpec('bool', description='publish /radio/raw_frames'),
        'raw_readers': ParamSpec('int', 0, 100, description='the port opens once '
                                 '/radio/raw_frames has matched this many readers (a '
                                 'recorder: it holds the first frame), or after '
                                 'wait_for_robots_s'),
    }

    def _check_together(self):
        if not self.port:
            raise ValueError(f'port={self.port!r} is not allowed: must be a device path')
        if self.lost_after_s < self.silent_after_s:
            raise ValueError(f'lost_after_s={self.lost_after_s} is out of range: must be in '
                             f'[silent_after_s={self.silent_after_s}, 3600]')
        if self.deadman_ms and self.cmd_refresh_hz * self.deadman_ms < 2000.0:
            raise ValueError(f'cmd_refresh_hz={self.cmd_refresh_hz} is out of range: with '
                             f'deadman_ms={self.deadman_ms} it must be >= '
                             f'{2000.0 / self.deadman_ms:g} (two refreshes per dead-man time)')

    @property
    def robot_ids(self) -> list[int]:
        """Robots 1..n_robots."""
        return list(range(1, self.n_robots + 1))


class CommandHold:
    """The latest body-velocity command of each robot and when to (re)send it.

    ``set`` makes a command due at once; after that it is due every ``1 / refresh_hz`` (0 = never
    again) so the robot's dead-man timer never fires while the PC side is alive; past
    ``timeout_s`` without a new command (if > 0) it is replaced by zero.
    """

    def __init__(self, robot_ids, refresh_hz: float = 5.0, timeout_s: float = 0.0):
        self.refresh = 1.0 / refresh_hz if refresh_hz > 0 else math.inf
        self.timeout_s = float(timeout_s)
        self._cmd = {int(i): None for i in robot_ids}     # (v, omega, t_set)
        self._due = {int(i): math.inf for i in robot_ids}
        self.timeouts = 0

    def set(self, robot_id: int, v: float, omega: float, now: float) -> None:
        """A new command for ``robot_id`` arrived at ``now``."""
        self._cmd[robot_id] = (float(v), float(omega), now)
        self._due[robot_id] = now

    def resend_all(self, now: float) -> None:
        """Make every known command due now (after a reconnection)."""
        for i, c in self._cmd.items():
            if c is not None:
                self._due[i] = now

    def due(self, now: float) -> list[tuple[int, float, float]]:
        """``(robot_id, v, omega)`` to send now."""
        out = []
        for i, c in self._cmd.items():
            if c is None or self._due[i] > now:
                continue
            v, w, t = c
            if self.timeout_s > 0 and now - t > self.timeout_s and (v, w) != (0.0, 0.0):
                self._cmd[i] = (0.0, 0.0, t)
                self.timeouts += 1
                v = w = 0.0
            out.append((i, v, w))
            self._due[i] = now + self.refresh
        return out


def link_level(rep: LinkReport, silent_after_s: float, lost_after_s: float) -> tuple[int, str]:
    """Diagnostic level and message of one robot's link report."""
    if not rep.heard:
        return LEVEL_ERROR, 'never heard'
    if rep.age_s >= lost_after_s:
        return LEVEL_ERROR, f'lost: silent for {rep.age_s:.1f} s'
    if rep.age_s >= silent_after_s:
        return LEVEL_WARN, f'silent for {rep.age_s:.1f} s'
    if rep.loss == rep.loss and rep.loss > 0.2:
        return LEVEL_WARN, f'loss {100 * rep.loss:.0f} %'
    return LEVEL_OK, 'ok'
