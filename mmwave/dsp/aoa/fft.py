"""Zero-padded FFT over the azimuth row with peak interpolation (TI's demo method)."""

from __future__ import annotations

import numpy as np
from numba import njit
from rocket_fft import c2c  # numba-callable FFT (see mmwave/dsp/_kernels.py)

from ..peaks import parabolic_offset, parabolic_offsets
from .base import AngleEstimator, angles_from_u, register


@njit(cache=True, error_model="numpy")
def _fft_angles(v, nf, az_ptr, az_idx, az_m, el_ptr, el_idx, pos_x, dz, equal_dz, pitch, max_peaks,
                peak_threshold):  # pragma: no cover - compiled
    """Peaks of every cell's summed row spectra, refined, and their elevation.

    v : (n, virtual) complex128 cells (polarity removed); nf the padded FFT length
    az_ptr, az_idx, az_m : the rows of the azimuth spectrum (CSR: row i is
        az_idx[az_ptr[i]:az_ptr[i + 1]] at grid positions az_m[...])
    el_ptr, el_idx : the rows by height for elevation; pos_x the phase positions' x,
        dz the height steps between rows (equal_dz: all equal)
    Returns cell index, azimuth, elevation (degrees) and power relative to the cell's
    strongest peak of every peak kept: what ``FFTEstimator._estimate_arrays_numpy``
    returns. The row spectra are one batched FFT per row over all cells; the rest runs
    per cell without temporaries.
    """
    n, V = v.shape
    kmax = min(max_peaks, nf)
    n_rows = len(el_ptr) - 1
    power = np.zeros((n, nf))
    grid = np.zeros((n, nf), np.complex128)
    sp = np.empty((n, nf), np.complex128)
    ax1 = np.ones(1, np.int64)
    for a in range(len(az_ptr) - 1):
        grid[:] = 0
        for i in range(n):
            for j in range(az_ptr[a], az_ptr[a + 1]):
                grid[i, az_m[j]] = v[i, az_idx[j]]
        c2c(grid, sp, ax1, True, 1.0, 1)
        for i in range(n):
            for k in range(nf):
                x = sp[i, k]
                power[i, k] += x.real * x.real + x.imag * x.imag
    cand = np.empty(nf)
    ys = np.empty(max(n_rows, 1), np.complex128)
    pick = np.empty(kmax, np.int64)
    out_c = np.empty(n * kmax, np.int64)
    out_az = np.empty(n * kmax)
    out_el = np.empty(n * kmax)
    out_rel = np.empty(n * kmax)
    m_out = 0
    for i in range(n):
        spec = power[i]
        for k in range(nf):  # local maxima, cyclic
            left = spec[k - 1] if k > 0 else spec[nf - 1]
            right = spec[k + 1] if k < nf - 1 else spec[0]
            cand[k] = spec[k] if (spec[k] >= left and spec[k] > right) else -np.inf
        for p in range(kmax):  # strongest first (the first of equal values)
            best = -1
            for k in range(nf):
                taken = False
                for q in range(p):
                    if pick[q] == k:
                        taken = True
                if taken:
                    continue
                if best < 0 or cand[k] > cand[best]:
                    best = k
            pick[p] = best
        top = cand[pick[0]]
        for p in range(kmax):
            b = pick[p]
            val = cand[b]
            if p > 0 and not (np.isfinite(val) and val >= peak_threshold * top):
                continue
            f = b + parabolic_offset(np.log(max(spec[b - 1 if b > 0 else nf - 1], 1e-300)),
                                     np.log(max(spec[b], 1e-300)),
                                     np.log(max(spec[b + 1 if b < nf - 1 else 0], 1e-300)))
            if f >= nf / 2:
                f -= nf
            u_x = f / (nf * pitch)
            u_z = 0.0
            if n_rows >= 2:
                for e in range(n_rows):
                    y = 0j
                    for j in range(el_ptr[e], el_ptr[e + 1]):
                        q = el_idx[j]
                        y += v[i, q] * np.exp(-2j * np.pi * pos_x[q] * u_x)
                    ys[e] = y
                if equal_dz:
                    s = 0j
                    for e in range(1, n_rows):
                        s += ys[e] * np.conj(ys[e - 1])
                    u_z = np.angle(s) / (2 * np.pi * dz[0])
                else:
                    num = 0.0
                    wsum = 0.0
                    for e in range(1, n_rows):
                        z = ys[e] * np.conj(ys[e - 1])
                        w = abs(ys[e] * ys[e - 1])
                        num += np.angle(z) / (2 * np.pi * dz[e - 1]) * w
                        wsum += w
                    u_z = num / max(wsum, 1e-30)
            u_z = min(max(u_z, -1.0), 1.0)
            cos_el = np.sqrt(max(1 - u_z ** 2, 1e-12))
            out_c[m_out] = i
            out_az[m_out] = np.degrees(np.arcsin(min(max(u_x / cos_el, -1.0), 1.0)))
            out_el[m_out] = np.degrees(np.arcsin(u_z))
            out_rel[m_out] = val / (top if np.isfinite(top) else 1.0)
            m_out += 1
    return out_c[:m_out], out_az[:m_out], out_el[:m_out], out_rel[:m_out]


@register
class FFTEstimator(AngleEstimator):
    """Azimuth: the azimuth row's elements placed on the board's element-pitch grid
    (holes zero), zero-padded to ``n_fft`` points; the peak, refined by a parabola
    through the log spectrum, gives ``u_x = f / (n_fft d/lambda)`` (TI's ``Wx = 2 k / N``
    at the design frequency, where ``d/lambda = 1/2``; the pitch in operating
    wavelengths otherwise). Elevation: phase between rows (base class). Uses one
    snapshot (the cell); ``snapshots`` are ignored."""

    name = "fft"
    uses_snapshots = False

    def __init__(self, array, *, n_fft: int = 64, all_rows: bool = True, **kw):
        super().__init__(array, **kw)
        # every row (or only the azimuth row) on its own pitch grid; the azimuth
        # spectrum is the sum of the rows' power spectra: all antennas contribute and a
        # row's x offset (a linear phase) does not matter
        rows = self._rows if all_rows else [self._az]
        self._row_idx = [np.asarray(r) for r in rows]
        self._row_m = [array.fft_index(r) for r in rows]
        self.n_fft = int(max(n_fft, max(int(rm.max()) + 1 for rm in self._row_m)))
        k = np.arange(self.n_fft)
        self._grid = np.where(k < self.n_fft // 2, k, k - self.n_fft) / (self.n_fft * array.electrical_pitch)
        # the fast path's tables (_fft_angles): the rows as CSR arrays
        self._az_ptr = np.cumsum([0] + [len(r) for r in self._row_idx]).astype(np.int64)
        self._az_idx = np.concatenate(self._row_idx).astype(np.int64)
        self._az_m = np.concatenate(self._row_m).astype(np.int64)
        self._el_ptr = np.cumsum([0] + [len(r) for r in self._rows]).astype(np.int64)
        self._el_idx = np.concatenate([np.asarray(r) for r in self._rows]).astype(np.int64)
        self._dz = np.diff(self._row_z).astype(float) if len(self._rows) > 1 else np.ones(1)
        self._equal_dz = bool(np.allclose(self._dz, self._dz[0]))
        self._pos_x = np.ascontiguousarray(self._e[:, 0], dtype=float)
        self._pitch = float(array.electrical_pitch)

    def _spectra(self, v):
        """Summed row power spectra of cells ``v`` (n, virtual) -> (n, n_fft)."""
        spec = np.zeros((len(v), self.n_fft))
        for idx, m in zip(self._row_idx, self._row_m):
            row = np.zeros((len(v), self.n_fft), complex)
            row[:, m] = v[:, idx]
            spec += np.abs(np.fft.fft(row, axis=1)) ** 2
        return spec

    def spectra(self, cells) -> tuple[np.ndarray, np.ndarray]:
        """The azimuth power spectra of many cells: ``cells`` (n, virtual), TDM-compensated
        virtual-array vectors (the board's RX polarity still in). Returns ``u_x`` (n_fft,)
        ascending (the direction cosine of each bin) and the summed row power spectra
        (n, n_fft) in that order."""
        spec = self._spectra(self._clean(np.atleast_2d(cells)))
        order = np.argsort(self._grid)
        return self._grid[order], spec[:, order]

    def azimuth_spectrum(self, v, vs):
        spec = self._spectra(v[None])[0]
        # element m has phase 2 pi m (d/lambda) u_x: bin f holds u_x = f / (n_fft d/lambda)
        order = np.argsort(self._grid)
        return self._grid[order], spec[order], False

    def estimate_arrays(self, cells, snapshots=None):
        """Local maxima of each cell's padded spectrum (cyclic in u_x), strongest first, a
        further peak kept if it reaches ``peak_threshold`` of the strongest; parabolic
        refinement in the log spectrum; elevation as :meth:`elevation_u_batch`. One numba
        kernel over the cells (:func:`_fft_angles`, the spectra as sums over precomputed
        steering); :meth:`_estimate_arrays_numpy` is the plain version it reproduces."""
        v = np.ascontiguousarray(self._clean(np.atleast_2d(cells)), dtype=np.complex128)
        return _fft_angles(v, self.n_fft, self._az_ptr, self._az_idx, self._az_m, self._el_ptr,
                           self._el_idx, self._pos_x, self._dz, self._equal_dz, self._pitch, self.max_peaks,
                           self.peak_threshold)

    def _estimate_arrays_numpy(self, cells, snapshots=None):
        """The plain numpy version of :meth:`estimate_arrays` (the reference of its test):
        vectorized over cells, the spectra by ``np.fft``."""
        v = self._clean(np.atleast_2d(cells))
        n, nf = len(v), self.n_fft
        spec = self._spectra(v)
        left, right = np.roll(spec, 1, axis=1), np.roll(spec, -1, axis=1)
        cand = np.where((spec >= left) & (spec > right), spec, -np.inf)
        k = min(self.max_peaks, nf)
        order = np.argsort(-cand, axis=1)[:, :k] if k > 1 else np.argmax(cand, axis=1)[:, None]
        ar = np.arange(n)[:, None]
        val = cand[ar, order]
        top = val[:, :1]
        keep = np.isfinite(val) & (val >= self.peak_threshold * top)
        keep[:, 0] = True
        i = order
        ls = np.log(np.maximum(spec, 1e-300))
        f = i + parabolic_offsets(ls[ar, (i - 1) % nf], ls[ar, i], ls[ar, (i + 1) % nf])
        f = np.where(f >= nf / 2, f - nf, f)
        u_x = f / (nf * self.array.electrical_pitch)  # (n, k)
        cell_of = np.broadcast_to(np.arange(n)[:, None], (n, k))[keep]
        u_sel = u_x[keep]
        u_z = self.elevation_u_batch(v[cell_of], u_sel)
        az, el = angles_from_u(u_sel, u_z)
        rel = (val / np.where(np.isfinite(top), top, 1.0))[keep]
        return cell_of, az, el, rel

    def estimate(self, snapshot, snapshots=None):
        return self.estimate_batch(np.asarray(snapshot)[None])[0]
