"""The board protocol codec (firmware/PROTOCOL.md): framing, byte stuffing, CRC, message types.

Reserved bytes, frame types, states and error codes are read from `firmware/codes.csv`, the same
table the firmware is built from, so the two sides cannot drift apart silently. Bad input never
raises anything but `ProtocolError`, whose message is one line.
"""

from __future__ import annotations

import binascii
import csv
import struct
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import ClassVar

FIRMWARE_DIR = Path(__file__).resolve().parents[1] / "firmware"
CODES_CSV = FIRMWARE_DIR / "codes.csv"
LIMITS_CSV = FIRMWARE_DIR / "limits.csv"

N_JOINTS = 7  # q1..q6 and the gripper
MAX_PAYLOAD = 48


class ProtocolError(ValueError):
    """A frame or a message that does not follow PROTOCOL.md. The message is one line."""


# -- the shared tables --------------------------------------------------------------------------


@dataclass(frozen=True)
class Codes:
    """firmware/codes.csv, by kind: name -> code, and code -> name / LCD text."""

    byte: dict[str, int]
    state: dict[str, int]
    error: dict[str, int]
    frame: dict[str, int]
    reset: dict[str, int]
    lcd: dict[tuple[str, int], str]

    def name(self, kind: str, code: int) -> str:
        for n, c in getattr(self, kind).items():
            if c == code:
                return n
        return f"{kind}#{code}"


def load_codes(path: Path = CODES_CSV) -> Codes:
    tables: dict[str, dict[str, int]] = {
        k: {} for k in ("byte", "state", "error", "frame", "reset")
    }
    lcd: dict[tuple[str, int], str] = {}
    try:
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                kind = row["kind"].strip()
                if kind not in tables:
                    continue
                code = int(row["code"], 0)
                tables[kind][row["name"].strip()] = code
                if row.get("lcd"):
                    lcd[(kind, code)] = row["lcd"].strip()
    except (OSError, KeyError, ValueError) as e:
        raise ProtocolError(f"cannot read the protocol codes from {path}: {e}") from None
    return Codes(lcd=lcd, **tables)


CODES = load_codes()
FLAG = CODES.byte["FLAG"]
ESC = CODES.byte["ESC"]
ESC_MASK = CODES.byte["ESC_MASK"]
STOP_BYTE = CODES.byte["STOP"]
# PROTOCOL.md section 2: FLAG, ESC, STOP and the eight one-bit neighbours of STOP
ESCAPED = frozenset({FLAG, ESC, STOP_BYTE} | {STOP_BYTE ^ (1 << i) for i in range(8)})
STATE = CODES.state
ERROR = CODES.error


@dataclass(frozen=True)
class JointLimit:
    name: str
    min_deg: float
    max_deg: float
    max_speed_deg_s: float
    centre_us: float
    us_per_deg: float
    min_us: float
    max_us: float
    pin: str  # e.g. "PD4"

    def angle_from_us(self, width_us: float) -> float:
        return (width_us - self.centre_us) / self.us_per_deg


def load_limits(path: Path = LIMITS_CSV) -> tuple[JointLimit, ...]:
    try:
        with open(path, newline="") as f:
            rows = sorted(csv.DictReader(f), key=lambda r: int(r["index"]))
        return tuple(
            JointLimit(
                r["joint"],
                float(r["min_deg"]),
                float(r["max_deg"]),
                float(r["max_speed_deg_s"]),
                float(r["centre_us"]),
                float(r["us_per_deg"]),
                float(r["min_us"]),
                float(r["max_us"]),
                r["pin"].strip(),
            )
            for r in rows
        )
    except (OSError, KeyError, ValueError) as e:
        raise ProtocolError(f"cannot read the joint limits from {path}: {e}") from None


def crc16(data: bytes) -> int:
    """CRC-16/XMODEM (avr-libc _crc_xmodem_update); 0x31C3 for b"123456789"."""
    return binascii.crc_hqx(data, 0)


def limits_crc(limits: tuple[JointLimit, ...]) -> int:
    """The HELLO `limits_crc` for a limits table (PROTOCOL.md section 7)."""
    raw = b"".join(
        struct.pack(
            "<hhHHHHH",
            round(j.min_deg * 10),
            round(j.max_deg * 10),
            round(j.max_speed_deg_s * 10),
            round(j.centre_us),
            round(j.us_per_deg * 100),
            round(j.min_us),
            round(j.max_us),
        )
        for j in limits
    )
    return crc16(raw)


# -- messages -----------------------------------------------------------------------------------


def _q(values) -> tuple[int, ...]:
    q = tuple(int(v) for v in values)
    if len(q) != N_JOINTS:
        raise ProtocolError(f"expected {N_JOINTS} joint values, got {len(q)}")
    for v in q:
        if not -32768 <= v <= 32767:
            raise ProtocolError(f"joint value {v} deci-degrees does not fit in int16")
    return q


@dataclass(frozen=True)
class Message:
    TYPE: ClassVar[int]
    FORMAT: ClassVar[str] = ""

    def payload(self) -> bytes:
        try:
            return struct.pack("<" + self.FORMAT, *self._flat())
        except struct.error as e:
            raise ProtocolError(f"{type(self).__name__}: a field is out of range ({e})") from None

    def _flat(self) -> list[int]:
        out: list[int] = []
        for f in fields(self):
            v = getattr(self, f.name)
            out.extend(v if isinstance(v, tuple) else [v])
        return out

    @classmethod
    def from_payload(cls, payload: bytes) -> Message:
        size = struct.calcsize("<" + cls.FORMAT)
        if len(payload) != size:
            raise ProtocolError(f"{cls.__name__} payload is {len(payload)} bytes, expected {size}")
        values = list(struct.unpack("<" + cls.FORMAT, payload))
        kwargs = {}
        for f in fields(cls):
            if f.metadata.get("joints"):
                kwargs[f.name] = tuple(values[:N_JOINTS])
                del values[:N_JOINTS]
            else:
                kwargs[f.name] = values.pop(0)
        return cls(**kwargs)


def _joints():
    return field(metadata={"joints": True})


@dataclass(frozen=True)
class Sync(Message):
    TYPE = CODES.frame["SYNC"]


@dataclass(frozen=True)
class Arm(Message):
    TYPE = CODES.frame["ARM"]
    FORMAT = "7h"
    q_ddeg: tuple[int, ...] = _joints()

    def __post_init__(self):
        object.__setattr__(self, "q_ddeg", _q(self.q_ddeg))


@dataclass(frozen=True)
class Segment(Message):
    TYPE = CODES.frame["SEGMENT"]
    FORMAT = "HH7h"
    segment_id: int
    duration_ms: int
    q_ddeg: tuple[int, ...] = _joints()

    def __post_init__(self):
        object.__setattr__(self, "q_ddeg", _q(self.q_ddeg))


@dataclass(frozen=True)
class Hold(Message):
    TYPE = CODES.frame["HOLD"]


@dataclass(frozen=True)
class Resume(Message):
    TYPE = CODES.frame["RESUME"]


@dataclass(frozen=True)
class StatusReq(Message):
    TYPE = CODES.frame["STATUS_REQ"]


@dataclass(frozen=True)
class Disarm(Message):
    TYPE = CODES.frame["DISARM"]


@dataclass(frozen=True)
class Hello(Message):
    TYPE = CODES.frame["HELLO"]
    FORMAT = "BIBBBHBBB"
    version: int
    build_id: int
    reset_cause: int
    queue_depth: int
    rx_window: int
    limits_crc: int
    reason: int
    state: int
    n_joints: int


@dataclass(frozen=True)
class Ack(Message):
    TYPE = CODES.frame["ACK"]
    FORMAT = "BBBB"
    seq: int
    credit: int
    state: int
    flags: int


@dataclass(frozen=True)
class Nak(Message):
    TYPE = CODES.frame["NAK"]
    FORMAT = "BBBB"
    expected: int
    code: int
    credit: int
    state: int


@dataclass(frozen=True)
class Reject(Message):
    TYPE = CODES.frame["REJECT"]
    FORMAT = "BBBBBH"
    seq: int
    code: int
    detail: int
    credit: int
    state: int
    segment_id: int


@dataclass(frozen=True)
class Status(Message):
    TYPE = CODES.frame["STATUS"]
    FORMAT = "BBBBBB7hHHHHHHHHHI"
    state: int
    last_error: int
    queue_fill: int
    credit: int
    flags: int
    expected_seq: int
    q_ddeg: tuple[int, ...] = _joints()
    segment_id: int = 0
    frames_ok: int = 0
    bad_crc: int = 0
    naks: int = 0
    duplicates: int = 0
    segments_queued: int = 0
    segments_executed: int = 0
    rejected: int = 0
    rx_overruns: int = 0
    uptime_ms: int = 0

    @property
    def state_name(self) -> str:
        return CODES.name("state", self.state)

    @property
    def error_name(self) -> str:
        return CODES.name("error", self.last_error)

    @property
    def q_deg(self) -> tuple[float, ...]:
        return tuple(v / 10 for v in self.q_ddeg)


@dataclass(frozen=True)
class Malformed:
    """A frame with a good CRC and a known type whose payload does not have that type's length
    (a SYNC with a payload, say). The board refuses one with REJECT BAD_LENGTH and changes
    nothing; the codec keeps it as it came, and can encode one (for tests)."""

    type_code: int
    raw: bytes
    reason: str = ""

    @property
    def TYPE(self) -> int:  # noqa: N802 (the Message interface)
        return self.type_code

    @property
    def type_name(self) -> str:
        return CODES.name("frame", self.type_code)

    def payload(self) -> bytes:
        return self.raw


MESSAGE_TYPES: dict[int, type[Message]] = {
    cls.TYPE: cls
    for cls in (
        Sync,
        Arm,
        Segment,
        Hold,
        Resume,
        StatusReq,
        Disarm,
        Hello,
        Ack,
        Nak,
        Reject,
        Status,
    )
}


# -- frames -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Frame:
    seq: int
    message: Message | Malformed


def stuff(data: bytes) -> bytes:
    out = bytearray()
    for b in data:
        if b in ESCAPED:
            out += bytes((ESC, b ^ ESC_MASK))
        else:
            out.append(b)
    return bytes(out)


def encode(seq: int, message: Message) -> bytes:
    """One frame as the bytes on the wire, opening and closing flag included."""
    if not 0 <= seq <= 255:
        raise ProtocolError(f"sequence number {seq} is not 0..255")
    payload = message.payload()
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"payload of {len(payload)} bytes is over {MAX_PAYLOAD}")
    body = bytes((len(payload), seq, message.TYPE)) + payload
    body += crc16(body).to_bytes(2, "big")
    return bytes((FLAG,)) + stuff(body) + bytes((FLAG,))


def decode_body(body: bytes) -> Frame:
    """Check and decode an unstuffed frame (LEN..CRC)."""
    if len(body) < 5:
        raise ProtocolError(f"frame of {len(body)} bytes is too short (at least 5)")
    length, seq, typ = body[0], body[1], body[2]
    if length > MAX_PAYLOAD:
        raise ProtocolError(f"length field {length} is over {MAX_PAYLOAD}")
    if len(body) != length + 5:
        raise ProtocolError(f"frame has {len(body)} bytes but its length field says {length + 5}")
    if crc16(body) != 0:
        raise ProtocolError(f"bad CRC (frame {body[:-2].hex()} crc {body[-2:].hex()})")
    cls = MESSAGE_TYPES.get(typ)
    if cls is None:
        raise ProtocolError(f"unknown frame type 0x{typ:02x}")
    try:
        return Frame(seq, cls.from_payload(body[3:-2]))
    except ProtocolError as e:
        return Frame(seq, Malformed(typ, bytes(body[3:-2]), str(e)))


def unstuff(data: bytes) -> bytes:
    out = bytearray()
    it = iter(data)
    for b in it:
        if b == ESC:
            nxt = next(it, None)
            if nxt is None:
                raise ProtocolError("frame ends with an escape byte")
            v = nxt ^ ESC_MASK
            if v not in ESCAPED:
                raise ProtocolError(
                    f"escape of 0x{nxt:02x} gives 0x{v:02x}, which is never escaped"
                )
            out.append(v)
        elif b in ESCAPED:
            raise ProtocolError(f"unescaped reserved byte 0x{b:02x} inside a frame")
        else:
            out.append(b)
    return bytes(out)


def decode(wire: bytes) -> Frame:
    """Decode exactly one frame given as wire bytes (flags optional at either end)."""
    data = bytes(wire)
    if data[:1] == bytes((FLAG,)):
        data = data[1:]
    if data[-1:] == bytes((FLAG,)):
        data = data[:-1]
    if FLAG in data:
        raise ProtocolError("more than one frame in the input")
    return decode_body(unstuff(data))


@dataclass(frozen=True)
class BadFrame:
    """A damaged frame seen by the stream decoder, with the reason."""

    reason: str
    raw: bytes


class FrameDecoder:
    """Turns a byte stream into Frames and BadFrames; never raises on bad input."""

    MAX_WIRE = 2 * (MAX_PAYLOAD + 5)

    def __init__(self, *, strip_stop: bool = False) -> None:
        """strip_stop: take STOP bytes out before parsing, as the board's receive interrupt does
        (for reading host-to-board streams); they are counted in `stops`."""
        self._buf = bytearray()
        self._overlong = False
        self._strip_stop = strip_stop
        self.stops = 0

    def feed(self, data: bytes) -> list[Frame | BadFrame]:
        out: list[Frame | BadFrame] = []
        for b in data:
            if self._strip_stop and b == STOP_BYTE:
                self.stops += 1
            elif b == FLAG:
                if self._overlong:
                    out.append(BadFrame("frame too long", bytes(self._buf)))
                elif self._buf:
                    raw = bytes(self._buf)
                    try:
                        out.append(decode_body(unstuff(raw)))
                    except ProtocolError as e:
                        out.append(BadFrame(str(e), raw))
                self._buf.clear()
                self._overlong = False
            elif not self._overlong:
                self._buf.append(b)
                if len(self._buf) > self.MAX_WIRE:
                    self._overlong = True
                    self._buf.clear()
        return out
