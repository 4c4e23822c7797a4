"""Inference latency per window (batch 1, one thread) and training time per epoch
(MMActivity's 7,198 training windows at batch 64, one thread and two threads), for each
model; for the LPN models also the fast inference path (robhar.models.fast, what
StreamRecognizer, predict and evaluate run) against the reference path in the same run:
the two are timed alternately on the same inputs (the shipped weights), each figure the
median of the repeats, their outputs compared (largest probability difference). The
machine named.

    python bench/bench_har.py                 # everything
    python bench/bench_har.py --skip-training # inference only (about a minute)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, median_time  # noqa: E402

from robhar.models import MODELS, VOXEL_MODELS, build_model, parameter_count  # noqa: E402
from robhar.models.fast import fast_model  # noqa: E402
from robhar.weights import load_checkpoint, resolve_weights  # noqa: E402

TRAIN_WINDOWS = 7198
# (row, shipped weights): the window each was trained on
FAST_ROWS = (("LPN-BiLiLSTM, MMActivity window (60 frames x AS 25)", "mmactivity"),
             ("LPN-BiLiLSTM, sim window (15 frames x AS 64)", "sim"),
             ("LPN-GRU, MMActivity window (60 frames x AS 25)", "mmactivity_lpn_gru"))


def inputs(name, b, frames=60, align=25, seed=0):
    g = torch.Generator().manual_seed(seed)
    if name in VOXEL_MODELS:
        return torch.rand(b, frames, 10, 32, 32, generator=g), None
    x = torch.randn(b, frames, align, 4, generator=g) + torch.tensor([0.0, 2.0, 0.5, 0.0])
    return x, torch.ones(b, frames, align, dtype=torch.bool)


def fast_vs_reference(repeats: int):
    """Per row: reference and fast median / p99 ms (wall clock), the median CPU time of
    the calling thread (``time.thread_time``: what the call costs on a core of its own,
    the figure that holds on a loaded machine), the ratios, the largest difference."""
    torch.set_num_threads(1)
    print(f"\nfast inference path vs the reference path, batch 1, one thread, {repeats} alternating repeats "
          "(wall median / p99 ms; thread CPU median ms):")
    print(f"{'window':52s} {'reference':>15s} {'fast':>15s} {'speed-up':>8s} {'ref CPU':>8s} {'fast CPU':>8s} "
          f"{'speed-up':>8s} {'max |dp|':>9s}")
    for row, weights in FAST_ROWS:
        ref, meta = load_checkpoint(resolve_weights(weights))
        fast = fast_model(ref)
        T, A = meta["window_frames"], meta["align"]
        x, m = inputs(meta["model"], 1, T, A)
        m = m.clone()
        m[0, :3, A // 2:] = False  # some padding, as hybrid alignment leaves it
        with torch.no_grad():
            for _ in range(5):
                ref(x, m)
                fast(x, m)
            tr, tf, cr, cf = [], [], [], []
            for _ in range(repeats):
                c0, t0 = time.thread_time(), time.perf_counter()
                a = ref(x, m)
                c1, t1 = time.thread_time(), time.perf_counter()
                b = fast(x, m)
                c2, t2 = time.thread_time(), time.perf_counter()
                tr.append(1e3 * (t1 - t0))
                tf.append(1e3 * (t2 - t1))
                cr.append(1e3 * (c1 - c0))
                cf.append(1e3 * (c2 - c1))
            dp = float((torch.softmax(a, -1) - torch.softmax(b, -1)).abs().max())
        r50, f50, rc, fc = np.median(tr), np.median(tf), np.median(cr), np.median(cf)
        print(f"{row:52s} {r50:7.2f} / {np.percentile(tr, 99):5.2f} {f50:7.2f} / {np.percentile(tf, 99):5.2f} "
              f"{r50 / f50:7.1f}x {rc:8.2f} {fc:8.2f} {rc / fc:7.1f}x {dp:9.1e}")


def reference_table(training: bool):
    print(f"\n{'model':15s} {'params':>8s} {'infer ms (b=1, 1 thr)':>22s} {'p99':>7s} {'epoch s (1 thr)':>16s} "
          f"{'epoch s (2 thr)':>16s}")
    for name in MODELS:
        kw = {"frames": 60} if name == "td-cnn-mlp" else {}
        m = build_model(name, **kw)
        torch.set_num_threads(1)
        m.eval()
        x1, m1 = inputs(name, 1)
        with torch.no_grad():
            m(x1, m1)
            ts = []
            for _ in range(30):
                t = time.perf_counter()
                m(x1, m1)
                ts.append((time.perf_counter() - t) * 1e3)
        epoch = {1: float("nan"), 2: float("nan")}
        if training:
            m.train()
            opt = torch.optim.AdamW(m.parameters(), 1e-3)
            xb, mb = inputs(name, 64)
            yb = torch.randint(0, 5, (64,))

            def step(m=m, xb=xb, mb=mb, yb=yb, opt=opt):
                loss = torch.nn.functional.cross_entropy(m(xb, mb), yb)
                opt.zero_grad()
                loss.backward()
                opt.step()

            step()
            for thr in (1, 2):
                torch.set_num_threads(thr)
                epoch[thr] = median_time(step, 3) * TRAIN_WINDOWS / 64
        print(f"{name:15s} {parameter_count(m):8d} {np.median(ts):22.2f} {np.percentile(ts, 99):7.2f} "
              f"{epoch[1]:16.0f} {epoch[2]:16.0f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--skip-training", action="store_true", help="inference only")
    ap.add_argument("--repeats", type=int, default=200, help="alternating repeats of the fast/reference timing")
    args = ap.parse_args()
    print(f"machine: {machine()}; torch {torch.__version__}")
    fast_vs_reference(args.repeats)
    reference_table(not args.skip_training)


if __name__ == "__main__":
    main()
