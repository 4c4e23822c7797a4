"""DCA1000 over UDP: data packets, reassembly with gap maps, the config-port protocol
and a recorder (a loopback emulator of the card, for tests, is
:class:`mmwave.testing.Dca1000Emulator`).

Wire formats (``../shared/reference/formats.md`` 1.1-1.3; TI SPRUIJ4A section 5 and the
DCA1000EVM CLI Software Developer Guide; checked against the real packets in
``../shared/samples/dca1000-pcap``):

- data port (4098): ``u32 seq | u48 byte_count | payload`` little-endian; ``seq`` starts
  at 1 and counts packets, ``byte_count`` is the number of payload bytes sent *before*
  this packet; payloads are 1456 bytes but the last.
- config port (4096): request ``u16 0xA55A | u16 cmd | u16 size | data | u16 0xEEAA``;
  reply ``u16 0xA55A | u16 cmd | u16 status | u16 0xEEAA`` (status 0 = success; for
  READ_FPGA_VERSION it is the version).

Nothing here sends a packet anywhere by itself: the recorder talks to the address it is
given.
"""

from __future__ import annotations

import bisect
import json
import queue
import socket
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import CaptureError, RadarError

__all__ = ["DataPacket", "parse_data_packet", "encode_data_packet", "Reassembler",
           "Command", "encode_command", "parse_reply", "Reply", "Dca1000Control",
           "Recorder", "packetize", "open_data_socket", "DEFAULT_DCA_IP",
           "DEFAULT_HOST_IP"]

DEFAULT_DCA_IP = "192.168.33.180"  # the card's factory address (SPRUIJ4A table 11)
DEFAULT_HOST_IP = "192.168.33.30"
CONFIG_PORT, DATA_PORT = 4096, 4098
HEADER, FOOTER = 0xA55A, 0xEEAA
PAYLOAD = 1456
_HDR = struct.Struct("<I")
_PKT = struct.Struct("<IIH")  # seq, byte count low 32 bits, high 16 bits


class DcaProtocolError(RadarError):
    """A config-port reply is malformed or reports a failure."""


# ------------------------------------------------------------------ data port


@dataclass(frozen=True)
class DataPacket:
    seq: int
    byte_count: int
    payload: bytes


def parse_data_packet(buf: bytes) -> DataPacket:
    """Parse one data-port packet (10-byte header + payload)."""
    if len(buf) < 10:
        raise CaptureError(f"data packet of {len(buf)} bytes is shorter than its 10-byte header")
    return DataPacket(_HDR.unpack_from(buf, 0)[0], int.from_bytes(buf[4:10], "little"), bytes(buf[10:]))


def encode_data_packet(seq: int, byte_count: int, payload: bytes) -> bytes:
    return _HDR.pack(seq) + int(byte_count).to_bytes(6, "little") + payload


def packetize(stream: bytes, payload: int = PAYLOAD):
    """Split a byte stream into DCA1000 packets as the card does: ``(seq, byte_count,
    payload)`` with seq from 1; the last payload may be short."""
    for i, off in enumerate(range(0, len(stream), payload)):
        yield i + 1, off, stream[off:off + payload]


class Reassembler:
    """Tracks which bytes of the stream arrived: gaps, duplicates, reordering.

    Packets are placed by their byte count; a packet that starts past the furthest byte
    seen opens a gap, a later packet that falls inside a gap closes (part of) it, and one
    that adds nothing new is a duplicate. ``report()`` lists each remaining gap with its
    byte range and the sequence numbers never seen.

    The one reassembly of the package: :class:`Recorder` (file), :func:`~mmwave.io.dca1000.strip_packet_headers`
    (packet dumps) and :class:`~mmwave.io.live.Dca1000Stream` (frames as they arrive)
    all account their packets here. Memory grows with the gaps, not with the stream:
    the sequence numbers never seen are kept as ranges, so an hours-long live stream
    costs nothing per packet.
    """

    def __init__(self):
        self.end = 0
        self.gaps: list[list[int]] = []  # [start, stop) byte ranges, sorted, disjoint
        self.packets = 0
        self.bytes = 0
        self.duplicates = 0
        self.reordered = 0
        self.runts = 0
        self.max_seq = 0
        self._missing: list[list[int]] = []  # [first, stop) sequence-number ranges not seen, sorted

    def accept(self, packet) -> tuple[int, memoryview] | None:
        """Parse and account one data-port datagram (``u32 seq | u48 byte_count |
        payload``). Returns ``(byte_count, payload)`` when it brings bytes not seen
        before; None for a duplicate or a runt (shorter than its 10-byte header; counted
        in ``runts``)."""
        if len(packet) < 10:
            self.runts += 1
            return None
        seq, lo, hi = _PKT.unpack_from(packet, 0)
        bc = lo | hi << 32
        payload = memoryview(packet)[10:]
        return (bc, payload) if self.add(seq, bc, len(payload)) else None

    def start_at(self, seq: int, byte_count: int) -> None:
        """For a receiver that joins a running stream, before its first packet: sequence
        numbers before ``seq`` and bytes before ``byte_count`` are not expected (neither
        lost nor a gap)."""
        if self.packets:
            raise RuntimeError("start_at() goes before the first packet")
        self.max_seq = seq - 1
        self.end = byte_count

    def _take_missing(self, seq: int) -> bool:
        """Remove ``seq`` from the missing ranges; False if it was not missing."""
        i = bisect.bisect_right(self._missing, seq, key=lambda r: r[0]) - 1
        if i < 0 or seq >= self._missing[i][1]:
            return False
        a, b = self._missing[i]
        self._missing[i:i + 1] = [r for r in ([a, seq], [seq + 1, b]) if r[0] < r[1]]
        return True

    def add(self, seq: int, byte_count: int, size: int) -> bool:
        """Account for a packet; False if it is a duplicate (nothing new to write)."""
        self.packets += 1
        if seq == self.max_seq + 1 and byte_count == self.end:  # in order, the common case
            self.max_seq = seq
            self.bytes += size
            self.end += size
            return True
        if seq > self.max_seq:
            if seq > self.max_seq + 1:
                self._missing.append([self.max_seq + 1, seq])
            self.max_seq = seq
        elif self._take_missing(seq):
            self.reordered += 1
        else:
            self.duplicates += 1
            return False
        self.bytes += size
        start, stop = byte_count, byte_count + size
        if start >= self.end:
            if start > self.end:
                self.gaps.append([self.end, start])
            self.end = stop
            return True
        if stop > self.end:
            self.end = stop
        # fill the gaps it overlaps: those from the first that ends after `start`
        i = bisect.bisect_right(self.gaps, start, key=lambda g: g[1])
        j = i
        new = []
        while j < len(self.gaps) and self.gaps[j][0] < stop:
            a, b = self.gaps[j]
            if a < start:
                new.append([a, start])
            if stop < b:
                new.append([stop, b])
            j += 1
        self.gaps[i:j] = new
        return True

    def gaps_in(self, start: int, stop: int) -> list[tuple[int, int]]:
        """The missing byte ranges inside ``[start, stop)``, clipped to it (bytes past
        :attr:`end` not counted: they have not been due yet)."""
        out = []
        i = bisect.bisect_right(self.gaps, start, key=lambda g: g[1])
        while i < len(self.gaps) and self.gaps[i][0] < stop:
            a, b = self.gaps[i]
            out.append((max(a, start), min(b, stop)))
            i += 1
        return out

    @property
    def n_missing_seq(self) -> int:
        return sum(b - a for a, b in self._missing)

    @property
    def missing_seq(self) -> list[int]:
        return [s for a, b in self._missing for s in range(a, b)]

    def report(self) -> dict:
        return {
            "packets": self.packets, "bytes": self.bytes, "stream_bytes": self.end,
            "duplicates": self.duplicates, "reordered": self.reordered, "runt_packets": self.runts,
            "last_seq": self.max_seq, "missing_seq": self.missing_seq,
            "gaps": [{"start": a, "stop": b, "bytes": b - a} for a, b in self.gaps],
            "missing_bytes": int(sum(b - a for a, b in self.gaps)),
        }


def open_data_socket(bind_ip: str = "", port: int = DATA_PORT, rcvbuf_bytes: int = 256 << 20) -> socket.socket:
    """A UDP socket bound to the data port with as large a receive buffer as the system
    gives (``SO_RCVBUFFORCE``, Linux, needs CAP_NET_ADMIN, goes past
    ``net.core.rmem_max``; else ``SO_RCVBUF``): the card sends a frame in a burst at the
    LVDS rate, and the buffer holds it while the receiving thread waits for the GIL.
    ``sock.getsockopt(SOL_SOCKET, SO_RCVBUF)`` says what was granted."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    force = getattr(socket, "SO_RCVBUFFORCE", 33 if sys.platform.startswith("linux") else None)
    for opt in (force, socket.SO_RCVBUF):
        if opt is None:
            continue
        try:
            sock.setsockopt(socket.SOL_SOCKET, opt, rcvbuf_bytes)
            break
        except OSError:
            continue
    try:
        sock.bind((bind_ip, port))
    except OSError as exc:
        sock.close()
        raise CaptureError(f"cannot listen for DCA1000 data on {bind_ip or '*'}:{port} ({exc.strerror}); is "
                           "another recorder or stream on that port?") from None
    return sock


# ---------------------------------------------------------------- config port


class Command:
    """DCA1000 config-port command codes (SPRUIJ4A section 5.1)."""

    RESET_FPGA = 0x01
    RESET_AR_DEV = 0x02
    CONFIG_FPGA_GEN = 0x03
    CONFIG_EEPROM = 0x04
    RECORD_START = 0x05
    RECORD_STOP = 0x06
    PLAYBACK_START = 0x07
    PLAYBACK_STOP = 0x08
    SYSTEM_CONNECT = 0x09
    SYSTEM_ERROR = 0x0A
    CONFIG_PACKET_DATA = 0x0B
    CONFIG_DATA_MODE_AR_DEV = 0x0C
    INIT_FPGA_PLAYBACK = 0x0D
    READ_FPGA_VERSION = 0x0E

    NAMES = {1: "RESET_FPGA", 2: "RESET_AR_DEV", 3: "CONFIG_FPGA_GEN", 4: "CONFIG_EEPROM",
             5: "RECORD_START", 6: "RECORD_STOP", 7: "PLAYBACK_START", 8: "PLAYBACK_STOP",
             9: "SYSTEM_CONNECT", 10: "SYSTEM_ERROR", 11: "CONFIG_PACKET_DATA",
             12: "CONFIG_DATA_MODE_AR_DEV", 13: "INIT_FPGA_PLAYBACK", 14: "READ_FPGA_VERSION"}


def encode_command(cmd: int, data: bytes = b"") -> bytes:
    """``u16 0xA55A | u16 cmd | u16 len(data) | data | u16 0xEEAA``."""
    if len(data) > 504:
        raise DcaProtocolError(f"command data is {len(data)} bytes; the DCA1000 takes at most 504")
    return struct.pack("<HHH", HEADER, cmd, len(data)) + data + struct.pack("<H", FOOTER)


def fpga_config_data(*, logging_mode: int = 1, lvds_lanes: int = 2, transfer_mode: int = 1,
                     capture_mode: int = 2, data_format: int = 3, timer_s: int = 30) -> bytes:
    """CONFIG_FPGA_GEN data: raw(1)/multi(2) logging, LVDS mode (1 = 4 lanes, 2 = 2 lanes),
    LVDS capture(1)/playback(2), SD card(1)/Ethernet(2), 12/14/16 bit (1/2/3), timer."""
    lane_code = {4: 1, 2: 2}.get(lvds_lanes)
    if lane_code is None:
        raise DcaProtocolError(f"lvds_lanes must be 2 or 4, found {lvds_lanes}")
    return bytes([logging_mode, lane_code, transfer_mode, capture_mode, data_format, timer_s])


def packet_config_data(packet_bytes: int = 1472, delay_us: int = 25) -> bytes:
    """CONFIG_PACKET_DATA data: u16 packet size (48..1472), u16 delay (5..500 us), u16 0."""
    if not 48 <= packet_bytes <= 1472 or not 5 <= delay_us <= 500:
        raise DcaProtocolError("packet size must be 48..1472 bytes and delay 5..500 us")
    return struct.pack("<HHH", packet_bytes, delay_us, 0)


@dataclass(frozen=True)
class Reply:
    cmd: int
    status: int

    @property
    def ok(self) -> bool:
        return self.status == 0

    @property
    def fpga_version(self) -> tuple[int, int, bool]:
        """(major, minor, playback bitfile) from a READ_FPGA_VERSION reply."""
        return self.status & 0x7F, (self.status >> 7) & 0x7F, bool(self.status >> 14 & 1)


def parse_reply(buf: bytes) -> Reply:
    """Parse an 8-byte reply (Ethernet padding after it is ignored)."""
    if len(buf) < 8:
        raise DcaProtocolError(f"reply of {len(buf)} bytes; expected 8")
    h, cmd, status, f = struct.unpack_from("<HHHH", buf, 0)
    if h != HEADER or f != FOOTER:
        raise DcaProtocolError(f"reply header/footer 0x{h:04X}/0x{f:04X}; expected 0xA55A/0xEEAA")
    return Reply(cmd, status)


class Dca1000Control:
    """Send config-port commands to a DCA1000 and check its replies.

    Only a user's own ``mmwave record`` points this at a real card; tests use loopback.
    """

    def __init__(self, dca_ip: str = DEFAULT_DCA_IP, config_port: int = CONFIG_PORT,
                 bind_ip: str = "", bind_port: int = CONFIG_PORT, timeout_s: float = 1.0):
        self.addr = (dca_ip, config_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((bind_ip, bind_port))
        self.sock.settimeout(timeout_s)

    def close(self):
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def send(self, cmd: int, data: bytes = b"", *, check: bool = True) -> Reply:
        self.sock.sendto(encode_command(cmd, data), self.addr)
        deadline = time.monotonic() + self.sock.gettimeout()
        while True:
            try:
                buf, _ = self.sock.recvfrom(2048)
            except TimeoutError:
                raise DcaProtocolError(f"no reply to {Command.NAMES.get(cmd, cmd)} from "
                                       f"{self.addr[0]}:{self.addr[1]} within "
                                       f"{self.sock.gettimeout()} s") from None
            reply = parse_reply(buf)
            if reply.cmd == cmd:
                break
            if time.monotonic() > deadline:
                raise DcaProtocolError(f"no reply to {Command.NAMES.get(cmd, cmd)}")
        if check and cmd != Command.READ_FPGA_VERSION and not reply.ok:
            raise DcaProtocolError(f"{Command.NAMES.get(cmd, cmd)} failed (status {reply.status})")
        return reply

    def start_sequence(self, *, lvds_lanes: int = 2, packet_bytes: int = 1472, delay_us: int = 25) -> dict:
        """SYSTEM_CONNECT, READ_FPGA_VERSION, CONFIG_FPGA_GEN, CONFIG_PACKET_DATA, RECORD_START."""
        self.send(Command.SYSTEM_CONNECT)
        v = self.send(Command.READ_FPGA_VERSION).fpga_version
        self.send(Command.CONFIG_FPGA_GEN, fpga_config_data(lvds_lanes=lvds_lanes))
        self.send(Command.CONFIG_PACKET_DATA, packet_config_data(packet_bytes, delay_us))
        self.send(Command.RECORD_START)
        return {"fpga_version": f"{v[0]}.{v[1]}", "playback_bitfile": v[2]}


# ------------------------------------------------------------------ recorder


@dataclass
class Recorder:
    """Receive DCA1000 data packets and write the reassembled stream.

    One thread receives (a large socket buffer, nothing but ``recv_into`` and a queue put
    in its loop); another writes each payload at its byte count, so reordered packets land
    in place and missing ones leave zero-filled holes that the gap map lists. Output, for
    ``prefix = DIR/NAME``: ``NAME_Raw_0.bin`` (headerless stream), ``NAME_gaps.json``
    (every missing byte range and sequence number; always written) and ``NAME_log.json``
    (packets, bytes, gaps, rate).
    """

    prefix: Path
    bind_ip: str = ""
    data_port: int = DATA_PORT
    rcvbuf_bytes: int = 256 << 20
    stats: dict = field(default_factory=dict)

    def __post_init__(self):
        self.prefix = Path(self.prefix)
        self.prefix.parent.mkdir(parents=True, exist_ok=True)
        self.bin_path = self.prefix.with_name(self.prefix.name + "_Raw_0.bin")
        self.gaps_path = self.prefix.with_name(self.prefix.name + "_gaps.json")
        self.log_path = self.prefix.with_name(self.prefix.name + "_log.json")
        self.sock = open_data_socket(self.bind_ip, self.data_port, self.rcvbuf_bytes)
        self.stats["rcvbuf_bytes"] = self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = threading.Event()
        self.reassembler = Reassembler()
        self._rx = threading.Thread(target=self._receive, daemon=True)
        self._wr = threading.Thread(target=self._write, daemon=True)
        self.t_first = self.t_last = None

    def start(self) -> Recorder:
        self._t0 = time.time()
        self._rx.start()
        self._wr.start()
        return self

    def _receive(self):
        q, sock = self._q, self.sock
        while True:
            try:
                buf = sock.recv(2048)
            except TimeoutError:
                if self._stop.is_set():
                    break  # stopped and the socket buffer is drained
                continue
            except OSError:
                break
            q.put(buf)
        q.put(None)

    def _write(self):
        import os

        fd = os.open(self.bin_path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            while True:
                buf = self._q.get()
                if buf is None:
                    break
                now = time.time()
                if self.t_first is None:
                    self.t_first = now
                self.t_last = now
                new = self.reassembler.accept(buf)
                if new is not None:
                    os.pwrite(fd, new[1], new[0])
            os.ftruncate(fd, self.reassembler.end)
        finally:
            os.close(fd)

    def stop(self) -> dict:
        """Stop receiving, write everything received, the gap map and the log."""
        self._stop.set()
        self._rx.join()
        self._wr.join()
        self.sock.close()
        rep = self.reassembler.report()
        self.gaps_path.write_text(json.dumps({"file": self.bin_path.name, "zero_filled": rep["gaps"],
                                              "missing_seq": rep["missing_seq"]}, indent=1))
        span = (self.t_last - self.t_first) if self.t_first and self.t_last else 0.0
        log = {**{k: v for k, v in rep.items() if k != "missing_seq"}, **self.stats,
               "n_missing_packets": len(rep["missing_seq"]), "file": str(self.bin_path),
               "gap_map": str(self.gaps_path), "receive_span_s": span,
               "rate_mb_per_s": (rep["bytes"] / span / 1e6) if span > 0 else None,
               "started_unix": self._t0}
        self.log_path.write_text(json.dumps(log, indent=1))
        return log
