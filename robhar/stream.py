"""Real-time continuous recognition: frames in, activity events and fall alerts out.

``frames -> sliding windows -> model -> online smoother -> events``. A
:class:`StreamRecognizer` keeps the last ``L`` frames (each hybrid-aligned once, on
arrival), runs the model every ``stride`` frames, feeds the window's posteriors to an
online smoother (:class:`robhar.transition.Smoother`: an online Viterbi that decides a
window when the survivor paths merge, at most ``lag`` windows late, for the HMM ones) and turns the decisions into events:

- ``{"type": "window", "t": ..., "raw": ..., "label": ..., "probs": {...}, "decided_at": ...,
  "latency_ms": ...}`` for every decided window (``t``: the window's centre time, the
  time its label is for; ``decided_at``: the stream time of the decision;
  ``latency_ms``: the compute time of the frame that brought it);
- ``{"type": "activity", "t": ..., "label": ..., "previous": ...}`` when the smoothed
  activity changes;
- ``{"type": "fall_alert", "t": ..., "confidence": ..., "decided_at": ...}`` when it
  changes to the fall label (``confidence``: the highest fall posterior of the windows
  that led to it; ``decided_at``: the stream time the alert was raised).

Sources (:func:`open_source`): ``replay:SEQ.npz`` (a sequence file, paced or as fast as
possible), ``sim:SCRIPT`` (the simulator: ``walking:4,falling:1.1,lying:3`` through IF
synthesis and the chain), ``capture:FILE.bin`` (a DCA1000 capture through the chain;
needs ``--cfg``), ``uart:PORT`` (the SDK demo's UART points via :mod:`mmwave.io.uart`).
Points reach the model in the frame it was trained in: ``--mounting`` converts radar
points to the floor frame (simulated data and robot-mounted models), MMActivity's models
take radar-frame points.
"""

from __future__ import annotations

import json
import time
from collections import deque
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch

from .data import hybrid_align
from .evaluate import resolve_hmm, resolve_weights
from .train import load_checkpoint
from .transition import Smoother

__all__ = ["StreamRecognizer", "open_source", "parse_script", "run_stream"]

FEATURES = ("x", "y", "z", "velocity", "snr_db")


class StreamRecognizer:
    """Online recognition with a trained window classifier.

    Parameters
    ----------
    weights : checkpoint path or shipped model name
    smooth : "none", "hmm", "ctc" or "hmm-ctc"
    hmm : HMM, optional
        Default: the one shipped beside the weights (for the HMM smoothers).
    lag : int
        Most windows the online Viterbi may wait for its survivor paths to merge (20:
        every decision on our continuous test sets equals offline Viterbi's; the typical
        wait is 1 window, see RESULTS.md).
    stride_frames : int, optional
        Default: the model's training stride.
    fall_label : str
        The class that raises a fall alert.
    """

    def __init__(self, weights, *, smooth: str = "hmm-ctc", hmm=None, lag: int = 20, stride_frames: int | None = None,
                 threshold: float = 0.6, min_steps: int = 3, fall_label: str = "falling",
                 features=FEATURES, seed: int = 0):
        self.model, self.meta = load_checkpoint(resolve_weights(weights))
        torch.set_num_threads(1)
        if smooth in ("hmm", "hmm-ctc") and hmm is None:
            hmm = resolve_hmm(weights)
        self.classes = list(self.meta["classes"])
        self.L = int(self.meta["window_frames"])
        self.stride = int(stride_frames or self.meta["stride_frames"])
        self.AS = int(self.meta["align"])
        self.features = tuple(features)
        self.cols = [list(features).index(f) for f in self.meta["features"]]
        self.smoother = Smoother(smooth, hmm, lag=lag, threshold=threshold, min_steps=min_steps)
        self.fall = fall_label
        self.rng = np.random.default_rng(seed)
        self._frames = deque(maxlen=self.L)  # (aligned (AS, C), empty)
        self._times = deque(maxlen=self.L)
        self.n_frames = 0
        self._pending = {}  # window step -> (centre time, probs, raw label)
        self._step = 0
        self.current = None
        self._fall_conf = 0.0
        self.latencies_ms: list[float] = []
        self.now = 0.0
        # first calls pay for compilation and allocations: not a window's latency
        hybrid_align(np.zeros((3, len(features)), np.float32), np.array([0, 3]), self.AS, columns=self.cols,
                     rng=np.random.default_rng(0))
        with torch.no_grad():
            self.model(torch.zeros(1, self.L, self.AS, len(self.cols)), torch.ones(1, self.L, self.AS, dtype=torch.bool))

    def push(self, points: np.ndarray, t: float) -> list[dict]:
        """One frame's points ``(N, len(features))`` at time ``t`` (s); returns events."""
        t0 = time.perf_counter()
        p = np.asarray(points, dtype=np.float32)
        if p.size == 0:
            p = p.reshape(0, len(self.features))
        if p.ndim != 2 or p.shape[1] != len(self.features):
            raise ValueError(f"frame at t={t}: points must be (N, {len(self.features)}) with columns "
                             f"{self.features}, found shape {p.shape}")
        a, e = hybrid_align(p, np.array([0, len(p)]), self.AS, columns=self.cols, rng=self.rng)
        self._frames.append((a[0], bool(e[0])))
        self._times.append(float(t))
        self.n_frames += 1
        self.now = float(t)
        if self.n_frames < self.L or (self.n_frames - self.L) % self.stride:
            return []
        x = torch.from_numpy(np.stack([f[0] for f in self._frames])[None])
        m = torch.from_numpy(np.repeat(~np.array([f[1] for f in self._frames])[None, :, None], self.AS, axis=2))
        with torch.no_grad():
            probs = torch.softmax(self.model(x, m), -1)[0].numpy()
        centre = 0.5 * (self._times[0] + self._times[-1])
        self._pending[self._step] = (centre, probs, self.classes[int(probs.argmax())])
        self._step += 1
        decided = self.smoother.push(probs)
        events = self._events(decided)
        self.latencies_ms.append(1e3 * (time.perf_counter() - t0))
        for ev in events:
            if ev["type"] == "window":
                ev["latency_ms"] = self.latencies_ms[-1]
        return events

    def close(self) -> list[dict]:
        """Decide the windows still inside the smoother's lag."""
        return self._events(self.smoother.flush())

    def _events(self, decided) -> list[dict]:
        out = []
        for step, s in decided:
            centre, probs, raw = self._pending.pop(step)
            lab = self.classes[s]
            fall_p = float(probs[self.classes.index(self.fall)]) if self.fall in self.classes else 0.0
            out.append({"type": "window", "t": round(centre, 3), "raw": raw, "label": lab,
                        "probs": {c: round(float(v), 4) for c, v in zip(self.classes, probs)},
                        "decided_at": round(self.now, 3)})
            if lab != self.current:
                out.append({"type": "activity", "t": round(centre, 3), "label": lab, "previous": self.current})
                if lab == self.fall:
                    out.append({"type": "fall_alert", "t": round(centre, 3),
                                "confidence": round(max(self._fall_conf, fall_p), 4), "decided_at": round(self.now, 3)})
                self.current = lab
            self._fall_conf = max(self._fall_conf, fall_p) if raw == self.fall or lab == self.fall else 0.0
        return out


def parse_script(spec: str):
    """``"walking:4,falling:1.1,lying:3"`` -> list of (activity, seconds)."""
    from mmwave.errors import ConfigError

    out = []
    for i, item in enumerate(s for s in spec.split(",") if s.strip()):
        name, _, dur = item.partition(":")
        try:
            out.append((name.strip(), float(dur)))
        except ValueError:
            raise ConfigError(f"script item {i + 1} {item!r}: expected ACTIVITY:SECONDS", field="script") from None
    if not out:
        raise ConfigError("empty script; expected 'walking:4,falling:1,lying:3'", field="script")
    return out


def _mounting(spec):
    from mmwave.mounting import Mounting

    if spec in (None, "none"):
        return None
    if spec == "robhar":
        return Mounting()
    try:
        h, p = (float(v) for v in spec.split(","))
    except ValueError:
        raise ValueError(f"--mounting {spec!r}: expected 'robhar', 'none' or 'HEIGHT_M,PITCH_DEG' "
                         "(e.g. 1.6,20)") from None
    return Mounting(h, p)


def open_source(source: str, *, cfg=None, mounting=None, realtime: bool = False, seed: int = 0, cli_port=None,
                idle_s: float = 5.0, raw_log=None):
    """Yield ``(t, points (N, 5), truth or None)`` frames from a source spec (see the
    module docstring). ``mounting`` (a :class:`mmwave.mounting.Mounting`) converts
    radar-frame points to the floor frame. For ``uart:``, ``cli_port`` with ``cfg``
    configures and starts the radar first; frame times come from the frame numbers; the
    stream ends when nothing has arrived for ``idle_s`` seconds; ``raw_log`` keeps every
    byte that arrived (replay it with ``mmwave stream --replay``)."""
    from mmwave.sim.recording import floor_points

    kind, _, arg = source.partition(":")

    def conv(cloud, t):
        if mounting is not None:
            return floor_points(cloud, mounting, t)
        return np.column_stack([cloud.x, cloud.y, cloud.z, cloud.velocity, cloud.snr_db]).astype(np.float32)

    if kind == "replay":
        from mmwave.io.pointcloud import PointCloudSequence

        seq = PointCloudSequence.load(arg)
        cols = seq.feature_index([f for f in FEATURES if f in seq.point_features])
        truth = seq.frame_label if seq.frame_label is not None else (
            np.full(seq.n_frames, seq.label) if seq.label is not None else None)
        t_start = time.monotonic()
        for i in range(seq.n_frames):
            if realtime:
                time.sleep(max(0.0, seq.frame_t[i] - seq.frame_t[0] - (time.monotonic() - t_start)))
            fr = seq.frame(i)[:, cols]
            if fr.shape[1] < len(FEATURES):
                fr = np.column_stack([fr, np.zeros((len(fr), len(FEATURES) - fr.shape[1]), np.float32)])
            yield float(seq.frame_t[i]), fr, None if truth is None else str(truth[i])
    elif kind == "sim":
        from mmwave import RadarConfig
        from mmwave.mounting import ROBHAR_MOUNTING
        from mmwave.sim.human import random_script
        from mmwave.sim.recording import simulated_frames

        if cfg is None:
            raise ValueError("sim: sources need the radar --cfg")
        items = parse_script(arg)
        script = random_script([a for a, _ in items], durations=[d for _, d in items], seed=seed)
        yield from simulated_frames(RadarConfig.from_ti_cfg(cfg), script, mounting=mounting or ROBHAR_MOUNTING,
                                    room_points=6, chunk_frames=1, seed=seed)
    elif kind == "capture":
        from mmwave import RadarConfig
        from mmwave.io.dca1000 import iter_frames
        from mmwave.pipeline import Pipeline

        if cfg is None:
            raise ValueError("capture: sources need the radar --cfg the capture was recorded with")
        config = RadarConfig.from_ti_cfg(cfg)
        chain = Pipeline(config)
        f = 0
        for cube in iter_frames(arg, config):
            for cloud in chain(cube):
                t = f * config.frame_period_s
                yield t, conv(cloud, t), None
                f += 1
    elif kind == "uart":
        import serial

        from mmwave import RadarConfig
        from mmwave.io.uart import SerialFrameReader, frame_points, send_cfg

        period = RadarConfig.from_ti_cfg(cfg).frame_period_s if cfg else 0.1
        if cli_port is not None and cfg is None:
            raise ValueError("--cli-port needs the --cfg to send")
        # the data port listens before the radar starts: its first frame is not lost
        port = serial.Serial(arg, 921600, timeout=0.05)
        reader = SerialFrameReader(port, raw_log=raw_log).start()
        first = None
        try:
            if cli_port is not None:  # configure and start the radar (each line waits for Done)
                with serial.Serial(cli_port, 115200, timeout=0.05) as cli:
                    send_cfg(cli, Path(cfg).read_text().splitlines())
            for fr in reader.frames(idle_s=idle_s):
                first = fr.frame_number if first is None else first
                t = (fr.frame_number - first) * period
                cloud = SimpleNamespace(**{k: np.asarray(v, np.float32) for k, v in frame_points(fr).items()})
                yield t, conv(cloud, t), None
        finally:
            reader.stop()
            port.close()
    else:
        raise ValueError(f"unknown source {source!r}; expected uart:PORT, capture:FILE, replay:SEQ.npz or sim:SCRIPT")


def run_stream(recognizer: StreamRecognizer, frames, *, out=None, echo=None, max_frames: int | None = None) -> dict:
    """Drive a recognizer with ``frames`` (from :func:`open_source`); write every event as
    a JSON line to ``out`` and pass it to ``echo``. Returns a summary: events, per-frame
    truth, per-window decisions and latency percentiles."""
    fh = open(Path(out), "w") if out else None
    events, truth, times = [], [], []

    def emit(evs):
        for ev in evs:
            events.append(ev)
            if fh:
                fh.write(json.dumps(ev) + "\n")
            if echo:
                echo(ev)

    try:
        for i, (t, pts, lab) in enumerate(frames):
            if max_frames is not None and i >= max_frames:
                break
            truth.append(lab)
            times.append(t)
            emit(recognizer.push(pts, t))
        emit(recognizer.close())
    finally:
        if fh:
            fh.close()
    lat = np.array(recognizer.latencies_ms)
    stride_s = recognizer.stride * (np.median(np.diff(times)) if len(times) > 1 else 0.1)
    return {"events": events, "frame_t": times, "truth": truth,
            "latency_ms": {"p50": float(np.percentile(lat, 50)) if len(lat) else None,
                           "p99": float(np.percentile(lat, 99)) if len(lat) else None,
                           "windows": int(len(lat))},
            "stride_s": float(stride_s)}
