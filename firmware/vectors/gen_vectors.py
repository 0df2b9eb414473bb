#!/usr/bin/env python3
"""Generate the protocol test vectors (frames.txt and frames.json) from PROTOCOL.md's rules.

This is the reference encoder of the vectors only; the host codec in hil/ and the firmware's C
parser are tested against its output and never import it. Standard library only.

    python3 firmware/vectors/gen_vectors.py          # rewrite frames.txt and frames.json
    python3 firmware/vectors/gen_vectors.py --check  # exit 1 if the files are not up to date
"""

from __future__ import annotations

import binascii
import csv
import json
import struct
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
FW = HERE.parent


def load_codes() -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    with open(FW / "codes.csv", newline="") as f:
        for row in csv.DictReader(f):
            out.setdefault(row["kind"], {})[row["name"]] = int(row["code"], 0)
    return out


CODES = load_codes()
FLAG = CODES["byte"]["FLAG"]
ESC = CODES["byte"]["ESC"]
MASK = CODES["byte"]["ESC_MASK"]
STOP = CODES["byte"]["STOP"]
ESCAPED = {FLAG, ESC, STOP} | {STOP ^ (1 << i) for i in range(8)}
T = CODES["frame"]
TYPE_NAME = {v: k for k, v in T.items()}
S = CODES["state"]
E = CODES["error"]


def crc16(data: bytes) -> int:
    return binascii.crc_hqx(data, 0)


def check_alphabet() -> None:
    """No byte on the wire except STOP itself may be within one bit of STOP."""
    assert crc16(b"123456789") == 0x31C3
    wire_bytes = (
        {FLAG, ESC} | {b for b in range(256) if b not in ESCAPED} | {b ^ MASK for b in ESCAPED}
    )
    for b in wire_bytes:
        assert b != STOP and bin(b ^ STOP).count("1") >= 2, hex(b)
    for b in ESCAPED:
        assert b ^ MASK not in ESCAPED, hex(b)


def stuff(body: bytes) -> bytes:
    out = bytearray()
    for b in body:
        if b in ESCAPED:
            out += bytes((ESC, b ^ MASK))
        else:
            out.append(b)
    return bytes(out)


def unstuffed(seq: int, ftype: int, payload: bytes) -> bytes:
    head = bytes((len(payload), seq & 0xFF, ftype)) + payload
    return head + crc16(head).to_bytes(2, "big")


def frame(seq: int, ftype: int, payload: bytes = b"") -> bytes:
    return bytes((FLAG,)) + stuff(unstuffed(seq, ftype, payload)) + bytes((FLAG,))


# ---- payload layouts (PROTOCOL.md section 4), little-endian --------------------------------
LAYOUTS: dict[str, tuple[str, list[str]]] = {
    "SYNC": ("", []),
    "ARM": ("<7h", ["q"]),
    "SEGMENT": ("<HH7h", ["id", "duration_ms", "q"]),
    "HOLD": ("", []),
    "RESUME": ("", []),
    "STATUS_REQ": ("", []),
    "DISARM": ("", []),
    "HELLO": (
        "<BIBBBHBBB",
        [
            "version",
            "build_id",
            "reset_cause",
            "queue_depth",
            "rx_window",
            "limits_crc",
            "reason",
            "state",
            "n_joints",
        ],
    ),
    "ACK": ("<BBBB", ["seq", "credit", "state", "flags"]),
    "NAK": ("<BBBB", ["expected", "code", "credit", "state"]),
    "REJECT": ("<BBBBBH", ["seq", "code", "detail", "credit", "state", "segment_id"]),
    "STATUS": (
        "<BBBBBB7hHHHHHHHHHI",
        [
            "state",
            "last_error",
            "queue_fill",
            "credit",
            "flags",
            "expected_seq",
            "q",
            "segment_id",
            "frames_ok",
            "bad_crc",
            "naks",
            "duplicates",
            "segments_queued",
            "segments_executed",
            "rejected",
            "rx_overruns",
            "uptime_ms",
        ],
    ),
}


def encode(name: str, **fields) -> bytes:
    fmt, names = LAYOUTS[name]
    vals: list[int] = []
    for n in names:
        v = fields[n]
        vals.extend(v if n == "q" else [v])
    return struct.pack(fmt, *vals)


def decode(name: str, payload: bytes) -> dict:
    fmt, names = LAYOUTS[name]
    vals = list(struct.unpack(fmt, payload))
    out: dict = {}
    for n in names:
        if n == "q":
            out[n] = vals[:7]
            vals = vals[7:]
        else:
            out[n] = vals.pop(0)
    return out


# ---- limits CRC (PROTOCOL.md section 7) ------------------------------------------------------
def limits_bytes() -> bytes:
    out = bytearray()
    with open(FW / "limits.csv", newline="") as f:
        for row in csv.DictReader(f):
            out += struct.pack(
                "<hhHHHHH",
                round(float(row["min_deg"]) * 10),
                round(float(row["max_deg"]) * 10),
                round(float(row["max_speed_deg_s"]) * 10),
                int(row["centre_us"]),
                round(float(row["us_per_deg"]) * 100),
                int(row["min_us"]),
                int(row["max_us"]),
            )
    return bytes(out)


# ---- the vectors -----------------------------------------------------------------------------
class Vec:
    def __init__(self, name, direction, wire, frames, bad, stops, note):
        self.name, self.dir, self.wire = name, direction, wire
        self.frames, self.bad, self.stops, self.note = frames, bad, stops, note


def good(fseq, tname, **fields):
    payload = encode(tname, **fields) if LAYOUTS[tname][1] else b""
    return (fseq, T[tname], payload)


def build() -> list[Vec]:
    v: list[Vec] = []

    def one(name, direction, fseq, tname, note, **fields):
        s, t, p = good(fseq, tname, **fields)
        v.append(Vec(name, direction, frame(s, t, p), [(s, t, p)], 0, 0, note))

    home = [0, 0, 0, 0, 0, 0, 450]
    one("sync_seq0", "h2b", 0, "SYNC", "resynchronise")
    one("arm_home", "h2b", 0, "ARM", "arm_at_home_gripper_45deg", q=home)
    # a good frame (CRC right) whose payload does not fit its type: the board answers REJECT
    # BAD_LENGTH and changes nothing (PROTOCOL.md section 4)
    bad_sync = (3, T["SYNC"], bytes((1, 2, 3, 4, 5)))
    v.append(
        Vec(
            "sync_with_payload",
            "h2b",
            frame(*bad_sync),
            [bad_sync],
            0,
            0,
            "good_frame_but_sync_has_no_payload_reject_bad_length",
        )
    )
    one(
        "segment_basic",
        "h2b",
        1,
        "SEGMENT",
        "segment_id_1_500ms",
        id=1,
        duration_ms=500,
        q=[100, -200, 300, -400, 500, -600, 300],
    )
    one(
        "segment_limits",
        "h2b",
        2,
        "SEGMENT",
        "targets_at_the_joint_limits",
        id=2,
        duration_ms=30000,
        q=[1700, 1200, -1100, -1800, 1200, -3600, 900],
    )
    # targets whose bytes are in the escaped set: 0x7E 0x7D 0x18 and STOP's neighbours
    one(
        "segment_escapes",
        "h2b",
        0x7E,
        "SEGMENT",
        "every_escaped_byte_value_in_the_body",
        id=0x187D,
        duration_ms=0x1019,
        q=[0x7E7D, 0x1A18, 0x1C10, 0x3808, 0x9858 - 0x10000, 0x0019, 0x7D],
    )
    one("hold", "h2b", 3, "HOLD", "pause")
    one("resume", "h2b", 4, "RESUME", "continue")
    one("status_req", "h2b", 5, "STATUS_REQ", "ask_for_status")
    one("disarm", "h2b", 6, "DISARM", "pulses_off")
    one(
        "segment_seq255",
        "h2b",
        255,
        "SEGMENT",
        "sequence_number_before_wrap",
        id=65535,
        duration_ms=20,
        q=[-1, -2, -3, -4, -5, -6, 0],
    )
    one(
        "segment_out_of_limit",
        "h2b",
        7,
        "SEGMENT",
        "q2_at_121deg_is_out_of_limit",
        id=9,
        duration_ms=5000,
        q=[0, 1210, 0, 0, 0, 0, 450],
    )

    lcrc = crc16(limits_bytes())
    one(
        "hello_boot",
        "b2h",
        0,
        "HELLO",
        "boot_hello_after_external_reset",
        version=1,
        build_id=0x1234ABCD,
        reset_cause=0x02,
        queue_depth=16,
        rx_window=8,
        limits_crc=lcrc,
        reason=0,
        state=S["DISARMED"],
        n_joints=7,
    )
    one(
        "hello_sync",
        "b2h",
        9,
        "HELLO",
        "answer_to_sync",
        version=1,
        build_id=0,
        reset_cause=0x80,
        queue_depth=16,
        rx_window=8,
        limits_crc=lcrc,
        reason=1,
        state=S["MOVING"],
        n_joints=7,
    )
    one("ack", "b2h", 1, "ACK", "ack_seq_1_credit_15", seq=1, credit=15, state=S["MOVING"], flags=0)
    one("ack_dup", "b2h", 2, "ACK", "duplicate_seq", seq=1, credit=15, state=S["MOVING"], flags=1)
    one(
        "nak_gap",
        "b2h",
        3,
        "NAK",
        "resend_from_seq_4",
        expected=4,
        code=E["SEQ_GAP"],
        credit=12,
        state=S["MOVING"],
    )
    one(
        "nak_crc",
        "b2h",
        4,
        "NAK",
        "damaged_frame",
        expected=4,
        code=E["BAD_CRC"],
        credit=12,
        state=S["MOVING"],
    )
    one(
        "reject_limit",
        "b2h",
        5,
        "REJECT",
        "q2_out_of_limit",
        seq=7,
        code=E["OUT_OF_LIMIT"],
        detail=1,
        credit=16,
        state=S["IDLE"],
        segment_id=9,
    )
    one(
        "status",
        "b2h",
        6,
        "STATUS",
        "status_while_moving",
        state=S["MOVING"],
        last_error=E["NONE"],
        queue_fill=3,
        credit=13,
        flags=0b101,
        expected_seq=42,
        q=[100, -200, 300, -400, 500, -600, 300],
        segment_id=40,
        frames_ok=41,
        bad_crc=2,
        naks=2,
        duplicates=1,
        segments_queued=40,
        segments_executed=36,
        rejected=0,
        rx_overruns=0,
        uptime_ms=123456,
    )

    # ---- streams: several frames, noise, STOP bytes
    a = good(10, "HOLD")
    b = good(11, "RESUME")
    fa, fb = frame(*a), frame(*b)
    v.append(Vec("two_frames_shared_flag", "h2b", fa + fb[1:], [a, b], 0, 0, "one_flag_between"))
    v.append(
        Vec(
            "extra_flags",
            "h2b",
            bytes((FLAG, FLAG)) + fa + bytes((FLAG, FLAG)),
            [a],
            0,
            0,
            "empty_frames_are_ignored",
        )
    )
    seg = good(12, "SEGMENT", id=5, duration_ms=100, q=[10, 20, 30, 40, 50, 60, 70])
    fs = frame(*seg)
    mid = len(fs) // 2
    v.append(
        Vec(
            "stop_inside_frame",
            "h2b",
            fs[:mid] + bytes((STOP,)) + fs[mid:],
            [seg],
            0,
            1,
            "stop_byte_is_taken_out_by_the_isr_and_the_frame_survives",
        )
    )
    v.append(Vec("stop_alone", "h2b", bytes((STOP, STOP, STOP)), [], 0, 3, "stop_sent_three_times"))
    v.append(
        Vec(
            "garbage_then_frame",
            "h2b",
            b"\x01\x02\x03" + fa,
            [a],
            1,
            0,
            "leading_garbage_is_one_damaged_frame",
        )
    )

    # ---- damaged frames
    body = unstuffed(*seg)

    def bad(name, wire, note, n_bad=1):
        v.append(Vec(name, "h2b", wire, [], n_bad, 0, note))

    flipped = bytearray(body)
    flipped[5] ^= 0x04
    bad(
        "bad_crc_payload_bit",
        bytes((FLAG,)) + stuff(bytes(flipped)) + bytes((FLAG,)),
        "one_payload_bit_flipped",
    )
    crcbad = bytearray(body)
    crcbad[-1] ^= 0x01
    bad(
        "bad_crc_crc_bit",
        bytes((FLAG,)) + stuff(bytes(crcbad)) + bytes((FLAG,)),
        "crc_low_bit_flipped",
    )
    bad("truncated", fs[:-4] + bytes((FLAG,)), "last_bytes_lost")
    bad("too_short", bytes((FLAG, 0x00, 0x01, FLAG)), "fewer_than_five_bytes")
    longer = bytearray(body)
    longer[0] += 1
    h = bytes(longer[:-2])
    bad(
        "length_mismatch",
        bytes((FLAG,)) + stuff(h + crc16(h).to_bytes(2, "big")) + bytes((FLAG,)),
        "len_field_one_more_than_payload_crc_good",
    )
    bad(
        "escape_then_flag",
        fs[:6] + bytes((ESC, FLAG)) + fa[1:],
        "frame_cut_by_esc_flag_then_good_frame",
    )
    v[-1].frames = [a]
    assert body[4] not in ESCAPED
    bad(
        "escape_not_reserved",
        bytes((FLAG,))
        + stuff(body[:4])
        + bytes((ESC, body[4] ^ MASK))
        + stuff(body[5:])
        + bytes((FLAG,)),
        "needless_escape_of_a_byte_not_in_the_set_crc_good",
    )
    s19 = unstuffed(*good(14, "SEGMENT", id=0x19, duration_ms=100, q=[0] * 7))
    assert s19[3] == 0x19
    raw = bytes((FLAG,)) + stuff(s19[:3]) + bytes((0x19,)) + stuff(s19[4:]) + bytes((FLAG,))
    bad("raw_reserved_byte", raw, "unescaped_0x19_inside_a_frame_crc_good")
    big = good(13, "STATUS_REQ")
    hb = bytes((49, 13, T["STATUS_REQ"])) + bytes(49)
    bad(
        "too_long",
        bytes((FLAG,)) + stuff(hb + crc16(hb).to_bytes(2, "big")) + bytes((FLAG,)),
        "len_49_is_over_the_48_maximum",
    )
    bad(
        "overflow",
        bytes((FLAG,)) + bytes((0x41,)) * 120 + bytes((FLAG,)) + frame(*big),
        "120_bytes_without_flag_then_a_good_frame",
    )
    v[-1].frames = [big]
    return v


def hexs(b: bytes) -> str:
    return b.hex().upper() if b else "-"


def fields_of(t: int, p: bytes) -> dict:
    name = TYPE_NAME[t]
    return decode(name, p) if LAYOUTS[name][1] else {}


def write_txt(vecs: list[Vec]) -> str:
    lines = [
        "# ESACO protocol test vectors, protocol version 1. GENERATED by gen_vectors.py: do not edit.",
        "# Read by firmware/test/test_host.c and by the Python tests. One record per line, tokens",
        "# separated by one space, key=value, no spaces inside a value, lists comma-separated.",
        "# C crc=<hex> data=<hex>                   CRC-16/XMODEM check",
        "# L crc=<hex> bytes=<hex>                  limits record and its CRC (PROTOCOL.md 7)",
        "# V name= dir=h2b|b2h wire=<hex> ok=<n> bad=<n> stops=<n> note=   bytes on the wire, fed in",
        "#   order through the receive interrupt's STOP filter and the frame parser: ok good frames,",
        "#   bad damaged frames, stops STOP bytes",
        "# F seq= type=<NAME> code=<hex> payload=<hex>|- [f.<field>=<value> ...]  each good frame",
        "#   of the V line above, in order, with its decoded fields",
        "",
        f"C crc=31C3 data={b'123456789'.hex().upper()}",
        f"L crc={crc16(limits_bytes()):04X} bytes={limits_bytes().hex().upper()}",
    ]
    for x in vecs:
        lines.append(
            f"V name={x.name} dir={x.dir} wire={hexs(x.wire)} ok={len(x.frames)} bad={x.bad} "
            f"stops={x.stops} note={x.note}"
        )
        for s, t, p in x.frames:
            toks = [f"F seq={s} type={TYPE_NAME[t]} code={t:02X} payload={hexs(p)}"]
            for k, val in fields_of(t, p).items():
                toks.append(
                    f"f.{k}=" + (",".join(map(str, val)) if isinstance(val, list) else str(val))
                )
            lines.append(" ".join(toks))
    return "\n".join(lines) + "\n"


def write_json(vecs: list[Vec]) -> str:
    doc = {
        "protocol_version": 1,
        "generated_by": "firmware/vectors/gen_vectors.py (same content as frames.txt)",
        "crc_check": {"data": b"123456789".hex().upper(), "crc": 0x31C3},
        "limits": {"bytes": limits_bytes().hex().upper(), "crc": crc16(limits_bytes())},
        "vectors": [
            {
                "name": x.name,
                "dir": x.dir,
                "wire": x.wire.hex().upper(),
                "ok": len(x.frames),
                "bad": x.bad,
                "stops": x.stops,
                "note": x.note,
                "frames": [
                    {
                        "seq": s,
                        "type": TYPE_NAME[t],
                        "code": t,
                        "payload": p.hex().upper(),
                        "fields": fields_of(t, p),
                    }
                    for s, t, p in x.frames
                ],
            }
            for x in vecs
        ],
    }
    return json.dumps(doc, indent=1) + "\n"


def main() -> int:
    check_alphabet()
    vecs = build()
    txt, js = write_txt(vecs), write_json(vecs)
    if "--check" in sys.argv:
        ok = (HERE / "frames.txt").read_text() == txt and (HERE / "frames.json").read_text() == js
        print("vectors up to date" if ok else "vectors STALE: run gen_vectors.py")
        return 0 if ok else 1
    (HERE / "frames.txt").write_text(txt)
    (HERE / "frames.json").write_text(js)
    print(f"wrote {len(vecs)} vectors")
    return 0


if __name__ == "__main__":
    sys.exit(main())
