"""Property tests of protocol v1 (hypothesis, derandomized so a run is reproducible).

* every message round-trips through payload and serial frame, within 32 bytes;
* decoding is canonical: anything that decodes re-encodes to exactly the same bytes;
* arbitrary bytes never raise from the stream decoder, and every non-empty chunk between
  delimiters is counted exactly once, as a frame or as a rejected chunk;
* a corruption (bit flips, inserted, deleted or duplicated bytes, truncation) anywhere inside
  one frame of a stream costs that frame only: every other frame is decoded, in order.
"""

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st

from swarm_sim.core import protocol as P

SETTINGS = settings(derandomize=True, max_examples=300, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])

u8, u16, u32 = (st.integers(0, 2**b - 1) for b in (8, 16, 32))
i16 = st.integers(-2**15, 2**15 - 1)
rid = st.integers(1, 250)

uplink = st.one_of(
    st.builds(P.AccelMag, rid, u16, u16, st.lists(u16, min_size=1, max_size=13).map(tuple)),
    st.builds(P.AccelXyz, rid, u16, u16, st.integers(1, 4).flatmap(
        lambda n: st.lists(i16, min_size=3 * n, max_size=3 * n).map(tuple))),
    st.builds(P.Tof, rid, u16, u16, st.tuples(u16, u16, u16)),
    st.builds(P.Heartbeat, rid, u16, u32, u32, u32),
    st.builds(P.Status, rid, u16, u32, u16, st.integers(0, 2), st.integers(0, 2),
              st.integers(0, 1), u16, u16, u16, u16, u8),
)
downlink = st.one_of(
    st.builds(P.WheelCmd, rid, u16, i16, i16, u16),
    st.builds(P.Ping, rid, u16, u32),
    st.builds(P.Start, rid, u16, st.integers(0, 2), st.integers(0, 1), st.integers(0, 50),
              st.integers(0, 10)),
    st.builds(P.Stop, rid, u16),
)
frames = st.one_of(
    st.builds(P.RadioRx, uplink, u32, st.integers(0, 5), u8),
    st.builds(P.RadioTx, downlink),
    st.builds(P.GatewayStatus, u32, u32, u16, u32, u16, u16, u8),
)


@SETTINGS
@given(st.one_of(uplink, downlink))
def test_payload_round_trip(msg):
    b = P.encode_payload(msg)
    assert 4 <= len(b) <= 32
    assert P.decode_payload(b) == msg


@SETTINGS
@given(frames)
def test_frame_round_trip(frame):
    wire = P.encode_frame(frame)
    assert wire[0] == 0 and wire[-1] == 0 and 0 not in wire[1:-1]
    assert len(wire) - 2 <= P.MAX_ENCODED
    assert P.decode_frame(wire[1:-1]) == frame
    dec = P.FrameDecoder()
    assert [d.frame for d in dec.feed(wire)] == [frame]


@SETTINGS
@given(st.binary(max_size=40))
def test_payload_decoding_is_canonical_or_a_protocol_error(data):
    try:
        msg = P.decode_payload(data)
    except P.ProtocolError as e:
        assert e.reason in P.ERROR_REASONS
        return
    assert P.encode_payload(msg) == data


@SETTINGS
@given(st.one_of(st.binary(max_size=80),
                 frames.map(lambda f: P.encode_frame(f)[1:-1]).flatmap(
                     lambda w: st.tuples(st.integers(0, len(w) - 1), st.integers(1, 255)).map(
                         lambda p: w[:p[0]] + bytes([w[p[0]] ^ p[1]]) + w[p[0] + 1:]))))
def test_frame_decoding_is_canonical_or_a_protocol_error(raw):
    try:
        frame = P.decode_frame(raw)
    except P.ProtocolError as e:
        assert e.reason in P.ERROR_REASONS
        return
    assert P.cobs_encode(P.encode_body(frame)) == raw


def _chunks(data: bytes):
    """Independent count of what the decoder must report for a stream: complete non-empty
    chunks, plus an unterminated tail already longer than the limit."""
    parts = data.split(b'\x00')
    complete = [p for p in parts[:-1] if p]
    return len(complete) + (1 if len(parts[-1]) > P.MAX_ENCODED else 0)


@SETTINGS
@given(st.binary(max_size=600), st.lists(st.integers(1, 64), max_size=20))
def test_arbitrary_bytes_never_raise_and_every_chunk_is_counted(data, cuts):
    whole = P.FrameDecoder()
    out = whole.feed(data)
    assert len(out) == _chunks(data)
    assert whole.stats.frames_ok + whole.stats.frames_bad == len(out)
    assert all((d.frame is None) != (d.error is None) for d in out)
    # the same stream fed in arbitrary pieces gives the same result
    pieces = P.FrameDecoder()
    got, pos = [], 0
    for c in cuts:
        got += pieces.feed(data[pos:pos + c])
        pos += c
    got += pieces.feed(data[pos:])
    assert got == out and pieces.stats == whole.stats


corruption = st.one_of(
    st.tuples(st.just('flip'), st.integers(0, 10**6), st.integers(1, 255)),
    st.tuples(st.just('insert'), st.integers(0, 10**6), st.binary(min_size=1, max_size=70)),
    st.tuples(st.just('delete'), st.integers(0, 10**6), st.integers(1, 8)),
    st.tuples(st.just('repeat'), st.integers(0, 10**6), st.integers(1, 8)),
    st.tuples(st.just('truncate'), st.integers(0, 10**6), st.just(0)),
)


def _corrupt(frame_wire: bytes, op) -> bytes:
    kind, pos, arg = op
    n = len(frame_wire)
    if kind == 'flip':
        i = pos % n
        return frame_wire[:i] + bytes([frame_wire[i] ^ arg]) + frame_wire[i + 1:]
    if kind == 'insert':             # strictly inside the frame: after its leading delimiter
        i = 1 + pos % (n - 1)
        return frame_wire[:i] + arg + frame_wire[i:]
    if kind == 'delete':
        i = pos % n
        return frame_wire[:i] + frame_wire[i + arg:]
    if kind == 'repeat':
        i = pos % n
        return frame_wire[:i + arg] + frame_wire[i:]
    i = pos % n                      # truncate: the rest of this frame never arrives
    return frame_wire[:i]


@SETTINGS
@given(st.lists(frames, min_size=2, max_size=8), st.integers(0, 7), corruption,
       st.binary(max_size=30))
def test_a_corrupted_frame_costs_only_itself(fs, k, op, noise):
    k %= len(fs)
    wires = [P.encode_frame(f) for f in fs]
    bad = _corrupt(wires[k], op)
    # garbage may also sit between frames (a lost delimiter pair, line noise at plug-in)
    stream = b''.join(wires[:k]) + noise + bad + b''.join(wires[k + 1:])
    dec = P.FrameDecoder()
    out = [d.frame for d in dec.feed(stream) if d.frame is not None]
    others = fs[:k] + fs[k + 1:]
    if len(out) == len(fs):            # the corruption happened to leave frame k intact
        assert out == fs
    else:
        assert out == others
        assert dec.stats.frames_bad >= 1 or bad.strip(b'\x00') == b'' or op[0] == 'truncate'


@SETTINGS
@given(st.lists(frames, min_size=1, max_size=6), st.lists(st.binary(max_size=50), min_size=1,
                                                          max_size=6))
def test_garbage_between_frames_loses_nothing(fs, garbage):
    stream = b''.join(g + P.encode_frame(f) for f, g in zip(fs, garbage + [b''] * len(fs)))
    dec = P.FrameDecoder()
    out = [d.frame for d in dec.feed(stream) if d.frame is not None]
    assert out == fs
