"""Sub-bin peak refinement: the vertex of a parabola through three log-power samples.

One formula for every stage that refines a peak (range and Doppler of a detected cell,
the azimuth peak of the FFT angle estimator, :func:`mmwave.dsp.aoa.base.peaks_1d`):
through ``(-1, la), (0, lb), (+1, lc)`` (natural logs of the power at the bin before,
at and after the peak) the parabola's vertex lies at

    delta = (la - lc) / (2 (la - 2 lb + lc))

bins from the centre, exact for a Gaussian-shaped peak (a Gaussian is a parabola in
log power; Gaussian interpolation of a windowed FFT peak). The result is clipped to
``[-0.5, 0.5]`` (a vertex farther out belongs to the neighbour) and is 0 where the
curvature is not negative (no maximum through the three samples).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["parabolic_offset", "parabolic_offsets"]


@njit(cache=True)
def parabolic_offset(la: float, lb: float, lc: float) -> float:  # pragma: no cover - compiled
    """Vertex offset in bins (see the module docstring), for scalars; callable from
    numba kernels and from Python. Computed in float64."""
    a = float(la)
    b = float(lb)
    c = float(lc)
    den = a - 2.0 * b + c
    if not den < 0.0:
        return 0.0
    d = 0.5 * (a - c) / den
    # clipped by conditionals: min/max compile as functions of their own in numba
    return -0.5 if d < -0.5 else (0.5 if d > 0.5 else d)


@njit(cache=True)
def _offsets(la, lb, lc, out):  # pragma: no cover - compiled
    for i in range(la.size):
        out[i] = parabolic_offset(la[i], lb[i], lc[i])


def parabolic_offsets(la, lb, lc) -> np.ndarray:
    """:func:`parabolic_offset` element-wise over arrays of one shape (any; broadcast);
    float64 out."""
    a, b, c = np.broadcast_arrays(np.asarray(la, float), np.asarray(lb, float), np.asarray(lc, float))
    out = np.empty(a.shape)
    _offsets(np.ascontiguousarray(a).ravel(), np.ascontiguousarray(b).ravel(), np.ascontiguousarray(c).ravel(),
             out.reshape(-1))
    return out
