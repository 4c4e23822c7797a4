"""Training: a TOML recipe -> a resumable run directory with the best weights.

Run directory: ``config.json`` (the recipe as used), ``metrics.jsonl`` (one line per
epoch: losses, validation figures, learning rate, seconds), ``best.pt`` (the model with
the best validation macro-F1, with everything needed to use it: model name and
arguments, classes, features, the coordinate frame of the training points (``frame``:
radar, floor or ros, :mod:`mmwave.frames`), window, alignment size) and ``last.pt`` (model, optimizer
and schedule state, to resume). Validation is a split of MMActivity's Train recordings
by whole recordings; the Test split is never looked at here.
"""

from __future__ import annotations

import copy
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import tomllib
import torch
from torch import nn

from . import distributed as dd
from .data import FEATURE_SETS, MMACTIVITY_CLASSES, MMActivity, SPCAConfig, build_windows, spca, voxelize
from .errors import ParameterError
from .metrics import classification_report
from .models import VOXEL_MODELS, build_model, parameter_count

__all__ = ["DEFAULT_RECIPE", "load_recipe", "prepare_data", "train", "predict_windows"]

DEFAULT_RECIPE = {
    "data": {"root": None, "window_s": 2.0, "stride_frames": 10, "align": 25, "features": "xyzv",
             "near_field_m": 0.2, "val_fraction": 0.2, "split_seed": 0},
    "model": {"name": "lpn-bililstm", "params": {}},
    "train": {"epochs": 40, "batch_size": 64, "lr": 3e-3, "weight_decay": 1e-2, "warmup_epochs": 2,
              "patience": 12, "class_weights": True, "seed": 0, "threads": 2, "label_smoothing": 0.05},
    "spca": {"enabled": True, "rotation_deg": [-45.0, 45.0], "stretch_horizontal": [0.9, 1.1],
             "stretch_vertical": [0.9, 1.1], "shift_xy_m": [-0.1, 0.1], "shift_z_m": [0.0, 0.0], "jitter_m": 0.01},
}


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def load_recipe(path=None, **overrides) -> dict:
    """The default recipe, updated by a TOML file and then by ``section.key=value`` overrides."""
    r = copy.deepcopy(DEFAULT_RECIPE)
    if path is not None:
        r = _merge(r, tomllib.loads(Path(path).read_text()))
    for key, v in overrides.items():
        sec, name = key.split(".", 1)
        r.setdefault(sec, {})[name] = v
    unknown = set(r) - set(DEFAULT_RECIPE)
    if unknown:
        raise ParameterError(f"unknown recipe sections {sorted(unknown)}; expected {sorted(DEFAULT_RECIPE)}")
    return r


def sim_recordings(roots, val_fraction: float, *, seed: int, classes) -> tuple[list, list]:
    """The discrete recordings of one simulated dataset or several (a list of roots:
    ``robhar track-dataset``'s beside ``robhar simulate-dataset``'s), each split by
    whole recordings per activity folder (:meth:`SimDataset.validation_split`) alike:
    (train paths, validation paths)."""
    from .data.simdata import SimDataset

    tr, va = [], []
    for root in roots if isinstance(roots, (list, tuple)) else [roots]:
        a, b = SimDataset(root).validation_split(val_fraction, seed=seed, classes=classes)
        tr, va = tr + a, va + b
    return tr, va


def prepare_data(recipe: dict, *, limit_per_class: int | None = None):
    """Train and validation WindowSets from MMActivity's Train split (by recording)."""
    d = recipe["data"]
    feats = FEATURE_SETS[d["features"]]
    if d.get("dataset", "mmactivity") == "sim":  # a `robhar simulate-dataset` directory
        from .data.sequence import PointCloudSequence
        from .data.simdata import SIM_CLASSES

        classes = tuple(d.get("classes") or SIM_CLASSES)
        tr, va = sim_recordings(d["root"], d["val_fraction"], seed=d["split_seed"], classes=classes)
        if limit_per_class:
            tr = [p for c in classes for p in [q for q in tr if q.parent.name == c][:limit_per_class]]
            va = [p for c in classes for p in [q for q in va if q.parent.name == c][:max(1, limit_per_class // 3)]]
        kw = dict(classes=classes, window_s=d["window_s"], stride_frames=d["stride_frames"], size=d["align"],
                  features=feats, min_purity=d.get("min_purity", 0.0))
        return (build_windows([PointCloudSequence.load(p) for p in tr], seed=recipe["train"]["seed"], **kw),
                build_windows([PointCloudSequence.load(p) for p in va], seed=recipe["train"]["seed"] + 1, **kw))
    ds = MMActivity(d.get("root"), near_field_m=d.get("near_field_m"))
    tr, va = ds.validation_split(d["val_fraction"], seed=d["split_seed"])
    if limit_per_class:
        tr = [p for c in MMACTIVITY_CLASSES for p in [q for q in tr if q.parent.name == c][:limit_per_class]]
        va = [p for c in MMACTIVITY_CLASSES for p in [q for q in va if q.parent.name == c][:max(1, limit_per_class // 3)]]
    kw = dict(classes=MMACTIVITY_CLASSES, window_s=d["window_s"], stride_frames=d["stride_frames"],
              size=d["align"], features=feats)
    return (build_windows(ds.load_split("Train", tr), seed=recipe["train"]["seed"], **kw),
            build_windows(ds.load_split("Train", va), seed=recipe["train"]["seed"] + 1, **kw))


def _voxels(ws, idx):
    """Voxel grids ``(batch, time, 10, 32, 32)`` of windows idx, from the raw points."""
    out = []
    starts = np.concatenate([[0], np.cumsum([len(o) - 1 for _, o, _ in ws._ragged])])
    for i in idx:
        rec = int(ws.recording[i])
        points, offsets, _ = ws._ragged[rec]
        f0 = int(ws.start[i] - starts[rec])
        off = offsets[f0:f0 + ws.length + 1]
        out.append(voxelize(points[off[0]:off[-1]], off - off[0]))
    return np.stack(out)


def _batch(ws, idx, model_name, spca_cfg, rng):
    y = torch.from_numpy(ws.label[idx])
    if model_name in VOXEL_MODELS:
        return torch.from_numpy(_voxels(ws, idx)), None, y
    x, _ = ws.batch(idx)
    if spca_cfg is not None:
        x = spca(x, spca_cfg, rng).astype(np.float32, copy=False)
    frames = ws.start[idx, None] + np.arange(ws.length)[None]
    mask = ~ws.empty[frames]  # (batch, time): frames with points of their own
    m = torch.from_numpy(np.repeat(mask[..., None], x.shape[2], axis=2))
    return torch.from_numpy(np.ascontiguousarray(x)), m, y


def predict_windows(model, ws, model_name, batch_size: int = 256) -> np.ndarray:
    """Class probabilities ``(windows, classes)``."""
    model.eval()
    out = []
    with torch.no_grad():
        for s in range(0, len(ws), batch_size):
            idx = np.arange(s, min(s + batch_size, len(ws)))
            x, m, _ = _batch(ws, idx, model_name, None, None)
            out.append(torch.softmax(model(x, m), dim=-1).numpy())
    return np.concatenate(out) if out else np.zeros((0, len(ws.classes)))


def _lr(epoch_f: float, base: float, warmup: float, total: int) -> float:
    if epoch_f < warmup:
        return base * (epoch_f + 1e-3) / warmup
    return base * 0.5 * (1 + math.cos(math.pi * min(1.0, (epoch_f - warmup) / max(total - warmup, 1e-9))))


def provenance() -> dict:
    """What made a run, so that a reader can reproduce it: the code revision (``git
    rev-parse HEAD``, ``+dirty`` when the tree has uncommitted changes, ``None`` outside a
    git checkout), the versions of Python and the numeric libraries, and the machine."""
    import platform
    import subprocess

    import numba
    import scipy

    from . import __version__

    root = Path(__file__).resolve().parents[1]
    rev = None
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip() or None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        if rev and dirty:
            rev += "+dirty"
    except (OSError, subprocess.SubprocessError):
        pass
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"code_revision": rev, "robhar": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__,
            "torch": torch.__version__, "machine": f"{cpu}, {os.cpu_count()} cores, {platform.system()}"}


def train(recipe: dict, out_dir, *, progress: bool = True, resume: bool = False, data=None) -> dict:
    """Train per the recipe into ``out_dir``; returns the best validation report.

    Under ``torchrun`` (``WORLD_SIZE`` > 1) every process takes its slice of each
    global batch of ``batch_size`` and rank 0 writes the run directory; see
    :mod:`robhar.distributed` for why the result is the one-process result.
    """
    from tqdm import tqdm

    rank, size = dd.init_from_env()
    lead = rank == 0
    out = Path(out_dir)
    if lead:
        out.mkdir(parents=True, exist_ok=True)
    t = recipe["train"]
    progress = progress and lead
    torch.manual_seed(t["seed"])
    torch.set_num_threads(max(1, int(t.get("threads", 2)) // size))
    rng = np.random.default_rng(t["seed"])
    tr, va = data if data is not None else prepare_data(recipe)
    name = recipe["model"]["name"]
    params = dict(recipe["model"].get("params", {}))
    params.setdefault("n_classes", len(tr.classes))
    if name not in VOXEL_MODELS:
        params.setdefault("in_features", len(tr.features))
    else:
        params.pop("in_features", None)
    model = build_model(name, **params)
    net = model
    if size > 1:
        dd.convert_batchnorm(model)
        net = torch.nn.parallel.DistributedDataParallel(model)
    opt = torch.optim.AdamW(model.parameters(), lr=t["lr"], weight_decay=t["weight_decay"])
    counts = np.bincount(tr.label, minlength=len(tr.classes)).astype(float)
    weight = torch.tensor(counts.sum() / (len(counts) * np.maximum(counts, 1)), dtype=torch.float32) \
        if t.get("class_weights", True) else None
    smoothing = float(t.get("label_smoothing", 0.0))
    sp = recipe["spca"]
    spca_cfg = SPCAConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in sp.items() if k != "enabled"}) \
        if sp.get("enabled", True) else None
    start_epoch, best_f1, stale = 0, -1.0, 0
    best_report = None
    meta = {"model": name, "params": params, "classes": list(tr.classes), "features": list(tr.features),
            "frame": tr.frame, "window_s": recipe["data"]["window_s"], "window_frames": tr.length, "align": tr.size,
            "stride_frames": recipe["data"]["stride_frames"], "n_parameters": parameter_count(model),
            "recipe": recipe, "provenance": provenance()}
    if resume and (out / "last.pt").exists():
        ck = torch.load(out / "last.pt", weights_only=False)
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        start_epoch, best_f1, stale = ck["epoch"] + 1, ck["best_f1"], ck["stale"]
        rng = ck["rng"]
        torch.set_rng_state(ck["torch_rng"])
    elif lead:
        (out / "metrics.jsonl").write_text("")
    if lead:
        (out / "config.json").write_text(json.dumps(meta, indent=1, default=str))
    steps = max(1, math.ceil(len(tr) / t["batch_size"]))
    for epoch in range(start_epoch, t["epochs"]):
        t0 = time.time()
        if epoch > 0 and name not in VOXEL_MODELS:
            tr.resample(seed=int(rng.integers(2 ** 31)))  # fresh hybrid alignment each epoch
        model.train()
        perm = rng.permutation(len(tr))
        total, n = 0.0, 0
        bar = tqdm(range(steps), desc=f"epoch {epoch + 1}/{t['epochs']}", unit="batch", disable=not progress,
                   leave=False)
        for s in bar:
            for g in opt.param_groups:
                g["lr"] = _lr(epoch + s / steps, t["lr"], t["warmup_epochs"], t["epochs"])
            idx = perm[s * t["batch_size"]:(s + 1) * t["batch_size"]]
            if len(idx) < size:
                continue  # a last batch too small to give every process a window
            part = dd.local_slice(len(idx), rank, size)
            y_all = torch.from_numpy(tr.label[idx])
            norm = float(weight[y_all].sum()) if weight is not None else float(len(idx))
            if name in VOXEL_MODELS:  # no random draw: build this rank's part only
                x, m, y = _batch(tr, idx[part], name, None, rng)
            else:  # draw SPCA for the whole global batch (same rng on every rank), then slice
                x, m, y = _batch(tr, idx, name, spca_cfg, rng)
                x, m, y = x[part], m[part], y[part]
            loss = dd.weighted_ce_sum(net(x, m), y, weight, smoothing, norm) * size  # DDP averages over ranks
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), 5.0)
            opt.step()
            batch_loss = loss.detach()
            if size > 1:
                torch.distributed.all_reduce(batch_loss)
            total += float(batch_loss) / size * len(idx)
            n += len(idx)
            bar.set_postfix(loss=f"{total / n:.3f}")
        probs = predict_windows(model, va, name)
        rep = classification_report(va.label, probs.argmax(1), tr.classes)
        row = {"epoch": epoch + 1, "train_loss": total / max(n, 1), "val_macro_f1": rep["macro_f1"],
               "val_accuracy": rep["micro_accuracy"], "val_mean_class_f1": rep["mean_class_f1"],
               "lr": opt.param_groups[0]["lr"], "seconds": time.time() - t0}
        if lead:
            with open(out / "metrics.jsonl", "a") as f:
                f.write(json.dumps(row) + "\n")
        if progress:
            print(f"epoch {epoch + 1}: loss {row['train_loss']:.3f}, val macro-F1 {rep['macro_f1']:.2f}, "
                  f"accuracy {rep['micro_accuracy']:.2f} ({row['seconds']:.0f} s)")
        if rep["macro_f1"] > best_f1:
            best_f1, stale, best_report = rep["macro_f1"], 0, rep
            if lead:
                torch.save({"state_dict": model.state_dict(), "meta": {**meta, "val": rep, "epoch": epoch + 1}},
                           out / "best.pt")
        else:
            stale += 1
        if lead:
            torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(), "epoch": epoch,
                        "best_f1": best_f1, "stale": stale, "rng": rng, "torch_rng": torch.get_rng_state()},
                       out / "last.pt")
        if stale >= t["patience"]:
            break
    return best_report or {}

