"""One entry point for the smoothers: ``none``, ``hmm``, ``ctc`` and ``hmm-ctc``,
offline over a whole sequence of steps and online, one step at a time.

``hmm-ctc`` (the paper's combination): the CTC blank placeholder decides how much
evidence a step carries (a confident, unmixed window: all of it; an unsure or mixed
one: little), the HMM's emissions are tempered by it, so its transition model bridges
the transitions, and the decoded path loses runs shorter than ``min_steps`` to their
neighbours, as CTC's collapse would.
"""

from __future__ import annotations

import numpy as np

from .ctc import add_blank, ctc_smooth, frames_from_decoding
from .hmm import HMM, OnlineViterbi, viterbi

__all__ = ["SMOOTHERS", "smooth", "Smoother"]

SMOOTHERS = ("none", "hmm", "ctc", "hmm-ctc")


def _check(method, hmm):
    if method not in SMOOTHERS:
        raise ValueError(f"unknown smoother {method!r}; expected one of {SMOOTHERS}")
    if method in ("hmm", "hmm-ctc") and hmm is None:
        raise ValueError(f"--smooth {method} needs an HMM (estimate_hmm, or the one shipped with the weights)")


def _tempered(probs, hmm: HMM, threshold):
    pb = add_blank(probs, threshold=threshold)
    return hmm.log_emissions(probs) * (1.0 - pb[:, -1])[:, None]


def smooth(probs: np.ndarray, method: str = "hmm-ctc", hmm: HMM | None = None, *, threshold: float = 0.6,
           min_steps: int = 3) -> np.ndarray:
    """Per-step class indices ``(T,)`` from posteriors ``probs (T, C)``."""
    _check(method, hmm)
    p = np.asarray(probs, dtype=float)
    if len(p) == 0:
        return np.zeros(0, dtype=np.int64)
    if method == "none":
        return p.argmax(1)
    if method == "ctc":
        return ctc_smooth(p, threshold=threshold, min_steps=min_steps)
    if method == "hmm":
        return viterbi(hmm.log_emissions(p), hmm.log_trans, hmm.log_start)
    path = viterbi(_tempered(p, hmm, threshold), hmm.log_trans, hmm.log_start)
    return frames_from_decoding(path, p.shape[1], min_steps=min_steps)


class Smoother:
    """Online smoothing: :meth:`push` one step's posteriors, get ``(step, class)``
    decisions as they become final (for the HMM smoothers when the survivor paths
    merge, at most ``lag`` steps late; a new activity is confirmed after ``min_steps``
    steps by the CTC ones)."""

    def __init__(self, method: str = "hmm-ctc", hmm: HMM | None = None, *, lag: int = 5, threshold: float = 0.6,
                 min_steps: int = 3):
        _check(method, hmm)
        self.method, self.hmm, self.threshold, self.min_steps = method, hmm, threshold, min_steps
        self.lag = lag if method in ("hmm", "hmm-ctc") else 0
        self._viterbi = OnlineViterbi(hmm.log_trans, hmm.log_start, lag) if method.startswith("hmm") else None
        self.t = 0
        self._out = 0  # steps decided so far
        self._current = None
        self._candidate, self._count = None, 0

    def _confirm(self, s: int, unsure: bool) -> int:
        """CTC-style: blanks keep the current activity; a new one needs min_steps steps."""
        if self._current is None:
            self._current = s
        if unsure or s == self._current:
            self._candidate, self._count = None, 0
            return self._current
        if s == self._candidate:
            self._count += 1
        else:
            self._candidate, self._count = s, 1
        if self._count >= self.min_steps:
            self._current, self._candidate, self._count = s, None, 0
        return self._current

    def push(self, probs_t: np.ndarray) -> list[tuple[int, int]]:
        p = np.asarray(probs_t, dtype=float)
        self.t += 1
        if self.method == "none":
            self._out += 1
            return [(self.t - 1, int(p.argmax()))]
        unsure = bool(add_blank(p[None], threshold=self.threshold)[0, -1] > 0.5)
        if self.method == "ctc":
            self._out += 1
            return [(self.t - 1, self._confirm(int(p.argmax()), unsure))]
        e = self.hmm.log_emissions(p[None])[0]
        if self.method == "hmm-ctc":
            e = _tempered(p[None], self.hmm, self.threshold)[0]
        return self._finish(self._viterbi.push(e))

    def _finish(self, decided):
        out = []
        for step, s in decided:
            if self.method == "hmm-ctc":
                s = self._confirm(int(s), False)
            out.append((int(step), int(s)))
        self._out += len(out)
        return out

    def flush(self) -> list[tuple[int, int]]:
        if self._viterbi is None:
            return []
        return self._finish(self._viterbi.flush())
