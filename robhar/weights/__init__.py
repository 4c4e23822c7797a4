"""The shipped models and where a checkpoint is found and loaded: one place for both.

This folder holds the shipped checkpoints (``NAME.pt``, with ``NAME_hmm.json`` beside it
for the HMM smoothers and ``NAME_metrics.jsonl`` from training), their ``RESULTS.md`` and
``stamp_frame.py`` (a script). A weights argument everywhere in robhar is a checkpoint
path or the name of a shipped model (``mmactivity``, ``sim``): :func:`resolve_weights`
turns it into a path, :func:`load_checkpoint` into ``(model, meta)``,
:func:`resolve_hmm` finds the HMM saved beside it (:func:`hmm_path` names that file) and
:func:`model_frame` says which coordinate frame the model takes its points in.

Light to import: torch and the models are imported when a checkpoint is loaded. Nothing
here imports evaluation, training or the datasets (checked by ``make lint``).
"""

from __future__ import annotations

from pathlib import Path

from mmwave.errors import FrameError

__all__ = ["WEIGHTS_DIR", "resolve_weights", "load_checkpoint", "hmm_path", "resolve_hmm", "model_frame"]

WEIGHTS_DIR = Path(__file__).resolve().parent


def resolve_weights(w) -> Path:
    """A checkpoint path, or the name of a shipped model (``mmactivity``)."""
    p = Path(w)
    if p.is_file():
        return p
    shipped = WEIGHTS_DIR / f"{w}.pt"
    if shipped.exists():
        return shipped
    names = sorted(q.stem for q in WEIGHTS_DIR.glob("*.pt"))
    raise FileNotFoundError(f"no weights {w!r}: not a file, and the shipped models are {names or 'none yet'}")


def load_checkpoint(path):
    """(model in eval mode, meta) from a ``best.pt``."""
    import torch

    from ..models import build_model

    ck = torch.load(path, weights_only=False)
    meta = ck["meta"]
    model = build_model(meta["model"], **meta["params"])
    model.load_state_dict(ck["state_dict"])
    model.eval()
    return model, meta


def hmm_path(weights_path) -> Path:
    """Where the HMM of the checkpoint at ``weights_path`` is kept: ``NAME_hmm.json``
    beside ``NAME.pt``."""
    p = Path(weights_path)
    return p.with_name(p.stem + "_hmm.json")


def resolve_hmm(weights):
    """The HMM saved beside a checkpoint (``NAME_hmm.json`` for ``NAME.pt``)."""
    import json

    from ..transition import HMM

    p = resolve_weights(weights)
    h = hmm_path(p)
    if not h.exists():
        raise FileNotFoundError(f"no HMM beside {p} (expected {h}; make one with `robhar fit-hmm --weights {weights}`)")
    return HMM.from_dict(json.loads(h.read_text()))


def model_frame(meta: dict, weights=None) -> str:
    """The coordinate frame a checkpoint's model takes its points in (``meta["frame"]``).

    There is no fallback for checkpoints that do not record one: a recipe does not prove
    which points trained the model (``train(data=...)`` overrides it).

    Raises
    ------
    FrameError
        The checkpoint records no frame.
    """
    frame = meta.get("frame")
    if frame is None:
        name = f"weights {weights}" if weights is not None else "these weights"
        raise FrameError(f"{name} record no coordinate frame for their input points (made before checkpoints "
                         "recorded it, or trained on sequences that declare none); if you know it, add it with "
                         "`python robhar/weights/stamp_frame.py WEIGHTS.pt --frame radar|floor|ros`")
    return str(frame)
