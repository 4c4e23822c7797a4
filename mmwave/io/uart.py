"""mmWave SDK out-of-box demo over UART: frames, TLVs, a resynchronizing stream reader,
the CLI port, and a pty device emulator for tests.

Byte layout (``../shared/reference/formats.md`` section 3; TI "Understanding the Out of
Box Demo Data Output"), all little-endian:

- frame header: magic ``02 01 04 03 06 05 08 07``, u32 version, u32 totalPacketLen
  (header, TLVs and padding to a multiple of 32 bytes), u32 platform, u32 frameNumber,
  u32 timeCpuCycles, u32 numDetectedObj, u32 numTLVs, and (not in SDK 1.x/2.x xWR14xx
  firmware) u32 subFrameNumber: 40 bytes, or 36;
- TLV: u32 type, u32 length (payload bytes, the 8-byte TLV header not included), payload.

TLV 1 holds points as float32 (x, y, z, v) from SDK 3.x on; SDK 1.x/2.x firmware sends
``u16 numObj, u16 xyzQFormat`` then 12-byte objects (u16 rangeIdx, i16 dopplerIdx,
u16 peakVal, i16 x, y, z in Q(xyzQFormat) metres). Unknown TLVs are kept as raw bytes.
"""

from __future__ import annotations

import os
import queue
import struct
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RadarError

__all__ = ["MAGIC", "UartFrameError", "DemoFrame", "parse_frame", "encode_frame", "FrameReader",
           "StreamStats", "SerialFrameReader", "send_cfg", "CliError", "DemoEmulator", "frame_points",
           "TLV_NAMES", "record_stream", "frames_to_sequence", "replay_file"]

MAGIC = bytes([2, 1, 4, 3, 6, 5, 8, 7])
TLV_NAMES = {1: "detected_points", 2: "range_profile", 3: "noise_profile", 4: "azimuth_static_heatmap",
             5: "range_doppler_heatmap", 6: "stats", 7: "side_info", 8: "azimuth_elevation_static_heatmap",
             9: "temperature_stats"}
STATS_FIELDS = ("interframe_processing_time_us", "transmit_output_time_us", "interframe_processing_margin_us",
                "interchirp_processing_margin_us", "active_frame_cpu_load_pct", "interframe_cpu_load_pct")
MAX_PACKET = 1 << 18  # 256 KiB: a 256 x 256 u16 range-Doppler map fits twice


class UartFrameError(RadarError):
    """A demo frame is malformed; the message names the byte offset and field."""


class CliError(RadarError):
    """The radar's CLI port answered Error, or did not answer in time."""


@dataclass
class DemoFrame:
    """One parsed frame: header fields and the TLVs by name (unknown ones under their
    type number, as raw bytes)."""

    version: int
    platform: int
    frame_number: int
    time_cpu_cycles: int
    num_detected_obj: int
    sub_frame_number: int | None
    total_packet_len: int
    tlvs: dict = field(default_factory=dict)

    @property
    def sdk_major(self) -> int:
        return self.version >> 24


def _header_len(version: int, platform: int) -> int:
    major = version >> 24
    return 36 if major == 1 or (major == 2 and (platform & 0xFFFF) == 0x1443) else 40


def _float_points(version: int) -> bool:
    return (version >> 24) >= 3


def parse_frame(buf: bytes, *, offset: int = 0, num_range_bins: int | None = None,
                num_doppler_bins: int | None = None) -> DemoFrame:
    """Parse one complete frame starting with the magic word.

    Parameters
    ----------
    buf : bytes
    offset : int
        Byte offset of ``buf`` in its stream, for messages.
    num_range_bins, num_doppler_bins : int, optional
        Shape the heat maps (else they stay flat).

    Raises
    ------
    UartFrameError
        With the byte offset and what was wrong: magic, length, TLV bounds.
    """
    if len(buf) < 36 or buf[:8] != MAGIC:
        raise UartFrameError(f"byte {offset}: no frame magic (expected {MAGIC.hex()}, found {bytes(buf[:8]).hex()})")
    version, total, platform, fnum, cycles, nobj, ntlv = struct.unpack_from("<7I", buf, 8)
    hl = _header_len(version, platform)
    if total < hl or total > MAX_PACKET:
        raise UartFrameError(f"byte {offset + 12}: totalPacketLen {total} is outside {hl}..{MAX_PACKET}")
    if len(buf) < total:
        raise UartFrameError(f"byte {offset}: frame of {total} bytes is cut at {len(buf)} bytes")
    sub = struct.unpack_from("<I", buf, 36)[0] if hl == 40 else None
    frame = DemoFrame(version, platform, fnum, cycles, nobj, sub, total)
    pos = hl
    for i in range(ntlv):
        if pos + 8 > total:
            raise UartFrameError(f"byte {offset + pos}: TLV {i + 1} of {ntlv} header runs past the "
                                 f"frame end ({total} bytes)")
        ttype, length = struct.unpack_from("<II", buf, pos)
        start, end = pos + 8, pos + 8 + length
        if end > total:
            raise UartFrameError(f"byte {offset + pos + 4}: TLV {i + 1} (type {ttype}) length {length} runs "
                                 f"past the frame end ({total} bytes)")
        payload = bytes(buf[start:end])
        frame.tlvs[TLV_NAMES.get(ttype, ttype)] = _parse_tlv(ttype, payload, frame, offset + start,
                                                             num_range_bins, num_doppler_bins)
        pos = end
    if any(buf[pos:total]):
        # padding must be zeros: anything else means the TLV lengths were wrong
        raise UartFrameError(f"byte {offset + pos}: {total - pos} bytes after the last TLV are not zero padding")
    return frame


def _parse_tlv(ttype, p, frame, at, n_range, n_doppler):
    if ttype == 1:
        if _float_points(frame.version):
            if len(p) % 16:
                raise UartFrameError(f"byte {at}: point TLV of {len(p)} bytes is not a multiple of 16")
            a = np.frombuffer(p, "<f4").reshape(-1, 4)
            return {"x": a[:, 0].copy(), "y": a[:, 1].copy(), "z": a[:, 2].copy(), "velocity": a[:, 3].copy()}
        if len(p) < 4 or (len(p) - 4) % 12:
            raise UartFrameError(f"byte {at}: SDK 1.x/2.x point TLV of {len(p)} bytes is not 4 + 12 n")
        n, q = struct.unpack_from("<HH", p, 0)
        if 4 + 12 * n != len(p):
            raise UartFrameError(f"byte {at}: point TLV says {n} objects but holds {(len(p) - 4) // 12}")
        rec = np.frombuffer(p, dtype=np.dtype([("range_idx", "<u2"), ("doppler_idx", "<i2"), ("peak_val", "<u2"),
                                               ("x", "<i2"), ("y", "<i2"), ("z", "<i2")]), offset=4)
        s = 1.0 / (1 << q)
        return {"x": rec["x"] * s, "y": rec["y"] * s, "z": rec["z"] * s, "range_idx": rec["range_idx"].copy(),
                "doppler_idx": rec["doppler_idx"].copy(), "peak_val": rec["peak_val"].copy(), "xyz_q_format": q}
    if ttype in (2, 3):
        if len(p) % 2:
            raise UartFrameError(f"byte {at}: profile TLV of {len(p)} bytes is not whole u16")
        return np.frombuffer(p, "<u2").copy()
    if ttype in (4, 8):
        if len(p) % 4:
            raise UartFrameError(f"byte {at}: heat map TLV of {len(p)} bytes is not whole cmplx16")
        a = np.frombuffer(p, "<i2").reshape(-1, 2)
        z = (a[:, 1] + 1j * a[:, 0]).astype(np.complex64)  # {imag, real}
        return z.reshape(n_range, -1) if n_range and z.size % n_range == 0 else z
    if ttype == 5:
        if len(p) % 2:
            raise UartFrameError(f"byte {at}: range-Doppler TLV of {len(p)} bytes is not whole u16")
        a = np.frombuffer(p, "<u2").copy()
        if n_range and n_doppler and a.size == n_range * n_doppler:
            return a.reshape(n_range, n_doppler)
        return a
    if ttype == 6:
        if len(p) % 4:
            raise UartFrameError(f"byte {at}: stats TLV of {len(p)} bytes is not whole u32")
        v = struct.unpack(f"<{len(p) // 4}I", p)
        return {STATS_FIELDS[i] if i < len(STATS_FIELDS) else f"field_{i}": x for i, x in enumerate(v)}
    if ttype == 7:
        if len(p) % 4:
            raise UartFrameError(f"byte {at}: side-info TLV of {len(p)} bytes is not a multiple of 4")
        a = np.frombuffer(p, "<i2").reshape(-1, 2)
        return {"snr_db": a[:, 0] * 0.1, "noise_db": a[:, 1] * 0.1}
    if ttype == 9:
        if len(p) != 28:
            raise UartFrameError(f"byte {at}: temperature TLV of {len(p)} bytes; expected 28")
        valid, t = struct.unpack_from("<iI", p, 0)
        sensors = struct.unpack_from("<10H", p, 8)
        names = ("rx0", "rx1", "rx2", "rx3", "tx0", "tx1", "tx2", "pm", "dig0", "dig1")
        return {"valid": valid, "time_ms": t, **dict(zip(names, sensors))}
    return p  # unknown: the raw bytes


def encode_frame(*, frame_number: int, points=None, snr_db=None, noise_db=None, range_profile=None,
                 noise_profile=None, azimuth_heatmap=None, range_doppler=None, stats=None,
                 azimuth_elevation_heatmap=None, temperature=None, extra_tlvs=(), version: int = 0x03060000,
                 platform: int = 0xA1843, sub_frame: int = 0, time_cpu_cycles: int = 0,
                 xyz_q_format: int = 7) -> bytes:
    """Build a frame exactly as the demo firmware does (the inverse of :func:`parse_frame`).

    ``points`` is an (N, 4) array of x, y, z, v (SDK 3.x) or (N, 6) of range_idx,
    doppler_idx, peak_val, x, y, z metres (SDK 1.x/2.x, quantized to xyz_q_format).
    """
    tlvs = []
    n = 0
    if points is not None:
        pts = np.asarray(points, dtype=np.float64)
        n = len(pts)
        if _float_points(version):
            tlvs.append((1, pts[:, :4].astype("<f4").tobytes()))
        else:
            rec = np.zeros(n, dtype=[("r", "<u2"), ("d", "<i2"), ("p", "<u2"), ("x", "<i2"), ("y", "<i2"), ("z", "<i2")])
            rec["r"], rec["d"], rec["p"] = pts[:, 0], pts[:, 1], pts[:, 2]
            for k, c in zip("xyz", (3, 4, 5)):
                rec[k] = np.round(pts[:, c] * (1 << xyz_q_format))
            tlvs.append((1, struct.pack("<HH", n, xyz_q_format) + rec.tobytes()))
    for t, v in ((2, range_profile), (3, noise_profile)):
        if v is not None:
            tlvs.append((t, np.asarray(v, "<u2").tobytes()))
    for t, v in ((4, azimuth_heatmap), (8, azimuth_elevation_heatmap)):
        if v is not None:
            z = np.asarray(v).reshape(-1)
            tlvs.append((t, np.stack([z.imag, z.real], axis=1).astype("<i2").tobytes()))
    if range_doppler is not None:
        tlvs.append((5, np.asarray(range_doppler, "<u2").tobytes()))
    if stats is not None:
        tlvs.append((6, struct.pack(f"<{len(stats)}I", *stats)))
    if snr_db is not None:
        side = np.stack([np.round(np.asarray(snr_db) * 10), np.round(np.asarray(noise_db if noise_db is not None
                                                                                 else np.zeros(len(snr_db))) * 10)], 1)
        tlvs.append((7, side.astype("<i2").tobytes()))
    if temperature is not None:
        valid, t, sensors = temperature
        tlvs.append((9, struct.pack("<iI10H", valid, t, *sensors)))
    tlvs += list(extra_tlvs)
    body = b"".join(struct.pack("<II", t, len(p)) + p for t, p in tlvs)
    hl = _header_len(version, platform)
    total = hl + len(body)
    total += (-total) % 32
    head = MAGIC + struct.pack("<7I", version, total, platform, frame_number, time_cpu_cycles, n, len(tlvs))
    if hl == 40:
        head += struct.pack("<I", sub_frame)
    return (head + body).ljust(total, b"\0")


def frame_points(frame: DemoFrame) -> dict:
    """x, y, z, velocity, snr_db of a frame's points (SDK 1.x/2.x: velocity from the
    Doppler index is not known without the config and is NaN unless given)."""
    pts = frame.tlvs.get("detected_points")
    if pts is None:
        z = np.zeros(0, np.float32)
        return {"x": z, "y": z, "z": z, "velocity": z, "snr_db": z}
    n = len(pts["x"])
    side = frame.tlvs.get("side_info")
    snr = side["snr_db"] if side is not None and len(side["snr_db"]) == n else np.full(n, np.nan)
    vel = pts.get("velocity", np.full(n, np.nan))
    return {"x": pts["x"], "y": pts["y"], "z": pts["z"], "velocity": vel, "snr_db": snr}


# ------------------------------------------------------------------ streaming
@dataclass
class StreamStats:
    frames: int = 0
    corrupt: int = 0            # frames that began with the magic but did not parse
    dropped: int = 0            # frame numbers skipped between good frames
    bytes_in: int = 0
    bytes_skipped: int = 0      # garbage between frames
    queue_overflow_chunks: int = 0
    errors: list = field(default_factory=list)  # the first few corruption messages


class FrameReader:
    """Feed bytes from any source; get every intact frame out.

    It resynchronizes on the magic word after garbage or a cut frame, checks the
    packet length and the TLV structure, and counts corrupt frames and frame-number gaps.
    ``feed`` never raises on bad bytes.
    """

    def __init__(self, *, num_range_bins=None, num_doppler_bins=None, max_errors_kept: int = 20):
        self.buf = bytearray()
        self.pos = 0  # stream offset of buf[0]
        self.stats = StreamStats()
        self._last_fn = None
        self._kw = dict(num_range_bins=num_range_bins, num_doppler_bins=num_doppler_bins)
        self._keep = max_errors_kept

    def _error(self, msg):
        self.stats.corrupt += 1
        if len(self.stats.errors) < self._keep:
            self.stats.errors.append(msg)

    def feed(self, data: bytes) -> list[DemoFrame]:
        self.buf += data
        self.stats.bytes_in += len(data)
        out = []
        while True:
            i = self.buf.find(MAGIC)
            if i < 0:
                keep = len(MAGIC) - 1  # a magic may straddle the next chunk
                drop = max(len(self.buf) - keep, 0)
                self.stats.bytes_skipped += drop
                del self.buf[:drop]
                self.pos += drop
                return out
            if i:
                self.stats.bytes_skipped += i
                del self.buf[:i]
                self.pos += i
            if len(self.buf) < 16:
                return out
            total = struct.unpack_from("<I", self.buf, 12)[0]
            if total < 36 or total > MAX_PACKET:
                self._error(f"byte {self.pos + 12}: totalPacketLen {total} is impossible; resynchronizing")
                self._skip_magic()
                continue
            # a magic inside the claimed frame: either this frame was cut short and a new
            # one starts there, or the payload happens to hold the magic bytes. A complete,
            # valid frame at the inner magic settles it as a cut; else the outer frame is
            # tried once it is all here, and only if it fails is the inner magic taken.
            j = self.buf.find(MAGIC, 8, min(total, len(self.buf)))
            if j >= 0 and len(self.buf) < j + 24:
                return out  # decide once the header that may start at j is here
            if j >= 0 and (self._next_header_at(j) or self._valid_at(j)):
                self._error(f"byte {self.pos}: frame cut at {j} of {total} bytes (a new frame starts)")
                self.stats.bytes_skipped += j
                del self.buf[:j]
                self.pos += j
                continue
            if len(self.buf) < total:
                return out
            try:
                fr = parse_frame(bytes(self.buf[:total]), offset=self.pos, **self._kw)
            except UartFrameError as exc:
                self._error(str(exc))
                if j >= 0:
                    self.stats.bytes_skipped += j
                    del self.buf[:j]
                    self.pos += j
                else:
                    self._skip_magic()
                continue
            del self.buf[:total]
            self.pos += total
            if self._last_fn is not None and fr.frame_number > self._last_fn + 1:
                self.stats.dropped += fr.frame_number - self._last_fn - 1
            self._last_fn = fr.frame_number
            self.stats.frames += 1
            out.append(fr)

    def _next_header_at(self, j: int) -> bool:
        """The bytes at j are the header of the next frame: same version and platform as
        the frame at 0 and a frame number just after it. Payload that happens to hold the
        magic would also have to repeat these, which it does not in practice."""
        v0, _, p0, n0 = struct.unpack_from("<4I", self.buf, 8)
        v1, _, p1, n1 = struct.unpack_from("<4I", self.buf, j + 8)
        return v1 == v0 and p1 == p0 and 0 < n1 - n0 <= 1000

    def _valid_at(self, j: int) -> bool:
        """A complete frame that parses starts at buffer offset j."""
        if len(self.buf) < j + 16:
            return False
        total = struct.unpack_from("<I", self.buf, j + 12)[0]
        if total < 36 or total > MAX_PACKET or len(self.buf) < j + total:
            return False
        try:
            parse_frame(bytes(self.buf[j:j + total]), **self._kw)
        except UartFrameError:
            return False
        return True

    def _skip_magic(self):
        del self.buf[:1]
        self.pos += 1
        self.stats.bytes_skipped += 1


class SerialFrameReader:
    """A reader thread on a byte source (pyserial port, file, socket, pty) that only
    reads, appends to the raw log and enqueues; parsing happens in ``frames()``.

    A full queue drops the chunk for parsing (counted in ``stats.queue_overflow_chunks``)
    but never for the raw log, which keeps every byte that arrived.
    """

    def __init__(self, source, *, raw_log=None, chunk: int = 4096, queue_size: int = 4096, **parse_kw):
        self.source = source
        self.raw = open(raw_log, "ab") if raw_log else None
        self.chunk = chunk
        self.q: queue.Queue = queue.Queue(maxsize=queue_size)
        self.parser = FrameReader(**parse_kw)
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._eof = threading.Event()

    @property
    def stats(self) -> StreamStats:
        return self.parser.stats

    def start(self):
        self._t.start()
        return self

    def _read(self):
        s = self.source
        if hasattr(s, "in_waiting"):  # pyserial: read what is there, at least one byte
            return s.read(max(1, min(s.in_waiting, self.chunk)))
        if hasattr(s, "recv"):
            return s.recv(self.chunk)
        return s.read(self.chunk)

    def _run(self):
        while not self._stop.is_set():
            try:
                data = self._read()
            except (OSError, ValueError):
                break
            if not data:
                if not hasattr(self.source, "in_waiting"):
                    break  # end of a file or a closed socket
                continue
            if self.raw:
                self.raw.write(data)
            try:
                self.q.put_nowait(data)
            except queue.Full:
                self.parser.stats.queue_overflow_chunks += 1
        self._eof.set()

    def frames(self, timeout: float = 0.1, idle_s: float | None = None):
        """Yield parsed frames until the source ends, ``stop()`` is called or, with
        ``idle_s``, no byte has arrived for that long (a radar that stopped sending)."""
        last = time.monotonic()
        while True:
            try:
                data = self.q.get(timeout=timeout)
            except queue.Empty:
                if self._eof.is_set():
                    return
                if idle_s is not None and time.monotonic() - last > idle_s:
                    return
                continue
            last = time.monotonic()
            yield from self.parser.feed(data)

    def stop(self):
        self._stop.set()
        self._t.join(timeout=2)
        if self.raw:
            self.raw.flush()
            self.raw.close()
            self.raw = None


# ------------------------------------------------------------------ CLI port
def send_cfg(port, lines, *, timeout_s: float = 2.0, log=None) -> list[str]:
    """Send .cfg lines to the CLI port one by one, each waiting for ``Done``.

    ``port`` is a pyserial-like object (``write``, ``readline``; its timeout should be
    short). Comments and blank lines are skipped.

    Raises
    ------
    CliError
        Naming the 1-based line, the command and the device's text, on ``Error`` or when
        nothing comes back within ``timeout_s``.
    """
    replies = []
    for n, raw in enumerate(lines, start=1):
        line = raw.split("%", 1)[0].strip()
        if not line:
            continue
        port.write((line + "\n").encode())
        deadline = time.monotonic() + timeout_s
        text = []
        while True:
            if time.monotonic() > deadline:
                raise CliError(f"line {n} ({line!r}): no 'Done' within {timeout_s} s; device said {' | '.join(text)!r}")
            got = port.readline()
            if not got:
                continue
            s = got.decode(errors="replace").strip()
            if not s:
                continue
            text.append(s)
            if log:
                log(s)
            if "Error" in s:
                raise CliError(f"line {n} ({line!r}): device answered {' | '.join(text)!r}")
            if s.endswith("Done") or s == "Done":
                break
        replies.append(" | ".join(text))
    return replies


# ------------------------------------------------------------------ emulator
class DemoEmulator:
    """An out-of-box-demo device on two pseudo-terminals.

    ``cli_path`` answers every .cfg command with its echo and ``Done`` (``Error`` for
    commands it does not know); after ``sensorStart`` ``data_path`` streams demo frames
    (points of a few moving targets) every ``frame_period_s``, paced to ``baud``, until
    ``sensorStop`` or ``max_frames``. Bounded: it stops by itself.
    """

    KNOWN = {"sensorStop", "sensorStart", "flushCfg", "dfeDataOutputMode", "channelCfg", "adcCfg", "adcbufCfg",
             "profileCfg", "chirpCfg", "frameCfg", "lowPower", "guiMonitor", "cfarCfg", "multiObjBeamForming",
             "clutterRemoval", "calibDcRangeSig", "extendedMaxVelocity", "lvdsStreamCfg",
             "compRangeBiasAndRxChanPhase", "measureRangeBiasAndRxChanPhase", "CQRxSatMonitor",
             "CQSigImgMonitor", "analogMonitor", "aoaFovCfg", "cfarFovCfg", "calibData", "bpmCfg"}

    def __init__(self, *, frame_period_s: float = 0.1, max_frames: int = 1000, baud: int = 921600,
                 n_points: int = 12, seed: int = 0, max_seconds: float = 60.0):
        self.frame_period_s = frame_period_s
        self.max_frames = max_frames
        self.baud = baud
        self.n_points = n_points
        self.rng = np.random.default_rng(seed)
        self.max_seconds = max_seconds
        self._cli_m, self._cli_s = os.openpty()
        self._dat_m, self._dat_s = os.openpty()
        for fd in (self._cli_s, self._dat_s):
            _raw_tty(fd)
        self.cli_path = os.ttyname(self._cli_s)
        self.data_path = os.ttyname(self._dat_s)
        self.commands: list[str] = []
        self.sent_frames = 0
        self._streaming = threading.Event()
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._cli, daemon=True),
                         threading.Thread(target=self._data, daemon=True)]

    def __enter__(self):
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2)
        for fd in (self._cli_m, self._cli_s, self._dat_m, self._dat_s):
            try:
                os.close(fd)
            except OSError:
                pass

    def _cli(self):
        buf = b""
        t_end = time.monotonic() + self.max_seconds
        while not self._stop.is_set() and time.monotonic() < t_end:
            import select

            r, _, _ = select.select([self._cli_m], [], [], 0.05)
            if not r:
                continue
            try:
                buf += os.read(self._cli_m, 4096)
            except OSError:
                return
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                cmd = line.decode(errors="replace").strip()
                if not cmd:
                    continue
                self.commands.append(cmd)
                name = cmd.split()[0]
                reply = f"{cmd}\r\n" + ("Done\r\n" if name in self.KNOWN else "'" + name + "' is not recognized "
                                        "as a CLI command\r\nError -1\r\n") + "mmwDemo:/>"
                os.write(self._cli_m, reply.encode())
                if name == "sensorStart":
                    self._streaming.set()
                elif name == "sensorStop":
                    self._streaming.clear()

    def frame_bytes(self, n: int) -> bytes:
        k = self.n_points
        pts = np.stack([self.rng.uniform(-2, 2, k), self.rng.uniform(0.5, 5, k), self.rng.uniform(-1, 1, k),
                        self.rng.uniform(-3, 3, k)], axis=1)
        return encode_frame(frame_number=n, points=pts, snr_db=self.rng.uniform(10, 30, k),
                            noise_db=np.full(k, 60.0), stats=(100, 200, 300, 400, 5, 6))

    def _data(self):
        t_end = time.monotonic() + self.max_seconds
        n = 1
        while not self._stop.is_set() and time.monotonic() < t_end and self.sent_frames < self.max_frames:
            if not self._streaming.wait(0.05):
                continue
            t0 = time.monotonic()
            b = self.frame_bytes(n)
            for i in range(0, len(b), 256):  # paced to the baud rate (10 bits a byte)
                os.write(self._dat_m, b[i:i + 256])
                time.sleep(min(256, len(b) - i) * 10 / self.baud)
            self.sent_frames += 1
            n += 1
            rest = self.frame_period_s - (time.monotonic() - t0)
            if rest > 0:
                time.sleep(rest)


def _raw_tty(fd):
    import termios
    import tty

    tty.setraw(fd)
    attrs = termios.tcgetattr(fd)
    attrs[3] &= ~termios.ECHO
    termios.tcsetattr(fd, termios.TCSANOW, attrs)


def record_stream(reader: SerialFrameReader, *, duration_s: float | None = None, max_frames: int | None = None,
                  on_frame=None):
    """Collect frames from a started reader until the duration, a frame count, the end of
    the source or Ctrl-C; returns (frames, interrupted)."""
    frames = []
    t_end = None if duration_s is None else time.monotonic() + duration_s
    interrupted = False
    try:
        for fr in reader.frames():
            frames.append(fr)
            if on_frame:
                on_frame(fr)
            if max_frames is not None and len(frames) >= max_frames:
                break
            if t_end is not None and time.monotonic() > t_end:
                break
    except KeyboardInterrupt:
        interrupted = True
    # what is still queued is parsed too: nothing received is thrown away
    while True:
        try:
            frames += reader.parser.feed(reader.q.get_nowait())
        except queue.Empty:
            break
    return frames, interrupted


def frames_to_sequence(frames, frame_period_s: float | None = None):
    """Point-cloud sequence (x, y, z, velocity, snr_db) from demo frames; ``frame_t``
    from the frame numbers times the frame period (1 s per frame number if not given)."""
    from .pointcloud import from_point_clouds

    nums = np.array([fr.frame_number for fr in frames], dtype=np.float64)
    t = (nums - (nums[0] if len(nums) else 0)) * (frame_period_s or 1.0)
    return from_point_clouds([_Cloud(frame_points(fr)) for fr in frames], t)


class _Cloud:
    """The attributes from_point_clouds reads, from a frame_points dict."""

    def __init__(self, d):
        self.__dict__.update({k: np.asarray(v, np.float32) for k, v in d.items()})

    def __len__(self):
        return len(self.x)


def replay_file(path, chunk: int = 4096, **parse_kw) -> tuple[list[DemoFrame], StreamStats]:
    """Parse a recorded raw byte log."""
    rd = FrameReader(**parse_kw)
    frames = []
    with open(Path(path), "rb") as f:
        while True:
            b = f.read(chunk)
            if not b:
                break
            frames += rd.feed(b)
    return frames, rd.stats
