"""Streaming keeps up: per-window latency of the real-time recognizer (hybrid alignment
of the new frame, the model on one window, the online smoother), one thread, for the
shipped simulation model (1.5 s windows every 0.2 s) and the MMActivity model (2 s
windows every 0.33 s), each smoother. p50 and p99 over the windows of a replayed
recording, the stride beside them; the baseline in the same run is the model call
alone. Also the end-to-end frame cost of the simulated source (IF synthesis + chain).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine  # noqa: E402

from robhar.stream import StreamRecognizer, open_source  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def frames_for(weights, n_frames, seed=0):
    """A recording in the model's own frame: simulated for 'sim', random-walk points for
    MMActivity's (the latency does not depend on what the points show)."""
    if weights == "sim":
        src = open_source("sim:walking:4,falling:1.1,lying:5,rising:3,standing:4", cfg=str(ROOT / "cfg/radar/robhar_3x4.cfg"),
                          seed=seed)
        t0 = time.perf_counter()
        frames = [(t, p) for t, p, _ in src][:n_frames]
        return frames, (time.perf_counter() - t0) / max(1, len(frames))
    rng = np.random.default_rng(seed)
    return [(i / 30.0, rng.normal(0, 0.3, (int(rng.integers(5, 40)), 5)).astype(np.float32) + [0, 1.5, 0, 0, 10])
            for i in range(n_frames)], None


def main():
    torch.set_num_threads(1)
    print(f"machine: {machine()}; torch threads 1")
    print(f"{'model':11s} {'smoother':8s} {'windows':>7s} {'p50 ms':>7s} {'p99 ms':>7s} {'model-only p50':>15s} "
          f"{'stride ms':>9s} {'p99/stride':>10s}")
    for weights, n in (("sim", 180), ("mmactivity", 600)):
        frames, per_frame = frames_for(weights, n)
        if per_frame is not None:
            print(f"  (simulated source: {1e3 * per_frame:.1f} ms per 100 ms frame for IF synthesis + chain)")
        for smooth in ("none", "hmm", "ctc", "hmm-ctc"):
            rec = StreamRecognizer(weights, smooth=smooth)
            for t, p in frames:
                rec.push(p, t)
            rec.close()
            lat = np.array(rec.latencies_ms)
            # baseline: the model call alone on one window
            x = torch.zeros(1, rec.L, rec.AS, len(rec.cols))
            m = torch.ones(1, rec.L, rec.AS, dtype=torch.bool)
            ts = []
            with torch.no_grad():
                for _ in range(30):
                    t0 = time.perf_counter()
                    rec.model(x, m)
                    ts.append(1e3 * (time.perf_counter() - t0))
            stride_ms = 1e3 * rec.stride * (frames[1][0] - frames[0][0])
            print(f"{weights:11s} {smooth:8s} {len(lat):7d} {np.percentile(lat, 50):7.2f} {np.percentile(lat, 99):7.2f} "
                  f"{np.median(ts):15.2f} {stride_ms:9.0f} {np.percentile(lat, 99) / stride_ms:10.3f}")


if __name__ == "__main__":
    main()
