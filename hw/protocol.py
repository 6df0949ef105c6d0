"""Dynamixel Protocol 2.0 framing: CRC-16, byte stuffing, packet building and stream parsing.

This is the servo side of the wire (the bus emulator and tests use it); the client side is
the real ``dynamixel_sdk``. A packet is ``FF FF FD 00 | ID | LEN_L LEN_H | INST | params | CRC_L
CRC_H`` where LEN counts the (stuffed) instruction, params and CRC, and the CRC-16 (polynomial
0x8005, initial value 0, no reflection) covers every byte before it after stuffing: an extra
``FD`` follows any ``FF FF FD`` inside instruction + params.
"""

from __future__ import annotations

from dataclasses import dataclass

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_PACKET_LENGTH = 1024
"""Largest LEN field the parser accepts (the SDK's buffer size)."""

INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REBOOT = 0x08
INST_STATUS = 0x55
INST_SYNC_READ = 0x82
INST_SYNC_WRITE = 0x83
INST_BULK_READ = 0x92

ERR_RESULT_FAIL = 1
ERR_INSTRUCTION = 2
ERR_CRC = 3
ERR_DATA_RANGE = 4
ERR_DATA_LENGTH = 5
ERR_DATA_LIMIT = 6
ERR_ACCESS = 7
ERR_ALERT_BIT = 0x80

ERROR_NAMES: dict[int, str] = {
    ERR_RESULT_FAIL: "result fail (the instruction could not be processed)",
    ERR_INSTRUCTION: "instruction error (undefined instruction)",
    ERR_CRC: "CRC error (the servo received a corrupted packet)",
    ERR_DATA_RANGE: "data range error (value out of range)",
    ERR_DATA_LENGTH: "data length error (too short for the register)",
    ERR_DATA_LIMIT: "data limit error (value beyond the register's limit)",
    ERR_ACCESS: "access error (read-only register, EEPROM with torque on, or bad address)",
}


def _crc_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return table


_CRC_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16/BUYPASS (poly 0x8005, init 0) of ``data``, as Protocol 2.0 uses it."""
    crc = 0
    for byte in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(payload: bytes) -> bytes:
    """Insert ``FD`` after every ``FF FF FD`` in ``payload`` (instruction + params)."""
    out = bytearray()
    for byte in payload:
        out.append(byte)
        if byte == 0xFD and out[-3:-1] == b"\xff\xff" and len(out) >= 3:
            out.append(0xFD)
    return bytes(out)


def unstuff(payload: bytes) -> bytes:
    """Undo :func:`stuff`: drop the ``FD`` that follows each ``FF FF FD``."""
    out = bytearray()
    i = 0
    while i < len(payload):
        out.append(payload[i])
        if payload[i] == 0xFD and out[-3:-1] == b"\xff\xff" and len(out) >= 3:
            if i + 1 < len(payload) and payload[i + 1] == 0xFD:
                i += 1
        i += 1
    return bytes(out)


def build_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """One complete packet on the wire: header, ID, length, stuffed body, CRC."""
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    frame = HEADER + bytes([servo_id]) + length.to_bytes(2, "little") + body
    return frame + crc16(frame).to_bytes(2, "little")


def build_status(servo_id: int, error: int = 0, data: bytes = b"") -> bytes:
    """A status packet (instruction 0x55) carrying ``error`` and ``data``."""
    return build_packet(servo_id, INST_STATUS, bytes([error]) + bytes(data))


def describe_error(error: int) -> str:
    """Human description of a status packet's error byte (0 -> ``"no error"``)."""
    parts = []
    if error & ERR_ALERT_BIT:
        parts.append("hardware alert (read Hardware Error Status, address 70)")
    code = error & 0x7F
    if code:
        parts.append(ERROR_NAMES.get(code, f"unknown error code {code}"))
    return "; ".join(parts) or "no error"


@dataclass(frozen=True)
class Packet:
    """A parsed packet. ``params`` are unstuffed; ``crc_ok`` is False for a corrupted one."""

    servo_id: int
    instruction: int
    params: bytes
    crc_ok: bool = True

    @property
    def error(self) -> int:
        """Error byte of a status packet."""
        return self.params[0] if self.instruction == INST_STATUS and self.params else 0

    @property
    def data(self) -> bytes:
        """Data of a status packet (after the error byte)."""
        return self.params[1:] if self.instruction == INST_STATUS else self.params


class PacketReader:
    """Incremental parser of a byte stream into packets; garbage and bad lengths are skipped.

    Never raises on malformed input: bytes that cannot start a packet are dropped, a packet
    with a wrong CRC comes out with ``crc_ok=False``, an incomplete one waits for more bytes
    (call :meth:`clear` to drop it, e.g. after an inter-byte timeout).
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.skipped_bytes = 0

    @property
    def pending(self) -> int:
        """Bytes buffered that do not yet form a complete packet."""
        return len(self._buffer)

    def clear(self) -> None:
        self.skipped_bytes += len(self._buffer)
        self._buffer.clear()

    def feed(self, data: bytes) -> list[Packet]:
        """Add ``data``; return every packet completed by it, in order."""
        self._buffer.extend(data)
        packets = []
        while True:
            start = self._buffer.find(HEADER)
            if start < 0:
                keep = self._partial_header_length()
                self._drop(len(self._buffer) - keep)
                return packets
            self._drop(start)
            if len(self._buffer) < 7:
                return packets
            length = int.from_bytes(self._buffer[5:7], "little")
            if length < 3 or length > MAX_PACKET_LENGTH:
                self._drop(1)
                continue
            total = 7 + length
            if len(self._buffer) < total:
                return packets
            frame = bytes(self._buffer[:total])
            self._buffer = self._buffer[total:]
            crc_ok = crc16(frame[:-2]) == int.from_bytes(frame[-2:], "little")
            body = unstuff(frame[7:-2])
            packets.append(Packet(frame[4], body[0], body[1:], crc_ok))

    def _partial_header_length(self) -> int:
        for keep in (3, 2, 1):
            if len(self._buffer) >= keep and self._buffer[-keep:] == HEADER[:keep]:
                return keep
        return 0

    def _drop(self, count: int) -> None:
        if count > 0:
            self.skipped_bytes += count
            del self._buffer[:count]
