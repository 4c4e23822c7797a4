"""Evaluation on MMActivity splits and per-frame prediction on any sequence file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from .data import MMActivity, build_windows, hybrid_align, make_windows, window_frames
from .metrics import classification_report
from .train import load_checkpoint, predict_windows

__all__ = ["resolve_weights", "evaluate", "predict_sequence"]

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"


def resolve_weights(w) -> Path:
    """A checkpoint path, or the name of a shipped model (``mmactivity``)."""
    p = Path(w)
    if p.exists():
        return p
    shipped = WEIGHTS_DIR / f"{w}.pt"
    if shipped.exists():
        return shipped
    names = sorted(q.stem for q in WEIGHTS_DIR.glob("*.pt"))
    raise FileNotFoundError(f"no weights {w!r}: not a file, and the shipped models are {names or 'none yet'}")


def evaluate(weights, root=None, split: str = "Test", stride_frames: int | None = None) -> dict:
    """The classification report of a checkpoint on an MMActivity split (windows every
    ``stride_frames``, default the stride the model was trained with)."""
    model, meta = load_checkpoint(resolve_weights(weights))
    d = meta["recipe"]["data"]
    if d.get("dataset", "mmactivity") == "sim":  # `root`: a separately seeded simulated dataset
        from .data.simdata import SimDataset

        if root is None:
            raise ValueError("a model trained on simulated data is evaluated on a simulated dataset: give its "
                             "directory (`robhar simulate-dataset ... --seed 1`)")
        ds = SimDataset(root)
        seqs = ds.load(ds.recordings("discrete", meta["classes"]))
        split = "discrete"
    else:
        seqs = MMActivity(root, near_field_m=d.get("near_field_m")).load_split(split)
    ws = build_windows(seqs, classes=meta["classes"], window_s=meta["window_s"],
                       stride_frames=stride_frames or meta["stride_frames"], size=meta["align"],
                       features=meta["features"], seed=0, min_purity=d.get("min_purity", 0.0))
    probs = predict_windows(model, ws, meta["model"])
    rep = classification_report(ws.label, probs.argmax(1), meta["classes"])
    rep.update({"split": split, "windows": len(ws), "model": meta["model"], "n_parameters": meta["n_parameters"]})
    return rep


def predict_sequence(seq, weights, *, window_s: float | None = None, stride_s: float | None = None):
    """Per-frame class probabilities of a sequence: every frame gets the mean of the
    windows that contain it (frames before the first full window take the first).

    Returns (probabilities (frames, classes), classes).
    """
    model, meta = load_checkpoint(resolve_weights(weights))
    window_s = window_s or meta["window_s"]
    rate = seq.frame_rate_hz if np.isfinite(seq.frame_rate_hz) else 1.0 / 0.1
    L = window_frames(window_s, rate)
    if L != meta["window_frames"]:
        raise ValueError(f"{window_s} s is {L} frames at {rate:.2f} frames/s but the model was trained on "
                         f"{meta['window_frames']}-frame windows")
    stride = window_frames(stride_s, rate) if stride_s else meta["stride_frames"]
    F = seq.n_frames
    if F < L:
        raise ValueError(f"the sequence has {F} frames, fewer than one {L}-frame window")
    w = make_windows(seq, window_s, stride_frames=stride, frame_rate_hz=rate)
    cols = seq.feature_index(meta["features"])
    aligned, empty = hybrid_align(seq.points, seq.offsets, meta["align"], columns=cols, rng=0)
    frames = w.start[:, None] + np.arange(L)[None]
    model.eval()
    probs = []
    with torch.no_grad():
        for s in range(0, len(frames), 128):
            fr = frames[s:s + 128]
            if meta["model"] in ("td-cnn-bilstm", "td-cnn-mlp"):
                raise ValueError("per-frame prediction is implemented for the point-cloud models")
            x = torch.from_numpy(aligned[fr])
            m = torch.from_numpy(np.repeat((~empty[fr])[..., None], meta["align"], axis=2))
            probs.append(torch.softmax(model(x, m), -1).numpy())
    probs = np.concatenate(probs)
    acc = np.zeros((F, probs.shape[1]))
    cnt = np.zeros(F)
    for p, st in zip(probs, w.start):
        acc[st:st + L] += p
        cnt[st:st + L] += 1
    first = w.start[0]
    acc[:first] = probs[0]
    cnt[:first] = 1
    last_end = w.start[-1] + L
    acc[last_end:] = probs[-1]
    cnt[last_end:] = 1
    return acc / cnt[:, None], list(meta["classes"])

