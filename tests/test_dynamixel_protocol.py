"""Protocol 2.0 codec: golden packets, byte stuffing, stream decoding, error texts.

The golden packets are the worked examples of the ROBOTIS e-Manual, "DYNAMIXEL Protocol 2.0"
(https://emanual.robotis.com/docs/en/dxl/protocol2/), sections Ping, Read, Write, Reboot,
Sync Read, Sync Write and Bulk Read (examples written for an XM430-W210, model number 1030).
"""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cambio.hardware.dynamixel import protocol as p


def h(text: str) -> bytes:
    return bytes.fromhex(text)


# (what, our encoder's output, the e-Manual's bytes)
INSTRUCTIONS = [
    ("ping ID 1", lambda: p.ping(1), "FF FF FD 00 01 03 00 01 19 4E"),
    ("broadcast ping", lambda: p.ping(p.BROADCAST_ID), "FF FF FD 00 FE 03 00 01 31 42"),
    ("read Present Position (132, 4 bytes) of ID 1", lambda: p.read(1, 132, 4),
     "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"),
    ("write 512 to Goal Position (116) of ID 1", lambda: p.write(1, 116, (512).to_bytes(4, "little")),
     "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"),
    ("reboot ID 1", lambda: p.reboot(1), "FF FF FD 00 01 03 00 08 2F 4E"),
    ("sync read Present Position of IDs 1, 2", lambda: p.sync_read([1, 2], 132, 4),
     "FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA"),
    ("sync write Goal Position 150 to ID 1, 170 to ID 2",
     lambda: p.sync_write(116, 4, {1: (150).to_bytes(4, "little"), 2: (170).to_bytes(4, "little")}),
     "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87"),
    ("bulk read Present Input Voltage (144, 2) of ID 1, Present Temperature (146, 1) of ID 2",
     lambda: p.bulk_read([(1, 144, 2), (2, 146, 1)]),
     "FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00 1A 05"),
]

# (what, the e-Manual's status bytes, id, error, params)
STATUSES = [
    ("ping reply: model 1030, firmware 38", "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D",
     1, 0, h("06 04 26")),
    ("read reply: Present Position 166", "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0",
     1, 0, (166).to_bytes(4, "little")),
    ("sync read reply of ID 2: Present Position 2079",
     "FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE", 2, 0, (2079).to_bytes(4, "little")),
    ("write/reboot reply", "FF FF FD 00 01 04 00 55 00 A1 0C", 1, 0, b""),
]


@pytest.mark.parametrize("what, build, golden", INSTRUCTIONS, ids=[i[0] for i in INSTRUCTIONS])
def test_instruction_encodes_to_the_manuals_bytes(what, build, golden):
    assert build() == h(golden)


@pytest.mark.parametrize("what, build, golden", INSTRUCTIONS, ids=[i[0] for i in INSTRUCTIONS])
def test_instruction_decodes_back(what, build, golden):
    packet = p.decode(h(golden))
    assert p.encode(packet.id, packet.instruction, packet.params) == h(golden)


@pytest.mark.parametrize("what, golden, dxl_id, error, params", STATUSES,
                         ids=[s[0] for s in STATUSES])
def test_status_decodes_and_encodes_byte_for_byte(what, golden, dxl_id, error, params):
    packet = p.decode(h(golden))
    assert (packet.id, packet.instruction, packet.error, packet.params) == \
        (dxl_id, p.Instruction.STATUS, error, params)
    assert p.encode_status(dxl_id, error, params) == h(golden)


def test_crc_is_polynomial_8005_over_header_to_last_parameter():
    # the ping's CRC 0x4E19 (sent low byte first) over FF FF FD 00 01 03 00 01
    assert p.crc16(h("FF FF FD 00 01 03 00 01")) == 0x4E19
    assert p.crc16(b"") == 0


def test_decode_rejects_a_wrong_crc_length_or_header():
    good = h("FF FF FD 00 01 04 00 55 00 A1 0C")
    with pytest.raises(p.ProtocolError, match="CRC mismatch"):
        p.decode(good[:-1] + b"\x0d")
    with pytest.raises(p.ProtocolError, match="LEN field"):
        p.decode(good + b"\x00")
    with pytest.raises(p.ProtocolError, match="bad header"):
        p.decode(b"\xff\xff\xff\x00" + good[4:])


def test_stuffing_inserts_fd_after_each_header_pattern():
    assert p.stuff(h("03 FF FF FD 01")) == h("03 FF FF FD FD 01")
    assert p.stuff(h("FF FF FD FF FF FD")) == h("FF FF FD FD FF FF FD FD")
    assert p.stuff(h("FF FD FF FF")) == h("FF FD FF FF")  # no full pattern: untouched
    assert p.unstuff(h("03 FF FF FD FD 01")) == h("03 FF FF FD 01")


@given(st.binary(max_size=64).map(lambda b: b.replace(b"\x00", b"\xfd")))
def test_unstuff_inverts_stuff_and_the_result_has_no_header(body):
    stuffed = p.stuff(body)
    assert p.unstuff(stuffed) == body
    assert p.HEADER not in bytes([0x55]) + stuffed


class _CapturePort:
    """Just enough of a PortHandler for the SDK to hand us the bytes it would transmit."""

    is_using = False

    def __init__(self):
        self.sent = b""

    def clearPort(self):  # noqa: N802 - the SDK's name
        pass

    def writePort(self, packet):  # noqa: N802
        self.sent = bytes(packet)
        return len(packet)


def test_the_sdk_sends_unstuffed_packets_which_our_stuffed_encoding_differs_from():
    # dynamixel-sdk's addStuffing rebinds its list when it grows, so txPacket sends the body
    # unstuffed: the emulator has to accept both forms.
    data = h("FF FF FD 10")  # Goal Position bytes containing the header pattern
    port = _CapturePort()
    sdk.PacketHandler(2.0).writeTxOnly(port, 7, 116, 4, list(data))
    assert port.sent == p.encode(7, p.Instruction.WRITE, h("74 00") + data, stuffed=False)
    ours = p.write(7, 116, data)
    assert h("FF FF FD FD 10") in ours and ours[5] == port.sent[5] + 1  # LEN counts the FD
    assert p.decode(ours).params == h("74 00") + data


def test_unstuffed_packets_decode_as_sent():
    raw = p.encode(3, p.Instruction.WRITE, h("74 00 FF FF FD 10"), stuffed=False)
    assert p.decode(raw).params == h("74 00 FF FF FD 10")


def test_stream_decoder_skips_garbage_and_reassembles_split_packets():
    ping, status = p.ping(1), h("FF FF FD 00 01 04 00 55 00 A1 0C")
    stream = h("00 13 FF FD") + ping + h("FF FF 42") + status
    dec = p.StreamDecoder()
    got = []
    for k in range(0, len(stream), 3):  # arrives in small chunks
        got += dec.feed(stream[k:k + 3])
    assert got == [p.Packet(1, p.Instruction.PING), p.Packet(1, p.Instruction.STATUS)]
    assert dec.skipped == 7


def test_stream_decoder_reports_a_bad_crc_with_its_id():
    bad = bytearray(p.read(4, 132, 4))
    bad[-1] ^= 0xFF
    assert p.StreamDecoder().feed(bytes(bad) + p.ping(2)) == \
        [p.BadCrc(4, p.Instruction.READ), p.Packet(2, p.Instruction.PING)]


def test_status_error_and_hardware_error_texts():
    assert p.describe_status_error(0) == ""
    assert "access error" in p.describe_status_error(7)
    text = p.describe_status_error(0x80 | 3)
    assert "hardware alert" in text and "CRC" in text
    assert p.describe_hardware_error(0x20) == ["overload error"]
    assert p.describe_hardware_error(0x05) == ["input voltage error", "overheating error"]
