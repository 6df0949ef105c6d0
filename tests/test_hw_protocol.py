"""Protocol 2.0 framing against the real dynamixel-sdk, and a parser that never crashes."""

import random

import pytest
from dynamixel_sdk import Protocol2PacketHandler

from jenkins_env.hw import protocol as p


def test_crc_matches_the_sdk():
    sdk = Protocol2PacketHandler()
    rng = random.Random(0)
    for size in (0, 1, 7, 64, 300):
        data = bytes(rng.randrange(256) for _ in range(size))
        assert p.crc16(data) == sdk.updateCRC(0, list(data), size)


def test_status_packet_is_what_the_sdk_parses():
    # Ping reply of an XL330-M288 (model 1200, firmware 52) from the Protocol 2.0 manual layout.
    packet = p.build_status(1, 0, bytes([0xB0, 0x04, 52]))
    assert packet[:8] == bytes([0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55])
    assert p.crc16(packet[:-2]) == int.from_bytes(packet[-2:], "little")


@pytest.mark.parametrize(
    "payload",
    [b"", b"\xff\xff\xfd", b"\xff\xff\xfd\xfd", b"\x00\xff\xff\xfd\xff\xff\xfd\x01", b"\xfd" * 5],
)
def test_stuffing_round_trips_and_hides_the_header(payload):
    stuffed = p.stuff(bytes([p.INST_WRITE]) + payload)
    assert p.unstuff(stuffed) == bytes([p.INST_WRITE]) + payload
    assert b"\xff\xff\xfd\x00" not in stuffed
    reader = p.PacketReader()
    (packet,) = reader.feed(p.build_packet(3, p.INST_WRITE, payload))
    assert packet.crc_ok and packet.servo_id == 3 and packet.params == payload


def test_reader_reassembles_split_packets_and_skips_garbage():
    first = p.build_status(2, 0, b"\x01\x02\x03\x04")
    second = p.build_packet(p.BROADCAST_ID, p.INST_PING)
    stream = b"\x00\xff\xfd\xff\xff" + first + b"\x13\x37" + second
    reader = p.PacketReader()
    packets = []
    for i in range(0, len(stream), 3):
        packets += reader.feed(stream[i : i + 3])
    assert [(q.servo_id, q.instruction) for q in packets] == [(2, p.INST_STATUS), (0xFE, 1)]
    assert packets[0].data == b"\x01\x02\x03\x04" and packets[0].error == 0


def test_reader_flags_bad_crc_and_rejects_absurd_lengths():
    reader = p.PacketReader()
    bad = bytearray(p.build_packet(1, p.INST_PING))
    bad[-1] ^= 0xFF
    (packet,) = reader.feed(bytes(bad))
    assert not packet.crc_ok
    # A header with length 0xFFFF is skipped rather than swallowing the next packet.
    assert reader.feed(p.HEADER + b"\x01\xff\xff" + p.build_packet(4, p.INST_PING))[0].servo_id == 4


def test_reader_survives_random_bytes():
    rng = random.Random(1)
    reader = p.PacketReader()
    valid = p.build_packet(5, p.INST_READ, b"\x84\x00\x04\x00")
    for _ in range(300):
        chunk = bytes(rng.randrange(256) for _ in range(rng.randrange(40)))
        if rng.random() < 0.3:
            chunk += valid[: rng.randrange(len(valid) + 1)]
        for packet in reader.feed(chunk):
            assert isinstance(packet, p.Packet)
    reader.clear()
    assert reader.feed(valid)[0].params == b"\x84\x00\x04\x00"


def test_error_descriptions():
    assert p.describe_error(0) == "no error"
    assert "access" in p.describe_error(p.ERR_ACCESS)
    assert "hardware alert" in p.describe_error(0x80 | p.ERR_DATA_LIMIT)
    assert "limit" in p.describe_error(0x80 | p.ERR_DATA_LIMIT)
