"""The host codec against the shared test vectors (firmware/vectors/frames.txt) and properties."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil import protocol as p

VECTORS = Path(p.FIRMWARE_DIR) / "vectors" / "frames.txt"
FIELD_ALIASES = {"id": "segment_id", "q": "q_ddeg"}


def read_vectors():
    if not VECTORS.exists():
        pytest.skip(f"no test vectors at {VECTORS}")
    records, current = [], None
    for line in VECTORS.read_text().splitlines():
        if not line or line.startswith("#"):
            continue
        kind, *tokens = line.split(" ")
        kv = dict(t.split("=", 1) for t in tokens)
        if kind == "V":
            current = {**kv, "frames": []}
            records.append(current)
        elif kind == "F":
            current["frames"].append(kv)
        elif kind in ("C", "L"):
            records.append({"kind": kind, **kv})
    return records


def test_crc_check_value_is_0x31c3():
    assert p.crc16(b"123456789") == 0x31C3
    for r in read_vectors():
        if r.get("kind") == "C":
            assert p.crc16(bytes.fromhex(r["data"])) == int(r["crc"], 16)


def test_limits_crc_matches_the_vectors_and_limits_csv():
    rec = next(r for r in read_vectors() if r.get("kind") == "L")
    assert p.crc16(bytes.fromhex(rec["bytes"])) == int(rec["crc"], 16)
    assert p.limits_crc(p.load_limits()) == int(rec["crc"], 16)


def _vector_ids():
    try:
        return [r["name"] for r in read_vectors() if "name" in r]
    except pytest.skip.Exception:
        return []


@pytest.mark.parametrize("name", _vector_ids())
def test_vector_decodes_to_its_listed_frames(name):
    rec = next(r for r in read_vectors() if r.get("name") == name)
    dec = p.FrameDecoder(strip_stop=rec["dir"] == "h2b")
    out = dec.feed(bytes.fromhex(rec["wire"]))
    good = [f for f in out if isinstance(f, p.Frame)]
    bad = [f for f in out if isinstance(f, p.BadFrame)]
    assert (len(good), len(bad), dec.stops) == (int(rec["ok"]), int(rec["bad"]), int(rec["stops"]))
    for frame, want in zip(good, rec["frames"], strict=True):
        assert frame.seq == int(want["seq"])
        if isinstance(frame.message, p.Malformed):  # a good frame, a payload its type lacks
            assert frame.message.type_name == want["type"]
            assert not int(rec["bad"])
        else:
            assert type(frame.message).__name__.upper().replace("REQ", "_REQ") == want["type"]
        payload = "" if want["payload"] == "-" else want["payload"]
        assert frame.message.payload().hex().upper() == payload.upper()
        for key, value in want.items():
            if key.startswith("f."):
                attr = FIELD_ALIASES.get(key[2:], key[2:])
                got = getattr(frame.message, attr)
                expect = tuple(int(v) for v in value.split(",")) if "," in value else int(value)
                assert got == expect, key


def _clean_frame_ids():
    """The vectors that are exactly one good frame (no damage, no STOP byte, two flags)."""
    try:
        return [
            r["name"]
            for r in read_vectors()
            if "name" in r
            and int(r["ok"]) == 1
            and not int(r["bad"])
            and not int(r["stops"])
            and bytes.fromhex(r["wire"]).count(p.FLAG) == 2
        ]
    except pytest.skip.Exception:
        return []


@pytest.mark.parametrize("name", _clean_frame_ids())
def test_encoding_the_decoded_frame_gives_the_vector_bytes(name):
    rec = next(r for r in read_vectors() if r.get("name") == name)
    (frame,) = p.FrameDecoder().feed(bytes.fromhex(rec["wire"]))
    assert p.encode(frame.seq, frame.message).hex().upper() == rec["wire"].upper()


# -- properties ---------------------------------------------------------------------------------

q7 = st.tuples(*[st.integers(-32768, 32767)] * 7)
u8, u16 = st.integers(0, 255), st.integers(0, 65535)
messages = st.one_of(
    st.builds(p.Sync),
    st.builds(p.Hold),
    st.builds(p.Resume),
    st.builds(p.StatusReq),
    st.builds(p.Disarm),
    st.builds(p.Arm, q7),
    st.builds(p.Segment, u16, u16, q7),
    st.builds(p.Ack, u8, u8, u8, u8),
    st.builds(p.Nak, u8, u8, u8, u8),
    st.builds(p.Reject, u8, u8, u8, u8, u8, u16),
    st.builds(p.Hello, u8, st.integers(0, 2**32 - 1), u8, u8, u8, u16, u8, u8, u8),
    st.builds(p.Status, u8, u8, u8, u8, u8, u8, q7, *[u16] * 9, st.integers(0, 2**32 - 1)),
)


@given(seq=u8, msg=messages)
def test_any_message_survives_encode_then_decode(seq, msg):
    wire = p.encode(seq, msg)
    assert p.decode(wire) == p.Frame(seq, msg)
    assert p.FrameDecoder().feed(wire) == [p.Frame(seq, msg)]


@given(seq=u8, msg=messages)
def test_no_stop_byte_and_no_one_bit_neighbour_of_it_inside_a_frame(seq, msg):
    wire = p.encode(seq, msg)
    for b in wire:
        assert bin(b ^ p.STOP_BYTE).count("1") > 1


@settings(max_examples=300)
@given(seq=u8, msg=messages, data=st.data())
def test_a_garbled_frame_is_rejected_with_a_clear_error_never_a_traceback(seq, msg, data):
    wire = bytearray(p.encode(seq, msg))
    pos = data.draw(st.integers(1, len(wire) - 2))
    how = data.draw(st.sampled_from(["flip", "drop", "insert"]))
    if how == "flip":
        wire[pos] ^= 1 << data.draw(st.integers(0, 7))
    elif how == "drop":
        del wire[pos]
    else:
        wire.insert(pos, data.draw(st.integers(0, 255)))
    out = p.FrameDecoder().feed(bytes(wire))
    for item in out:
        if isinstance(item, p.BadFrame):
            assert item.reason and "\n" not in item.reason
    good = [f for f in out if isinstance(f, p.Frame)]
    # a CRC-16 catches every error of up to 3 bits and every burst up to 16 bits in one frame
    assert good == [] or (how == "insert" and good == [p.Frame(seq, msg)])


@given(st.binary(max_size=200))
def test_random_bytes_never_raise_from_the_decoder(data):
    for item in p.FrameDecoder().feed(data):
        assert isinstance(item, (p.Frame, p.BadFrame))


@given(st.binary(max_size=80))
def test_decode_of_garbage_raises_only_protocol_error_with_one_line(data):
    try:
        p.decode(data)
    except p.ProtocolError as e:
        assert str(e) and "\n" not in str(e)
