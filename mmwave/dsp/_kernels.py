"""Numba kernels of the Doppler and integration stages (private; see doppler.py, mimo.py).

The fused range-Doppler kernels call FFTs from inside numba through rocket-fft (PyPI
``rocket-fft``): numba-callable bindings of DUCC0, the C++ FFT library behind
scipy.fft. Its low-level ``c2c(ain, aout, axes, forward, fct, nthreads)`` / ``r2c``
write into ``aout``, whose shape sets the transform lengths (a shorter input is
zero-padded); see rocket_fft/lowlevel.py.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import overload
from rocket_fft import c2c, r2c


@njit(cache=True)
def _slow_time_last(rf, w, remove_mean, n_fft):  # pragma: no cover - compiled
    """(F, C, T, R, B) -> (F, T, R, B, n_fft): optional mean removal over C, window,
    zero padding, slow time made the contiguous last axis, in one pass."""
    F, C, T, R, B = rf.shape
    out = np.zeros((F, T, R, B, n_fft), np.complex64)
    mean = np.zeros(B, np.complex64)
    inv = np.float32(1.0 / C)
    for f in range(F):
        for t in range(T):
            for r in range(R):
                if remove_mean:
                    for b in range(B):
                        mean[b] = 0
                    for c in range(C):
                        for b in range(B):
                            mean[b] += rf[f, c, t, r, b]
                    for b in range(B):
                        mean[b] *= inv
                # blocks of range bins: contiguous reads, a few output rows at a time
                for b0 in range(0, B, 16):
                    b1 = min(b0 + 16, B)
                    for c in range(C):
                        wc = w[c]
                        for b in range(b0, b1):
                            out[f, t, r, b, c] = (rf[f, c, t, r, b] - mean[b]) * wc
    return out


@njit(cache=True)
def _power_shifted(x):  # pragma: no cover - compiled
    """(F, T, R, B, D) unshifted Doppler spectra -> (F, D, B) float32 power summed over
    T and R, Doppler fftshifted (zero velocity at D // 2)."""
    F, T, R, B, D = x.shape
    acc = np.zeros((B, D), np.float32)
    out = np.empty((F, D, B), np.float32)
    h = D // 2
    for f in range(F):
        acc[:] = 0
        for t in range(T):
            for r in range(R):
                for b in range(B):
                    for k in range(D):
                        v = x[f, t, r, b, k]
                        acc[b, k] += v.real * v.real + v.imag * v.imag
        for k in range(D):
            ks = k + h if k + h < D else k + h - D
            for b in range(B):
                out[f, ks, b] = acc[b, k]
    return out


# ------------------------------------------------ the fused range-Doppler stage
def _range_fft_rows(win, out, axes):  # pragma: no cover - replaced by its overload in numba
    """``out = FFT(win)`` along ``axes``: ``c2c`` for complex rows, ``r2c`` for real ones."""


@overload(_range_fft_rows)
def _range_fft_rows_impl(win, out, axes):  # pragma: no cover - typing
    if isinstance(win.dtype, types.Complex):
        return lambda win, out, axes: c2c(win, out, axes, True, 1.0, 1)
    return lambda win, out, axes: r2c(win, out, axes, True, 1.0, 1)


@njit(cache=True, error_model="numpy")
def _range_doppler(cube, w_r, w_d, remove_mean, power, spec, spec_f, win, rfa, rf, tmp, tf, mean, ax0,
                  ax1):  # pragma: no cover - compiled
    """(F, C, T, R, N) complex64 or float32 samples -> ``power`` (F, D, B) float32
    (Doppler shifted; range bins >= nb left as given: zero) and ``spec`` (F, T, R, D, nb)
    complex64, the spectra (unshifted), written through it and ``spec_f``, its float32
    view (F, T, R, D, 2 nb).

    One antenna at a time, so that its chirps stay in cache: the range window, the range
    FFT (zero-padded to n_range; a real-input FFT for real samples), the mean over chirps
    removed, the Doppler window, the Doppler FFT of range bins ``< nb`` (zero-padded to
    D) and ``|X|^2`` added to the map. The arithmetic, in float32, is that of
    ``range_fft`` + ``_slow_time_last`` + scipy.fft + ``_power_shifted``, in the same order:
    the loops after the range FFT run per float lane on float32 views (re, im
    interleaved), which for a complex minus a complex, times a real, is the same.

    Every array is allocated by the caller (:func:`_range_doppler_buffers`), the float
    views included: numba compiles each ``np.zeros``/``np.empty``/``.view`` signature as
    a function of its own (0.1 to 0.3 s each), which made most of this kernel's cold
    compile time (see ``bench/bench_chain.py``). ``win`` (C, n_range) the windowed rows
    (the columns past N stay zero: padding); ``rfa`` (C, n_range or n_range // 2 + 1)
    complex64 range spectra and ``rf`` its float view; ``tmp`` (C, nb) complex64 and
    ``tf`` its float view; ``mean`` (2 nb) float32; ``ax0``, ``ax1`` the int64 axes 0
    and 1.
    """
    F, C, T, R, N = cube.shape
    D = power.shape[1]
    nb = tmp.shape[1]
    L = 2 * nb
    inv = np.float32(1.0 / C)
    h = D // 2
    for f in range(F):
        pf = power[f]
        for t in range(T):
            for r in range(R):
                for c in range(C):
                    for n in range(N):
                        win[c, n] = cube[f, c, t, r, n] * w_r[n]
                _range_fft_rows(win, rfa, ax1)
                for b in range(L):
                    mean[b] = 0
                if remove_mean:  # (without it the mean stays 0, and x - 0 is x)
                    for c in range(C):
                        row = rf[c]
                        for b in range(L):
                            mean[b] += row[b]
                    for b in range(L):
                        mean[b] *= inv
                for c in range(C):
                    wc = w_d[c]
                    row = rf[c]
                    out = tf[c]
                    for b in range(L):
                        out[b] = (row[b] - mean[b]) * wc
                c2c(tmp, spec[f, t, r], ax0, True, 1.0, 1)  # along chirps
                sf = spec_f[f, t, r]
                for k in range(D):
                    row = sf[k]
                    prow = pf[k + h if k + h < D else k + h - D]
                    for b in range(nb):
                        re = row[2 * b]
                        im = row[2 * b + 1]
                        prow[b] += re * re + im * im


def _range_doppler_buffers(cube, n_range, n_doppler, nb):
    """The outputs and work arrays of :func:`_range_doppler` for samples ``cube`` (F, C,
    T, R, N) complex64 or float32: (power, spec, spec_f, win, rfa, rf, tmp, tf, mean,
    ax0, ax1)."""
    F, C, T, R, N = cube.shape
    real = not np.iscomplexobj(cube)
    B = n_range // 2 if real else n_range
    power = np.zeros((F, n_doppler, B), np.float32)
    spec = np.empty((F, T, R, n_doppler, nb), np.complex64)
    win = np.zeros((C, n_range), cube.dtype)
    rfa = np.empty((C, n_range // 2 + 1 if real else n_range), np.complex64)
    tmp = np.empty((C, nb), np.complex64)
    return (power, spec, spec.view(np.float32), win, rfa, rfa.view(np.float32), tmp, tmp.view(np.float32),
            np.zeros(2 * nb, np.float32), np.zeros(1, np.int64), np.ones(1, np.int64))
