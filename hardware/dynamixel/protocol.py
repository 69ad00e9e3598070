"""DYNAMIXEL Protocol 2.0 packets: encode, decode, CRC-16 and byte stuffing.

Our own codec, independent of dynamixel-sdk: the emulator speaks it, and the golden tests pin it
to the examples of the ROBOTIS e-Manual. A packet on the wire is::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM... | CRC_L CRC_H

LEN counts the (stuffed) instruction, parameters and CRC. The CRC-16 (polynomial 0x8005,
initial value 0, not reflected) covers everything from the header to the last parameter, after
stuffing. Stuffing inserts an extra ``FD`` after every ``FF FF FD`` inside INST..PARAM so that
the header pattern never appears in a body. A status packet has INST 0x55 and its first
parameter is the error byte.
"""

from __future__ import annotations

import dataclasses
import enum
import struct

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
MAX_LENGTH = 1024  # longest LEN field accepted (the SDK's RXPACKET_MAX_LEN)
_PATTERN = b"\xff\xff\xfd"


class Instruction(enum.IntEnum):
    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    STATUS = 0x55
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93


class StatusError(enum.IntEnum):
    """Low seven bits of a status packet's error byte (an error number, not a bit set)."""

    NONE = 0
    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7


ALERT = 0x80  # bit 7 of the error byte: the device has a hardware error (see Hardware Error Status)

_STATUS_ERROR_TEXT = {
    StatusError.RESULT_FAIL: "result fail (instruction could not be processed)",
    StatusError.INSTRUCTION: "instruction error (undefined instruction, or ACTION without REG_WRITE)",
    StatusError.CRC: "CRC error",
    StatusError.DATA_RANGE: "data range error (value outside the item's range)",
    StatusError.DATA_LENGTH: "data length error (data shorter than the item)",
    StatusError.DATA_LIMIT: "data limit error (value beyond a limit item, e.g. a position limit)",
    StatusError.ACCESS: "access error (undefined or read-only address, or EEPROM write with "
                        "torque on)",
}

# Hardware Error Status (address 70) bits, X series.
HARDWARE_ERROR_BITS = {
    0: "input voltage error",
    2: "overheating error",
    3: "motor encoder error",
    4: "electrical shock error",
    5: "overload error",
}


class ProtocolError(ValueError):
    """Bytes that are not a valid Protocol 2.0 packet (says which check failed)."""


def crc16(data: bytes | bytearray) -> int:
    """CRC-16 of Protocol 2.0: polynomial 0x8005, initial value 0, no reflection, no final xor."""
    crc = 0
    for byte in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def _crc_table() -> list[int]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return table


_CRC_TABLE = _crc_table()


def stuff(body: bytes) -> bytes:
    """Insert ``FD`` after every ``FF FF FD`` of an instruction+parameters body."""
    if _PATTERN not in body:
        return bytes(body)
    out = bytearray()
    for i, byte in enumerate(body):
        out.append(byte)
        if byte == 0xFD and i >= 2 and body[i - 2:i] == b"\xff\xff":
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove the ``FD`` that stuffing inserted after each ``FF FF FD`` (inverse of :func:`stuff`)."""
    if _PATTERN + b"\xfd" not in body:
        return bytes(body)
    out = bytearray()
    for i, byte in enumerate(body):
        if byte == 0xFD and i >= 3 and body[i - 3:i] == _PATTERN:
            continue
        out.append(byte)
    return bytes(out)


@dataclasses.dataclass(frozen=True)
class Packet:
    """A decoded packet. ``params`` are unstuffed; for STATUS they exclude the error byte."""

    id: int
    instruction: int
    params: bytes = b""
    error: int = 0

    @property
    def is_status(self) -> bool:
        return self.instruction == Instruction.STATUS


def encode(dxl_id: int, instruction: int, params: bytes = b"", *, stuffed: bool = True) -> bytes:
    """One packet on the wire. ``stuffed=False`` sends the body as is (what some hosts do)."""
    if not 0 <= dxl_id <= BROADCAST_ID:
        raise ValueError(f"DYNAMIXEL ID must be 0..{BROADCAST_ID}, got {dxl_id}")
    body = bytes([instruction]) + bytes(params)
    if stuffed:
        body = stuff(body)
    length = len(body) + 2
    if length > MAX_LENGTH:
        raise ValueError(f"packet too long: LEN {length} > {MAX_LENGTH}")
    head = HEADER + bytes([dxl_id]) + struct.pack("<H", length) + body
    return head + struct.pack("<H", crc16(head))


def encode_status(dxl_id: int, error: int = 0, params: bytes = b"") -> bytes:
    return encode(dxl_id, Instruction.STATUS, bytes([error]) + bytes(params))


def decode(data: bytes) -> Packet:
    """Decode exactly one packet; raises :class:`ProtocolError` naming the failed check."""
    data = bytes(data)
    if len(data) < 10:
        raise ProtocolError(f"packet too short ({len(data)} bytes, need at least 10)")
    if data[:4] != HEADER:
        raise ProtocolError(f"bad header {data[:4].hex(' ')} (expected ff ff fd 00)")
    length = struct.unpack_from("<H", data, 5)[0]
    if length < 3 or len(data) != 7 + length:
        raise ProtocolError(f"LEN field {length} does not match {len(data)} bytes on the wire")
    want = crc16(data[:-2])
    got = struct.unpack_from("<H", data, len(data) - 2)[0]
    if want != got:
        raise ProtocolError(f"CRC mismatch: packet says {got:#06x}, bytes give {want:#06x}")
    return _packet(data[4], unstuff(data[7:-2]))


def _packet(dxl_id: int, body: bytes) -> Packet:
    instruction = body[0]
    if instruction == Instruction.STATUS:
        if len(body) < 2:
            raise ProtocolError(f"status packet from ID {dxl_id} has no error byte")
        return Packet(dxl_id, instruction, body[2:], body[1])
    return Packet(dxl_id, instruction, body[1:])


@dataclasses.dataclass(frozen=True)
class BadCrc:
    """A framed packet whose CRC did not match (the device answers these with a CRC error)."""

    id: int
    instruction: int


class StreamDecoder:
    """Incremental decoder for a byte stream: skips garbage, resynchronises on the header."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.skipped = 0  # bytes discarded while looking for a header

    def feed(self, data: bytes) -> list[Packet | BadCrc]:
        self._buf += data
        out: list[Packet | BadCrc] = []
        while True:
            item = self._next()
            if item is None:
                return out
            out.append(item)

    def _next(self) -> Packet | BadCrc | None:
        buf = self._buf
        while True:
            start = buf.find(HEADER)
            if start < 0:
                keep = _partial_header_len(buf)
                self.skipped += len(buf) - keep
                del buf[:len(buf) - keep]
                return None
            if start:
                self.skipped += start
                del buf[:start]
            if len(buf) < 7:
                return None
            length = buf[5] | (buf[6] << 8)
            if length < 3 or length > MAX_LENGTH or buf[4] > BROADCAST_ID:
                self.skipped += 1
                del buf[:1]
                continue
            if len(buf) < 7 + length:
                return None
            raw = bytes(buf[:7 + length])
            del buf[:7 + length]
            if crc16(raw[:-2]) != (raw[-2] | (raw[-1] << 8)):
                return BadCrc(raw[4], raw[7])
            try:
                return _packet(raw[4], unstuff(raw[7:-2]))
            except ProtocolError:
                continue


def _partial_header_len(buf: bytearray) -> int:
    """How many trailing bytes of ``buf`` could be the start of a header."""
    for n in (3, 2, 1):
        if len(buf) >= n and buf[-n:] == HEADER[:n]:
            return n
    return 0


def describe_status_error(error: int) -> str:
    """Human-readable text of a status error byte ('' when it is 0)."""
    parts = []
    if error & ALERT:
        parts.append("hardware alert (read Hardware Error Status)")
    number = error & 0x7F
    if number:
        try:
            parts.append(_STATUS_ERROR_TEXT[StatusError(number)])
        except ValueError:
            parts.append(f"unknown error number {number}")
    return "; ".join(parts)


def describe_hardware_error(bits: int) -> list[str]:
    """Names of the bits set in a Hardware Error Status value."""
    names = [text for bit, text in HARDWARE_ERROR_BITS.items() if bits & (1 << bit)]
    unknown = bits & ~sum(1 << b for b in HARDWARE_ERROR_BITS)
    if unknown:
        names.append(f"unknown bits {unknown:#04x}")
    return names


# ---- instruction builders (parameters as the e-Manual lays them out) ----

def ping(dxl_id: int) -> bytes:
    return encode(dxl_id, Instruction.PING)


def read(dxl_id: int, address: int, length: int) -> bytes:
    return encode(dxl_id, Instruction.READ, struct.pack("<HH", address, length))


def write(dxl_id: int, address: int, data: bytes) -> bytes:
    return encode(dxl_id, Instruction.WRITE, struct.pack("<H", address) + bytes(data))


def reboot(dxl_id: int) -> bytes:
    return encode(dxl_id, Instruction.REBOOT)


def sync_read(ids: list[int], address: int, length: int) -> bytes:
    return encode(BROADCAST_ID, Instruction.SYNC_READ,
                  struct.pack("<HH", address, length) + bytes(ids))


def sync_write(address: int, length: int, data: dict[int, bytes]) -> bytes:
    params = bytearray(struct.pack("<HH", address, length))
    for dxl_id, chunk in data.items():
        if len(chunk) != length:
            raise ValueError(f"sync write to ID {dxl_id}: {len(chunk)} bytes, expected {length}")
        params += bytes([dxl_id]) + bytes(chunk)
    return encode(BROADCAST_ID, Instruction.SYNC_WRITE, bytes(params))


def bulk_read(items: list[tuple[int, int, int]]) -> bytes:
    """``items``: (ID, address, length) per device."""
    params = b"".join(struct.pack("<BHH", i, a, n) for i, a, n in items)
    return encode(BROADCAST_ID, Instruction.BULK_READ, params)
