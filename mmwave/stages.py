"""The chain's stages: small frozen objects over the pure functions of :mod:`mmwave.dsp`.

A stage is any object with

- ``name``: its key in the chain's timings (``range_fft``, ``cfar``, ...);
- ``needs``, ``gives``: the entries of the chain's data it reads and adds;
- ``__call__(data) -> dict``: the entries it gives, computed from ``data`` (a mapping of
  the entries made so far; the chain starts with ``{"cube": cube}``);
- ``reference()``: the plain stages that compute the same entries (itself for a plain
  stage): a fused stage is one fast path, with its reference beside it.

The entries and their axes (DESIGN.md's order; maps are ``(frame, doppler, range)``):

============================  ==========================================================
``cube``                      ``(frame, chirp, tx, rx, sample)``, the raw samples
``range_fft``                 ``(frame, chirp, tx, rx, range)`` complex64
``doppler_fft_last``          ``(frame, tx, rx, range, doppler)`` complex64, unshifted
``spectra``                   ``(frame, tx, rx, doppler, range)`` complex64, unshifted,
                              range bins below the fused stage's ``n_bins``
``range_doppler``             ``(frame, doppler, range)`` float32, Doppler shifted
``detections``, ``threshold``, ``noise``  ``(frame, doppler, range)`` maps of the CFAR
``cells``                     :class:`Cells`: the detected cells, listed
``points``                    ``list[PointCloud]``, one per frame
============================  ==========================================================

:class:`mmwave.pipeline.Pipeline` builds the default chain from its options and runs
any sequence of stages; :func:`run_stages` runs one without it (the CFAR tuner does).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, NamedTuple, Protocol

import numpy as np
from numba import njit

from .config import RadarConfig
from .dsp.cfar.grouping import (
    ca_plan,
    detect_peaks,
    detect_peaks_reference,
    fov_axes,
    fov_mask,
    peak_grouping,
)
from .dsp.doppler import doppler_bin_signed, doppler_fft_last, range_doppler_power
from .dsp.mimo import disambiguate_velocity, integrate_power_last, slot_offsets_s, tdm_phase
from .dsp.peaks import parabolic_offset, parabolic_offsets
from .dsp.pointcloud import PointCloud
from .dsp.range import apply_rx_phase, range_fft
from .errors import ParameterError

__all__ = ["Stage", "Cells", "RangeFFT", "DopplerFFT", "Integrate", "RangeDoppler", "Detect", "Angles",
           "run_stages", "check_stages", "cfar_training_cells"]


class Stage(Protocol):
    """What the chain asks of a stage (see the module docstring)."""

    @property
    def name(self) -> str: ...

    @property
    def needs(self) -> tuple[str, ...]: ...

    @property
    def gives(self) -> tuple[str, ...]: ...

    def __call__(self, data: Mapping[str, Any]) -> dict[str, Any]: ...

    def reference(self) -> Sequence[Stage]: ...


class Cells(NamedTuple):
    """The detected cells, in ``np.nonzero`` order of ``(frame, doppler, range)``:
    int64 ``frame``, ``doppler`` (shifted bin), ``range`` and float64 ``noise`` (the
    CFAR's noise estimate at the cell), each (n,)."""

    frame: np.ndarray
    doppler: np.ndarray
    range: np.ndarray
    noise: np.ndarray


def cfar_training_cells(n_doppler: int, n_range: int, clutter_removal: bool) -> np.ndarray:
    """``(doppler, range)`` bool: the cells a CFAR may train on. Clutter removal empties
    the zero-Doppler row (shifted index ``n_doppler // 2``): it is no noise and would
    lower its neighbours' noise estimate."""
    valid = np.ones((n_doppler, n_range), bool)
    if clutter_removal:
        valid[n_doppler // 2] = False
    return valid


def check_stages(stages: Sequence[Stage], given: Sequence[str] = ("cube",)) -> None:
    """Raise :class:`~mmwave.errors.ParameterError` unless every stage finds what it
    needs among ``given`` and the entries of the stages before it."""
    have = set(given)
    for i, s in enumerate(stages):
        missing = [n for n in s.needs if n not in have]
        if missing:
            raise ParameterError(f"stage {i} ({s.name}) needs {missing}, which no earlier stage gives "
                                 f"(available: {sorted(have)})")
        have.update(s.gives)


def run_stages(stages: Sequence[Stage], data: Mapping[str, Any], *, timings: dict | None = None) -> dict[str, Any]:
    """Run ``stages`` in order on ``data`` (e.g. ``{"cube": cube}``); every entry made
    is returned with the given ones. With ``timings`` (a dict), each stage's wall time
    in ms is added under its name."""
    out = dict(data)
    check_stages(stages, tuple(out))
    for s in stages:
        t0 = time.perf_counter()
        out.update(s(out))
        if timings is not None:
            timings[s.name] = timings.get(s.name, 0.0) + (time.perf_counter() - t0) * 1e3
    return out


# ---------------------------------------------------------------- the plain front half
@dataclass(frozen=True, eq=False)
class RangeFFT:
    """``cube`` -> ``range_fft``: :func:`~mmwave.dsp.range.range_fft` (real samples keep
    the positive bins), then the channel calibration
    :func:`~mmwave.dsp.range.apply_rx_phase` when ``rx_phase`` is given."""

    window: Any = "hann"
    n_fft: int | None = None
    real_input: bool | None = None
    rx_phase: Any = None  # n_tx * n_rx complex coefficients, or None
    name: str = "range_fft"

    needs = ("cube",)
    gives = ("range_fft",)

    def __call__(self, data):
        rf = range_fft(data["cube"], window=self.window, n_fft=self.n_fft, real_input=self.real_input)
        if self.rx_phase is not None:
            rf = apply_rx_phase(rf, self.rx_phase)
        return {"range_fft": rf}

    def reference(self):
        return (self,)


@dataclass(frozen=True, eq=False)
class DopplerFFT:
    """``range_fft`` -> ``doppler_fft_last``: static clutter removal (the mean over
    chirps), window and Doppler FFT, slow time last
    (:func:`~mmwave.dsp.doppler.doppler_fft_last`)."""

    window: Any = "hann"
    n_fft: int | None = None
    remove_clutter: bool = True
    name: str = "doppler_fft"

    needs = ("range_fft",)
    gives = ("doppler_fft_last",)

    def __call__(self, data):
        return {"doppler_fft_last": doppler_fft_last(data["range_fft"], window=self.window, n_fft=self.n_fft,
                                                     remove_clutter=self.remove_clutter)}

    def reference(self):
        return (self,)


@dataclass(frozen=True, eq=False)
class Integrate:
    """``doppler_fft_last`` -> ``range_doppler``: power summed over the virtual antennas,
    Doppler shifted (:func:`~mmwave.dsp.mimo.integrate_power_last`)."""

    name: str = "integrate"

    needs = ("doppler_fft_last",)
    gives = ("range_doppler",)

    def __call__(self, data):
        return {"range_doppler": integrate_power_last(data["doppler_fft_last"])}

    def reference(self):
        return (self,)


@dataclass(frozen=True, eq=False)
class RangeDoppler:
    """``cube`` -> ``range_doppler`` and ``spectra`` in one fused kernel
    (:func:`~mmwave.dsp.doppler.range_doppler_power`; only range bins ``< n_bins``).
    Its reference is :class:`RangeFFT`, :class:`DopplerFFT`, :class:`Integrate`."""

    range_window: Any = "hann"
    doppler_window: Any = "hann"
    n_range_fft: int | None = None
    n_doppler_fft: int | None = None
    remove_clutter: bool = True
    real_input: bool | None = None
    rx_phase: Any = None  # n_tx * n_rx complex coefficients, or None
    n_bins: int | None = None
    name: str = "range_doppler"

    needs = ("cube",)
    gives = ("range_doppler", "spectra")

    def __call__(self, data):
        power, spectra = range_doppler_power(
            data["cube"], range_window=self.range_window, doppler_window=self.doppler_window,
            n_range_fft=self.n_range_fft, n_doppler_fft=self.n_doppler_fft, remove_clutter=self.remove_clutter,
            real_input=self.real_input, rx_phase=self.rx_phase, n_bins=self.n_bins)
        return {"range_doppler": power, "spectra": spectra}

    def reference(self):
        return (RangeFFT(self.range_window, self.n_range_fft, self.real_input, self.rx_phase),
                DopplerFFT(self.doppler_window, self.n_doppler_fft, self.remove_clutter), Integrate())


# ---------------------------------------------------------------- detection
@dataclass(frozen=True, eq=False)
class Detect:
    """``range_doppler`` -> ``cells``: the CFAR decision, the field of view and (with
    ``grouping``) :func:`~mmwave.dsp.cfar.grouping.peak_grouping`'s local maxima.

    ``fast``: a 2-D CA detector decides in one pass that computes thresholds only at
    candidate cells (:func:`~mmwave.dsp.cfar.grouping.detect_peaks`, its plan made on
    first use); other detectors through
    :func:`~mmwave.dsp.cfar.grouping.detect_peaks_reference`. Plain (``fast=False``,
    the reference): the detector's full maps, also given as ``detections``,
    ``threshold`` and ``noise``.

    ``valid``: the training cells (:func:`cfar_training_cells`); ``range_axis``,
    ``velocity_axis``: the map's axes (m, m/s; velocity shifted); ``range_fov_m``,
    ``velocity_fov_mps``: (min, max) or None.
    """

    detector: Any
    valid: np.ndarray
    range_axis: np.ndarray
    velocity_axis: np.ndarray
    range_fov_m: tuple | None = None
    velocity_fov_mps: tuple | None = None
    grouping: bool = True
    n_bins: int | None = None
    fast: bool = True
    name: str = "cfar"

    needs = ("range_doppler",)

    @property
    def gives(self):
        return ("cells",) if self.fast else ("cells", "detections", "threshold", "noise")

    @cached_property
    def _ok(self):
        """The field of view per axis: (doppler,), (range,) bool."""
        return fov_axes(self.range_axis, self.velocity_axis, range_m=self.range_fov_m,
                        velocity_mps=self.velocity_fov_mps)

    @cached_property
    def fused(self) -> bool:
        """Whether the fast path has the one-pass CA kernel for this detector."""
        return getattr(self.detector, "name", None) == "ca" and self.detector.mode == "2d"

    @cached_property
    def plan(self):
        """The one-pass CA-CFAR's plan (it solves the threshold factors: made once)."""
        ok_d, ok_r = self._ok
        return ca_plan(self.detector, self.valid, self.valid.shape, ok_d, ok_r)

    def __call__(self, data):
        power = data["range_doppler"]
        if self.fast:
            if self.fused:
                return {"cells": Cells(*detect_peaks(power, self.plan, grouping=self.grouping, n_bins=self.n_bins))}
            ok_d, ok_r = self._ok
            return {"cells": Cells(*detect_peaks_reference(power, self.detector, self.valid,
                                                           ok_d[:, None] & ok_r[None, :], grouping=self.grouping))}
        res = self.detector(power, self.valid)
        det = res.detections
        if self.range_fov_m is not None or self.velocity_fov_mps is not None:
            det = det & fov_mask(det.shape[-2:], self.range_axis, self.velocity_axis,
                                 range_m=self.range_fov_m, velocity_mps=self.velocity_fov_mps)
        if self.grouping:
            det = peak_grouping(power, det, cyclic_doppler=self.detector.cyclic_doppler)
        f, k, r = np.nonzero(det)
        return {"cells": Cells(f, k, r, res.noise[f, k, r]), "detections": det, "threshold": res.threshold,
                "noise": res.noise}

    def reference(self):
        return (replace(self, fast=False),)


# ---------------------------------------------------------------- angles and points
@dataclass(frozen=True, eq=False)
class Angles:
    """``cells`` -> ``points``: each detected cell's range and velocity refined by a
    parabola through the log power (:func:`~mmwave.dsp.peaks.parabolic_offset`, when
    ``interpolate``), its SNR, TDM Doppler compensation at the refined bin
    (:func:`~mmwave.dsp.mimo.tdm_phase`; with ``extended_velocity`` the Doppler wrap
    chosen by :func:`~mmwave.dsp.mimo.disambiguate_velocity`), the angle ``estimator``
    on its virtual-array vector, the angular field of view ``aoa_fov_deg`` (min az, max
    az, min el, max el) and one :class:`~mmwave.dsp.pointcloud.PointCloud` per frame.

    ``fast``: from the fused stage's ``spectra``, in two numba kernels
    (:func:`_detected_cells`, :func:`_point_columns`) around the estimator's own fast
    path. Plain: from ``doppler_fft_last`` in numpy; estimators of a covariance
    (``uses_snapshots``) also read the cell's range-bin chirps from ``range_fft``.
    """

    config: RadarConfig
    estimator: Any
    range_axis: np.ndarray
    velocity_axis: np.ndarray
    n_range_fft: int
    n_doppler_fft: int
    interpolate: bool = True
    tdm_compensation: bool = True
    extended_velocity: bool = False
    ambiguity_ratio: float = 0.8
    clutter_removal: bool = True
    aoa_fov_deg: tuple | None = None
    fast: bool = True
    name: str = "angle"
    _tables: dict = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self):
        c = self.config
        t = self._tables
        t["step_r"] = float(c.range_resolution_m * c.n_samples / self.n_range_fft)
        t["step_v"] = float(self.velocity_axis[1] - self.velocity_axis[0])
        t["slot_ratio"] = np.ascontiguousarray(slot_offsets_s(c) / c.loop_time_s, dtype=float)
        t["signed"] = doppler_bin_signed(self.n_doppler_fft).astype(np.int64)
        t["range_axis"] = np.ascontiguousarray(self.range_axis, dtype=float)
        t["velocity_axis"] = np.ascontiguousarray(self.velocity_axis, dtype=float)
        t["array"] = c.virtual_array

    @property
    def needs(self):
        if self.fast:
            return ("range_doppler", "cells", "spectra")
        snaps = ("range_fft",) if getattr(self.estimator, "uses_snapshots", False) else ()
        return ("range_doppler", "cells", "doppler_fft_last") + snaps

    gives = ("points",)

    def reference(self):
        return (replace(self, fast=False),)

    def __call__(self, data):
        power, cells = data["range_doppler"], data["cells"]
        if self.fast:
            return {"points": self._points_fast(power, data["spectra"], cells)}
        return {"points": self._points(data.get("range_fft"), data["doppler_fft_last"], power, cells)}

    @property
    def _ext(self) -> bool:
        return self.tdm_compensation and self.extended_velocity

    def refine(self, power, f, k, r):
        """Sub-bin range (m) and velocity (m/s) of cells ``(f, k, r)`` of the map
        ``power`` and the Doppler bin offset (the plain version of the fast kernel's)."""
        D, R = power.shape[-2:]
        dr = np.zeros(len(r))
        dk = np.zeros(len(k))
        if self.interpolate and len(r):
            def lp(*idx):
                return np.log(np.maximum(power[idx].astype(np.float64), 1e-30))

            c = lp(f, k, r)
            ok = (r > 0) & (r < R - 1)  # the range axis does not wrap
            a = np.where(ok, lp(f, k, np.clip(r - 1, 0, R - 1)), c)
            b = np.where(ok, lp(f, k, np.clip(r + 1, 0, R - 1)), c)
            dr = parabolic_offsets(a, c, b)
            dk = parabolic_offsets(lp(f, (k - 1) % D, r), c, lp(f, (k + 1) % D, r))  # Doppler wraps
        t = self._tables
        return self.range_axis[r] + dr * t["step_r"], self.velocity_axis[k] + dk * t["step_v"], dk

    def _points(self, rf, dl, power, cells: Cells) -> list[PointCloud]:
        F = power.shape[0]
        f_idx, k_idx, r_idx, noise = cells
        if len(f_idx) == 0:
            return [PointCloud.empty() for _ in range(F)]
        cfg, n_fft = self.config, self.n_doppler_fft
        rng_m, vel, dk = self.refine(power, f_idx, k_idx, r_idx)
        with np.errstate(divide="ignore", invalid="ignore"):
            snr = 10 * np.log10(power[f_idx, k_idx, r_idx] / noise)
        # TDM compensation at the refined Doppler (a bin centre leaves up to half a bin
        # of phase error on the last slot, ~0.5 degree of elevation on an xWR18xx)
        k_raw = (k_idx - n_fft // 2) % n_fft  # unshifted bin
        v_cells = dl[f_idx, :, :, r_idx, k_raw]  # (n, tx, rx)
        kk = doppler_bin_signed(n_fft)[k_idx] + dk
        ambiguous = np.zeros(len(k_idx), bool)
        if self._ext:
            wrap, ratio, v_cells = disambiguate_velocity(v_cells, kk, cfg, self._tables["array"], n_fft=n_fft)
            vel = vel + wrap * n_fft * self._tables["step_v"]
            ambiguous = ratio >= self.ambiguity_ratio
            comp = np.exp(-1j * tdm_phase(cfg, kk + wrap * n_fft, n_fft))
        elif self.tdm_compensation:
            comp = np.exp(-1j * tdm_phase(cfg, kk, n_fft))
            v_cells = v_cells * comp[:, :, None]
        else:
            comp = np.ones((len(k_idx), cfg.n_tx), complex)
        V = cfg.n_tx * cfg.n_rx
        v_cells = v_cells.reshape(len(f_idx), V)
        snaps = None
        if getattr(self.estimator, "uses_snapshots", False):
            snaps = []
            for i in range(len(f_idx)):  # the chirps of the cell's range bin, as the map saw them
                c = rf[f_idx[i], :, :, :, r_idx[i]]
                if self.clutter_removal:
                    c = c - c.mean(axis=0, keepdims=True)
                snaps.append((c * comp[i][None, :, None]).reshape(-1, V))
        cell, az, el, rel = self.estimator.estimate_arrays(v_cells, snaps)
        arr = {"range_m": rng_m[cell], "velocity": vel[cell], "az": az, "el": el,
               "snr": snr[cell] + 10 * np.log10(np.maximum(rel, 1e-12)),
               "rb": r_idx[cell], "db": k_idx[cell], "f": f_idx[cell], "amb": ambiguous[cell]}
        keep = np.ones(len(cell), bool)
        if self.aoa_fov_deg is not None and len(keep):
            a0, a1, e0, e1 = self.aoa_fov_deg
            keep = (az >= a0) & (az <= a1) & (el >= e0) & (el <= e1)
        clouds = []
        for f in range(F):
            m = keep & (arr["f"] == f)
            clouds.append(PointCloud.from_polar(arr["range_m"][m], arr["velocity"][m], arr["az"][m],
                                                arr["el"][m], arr["snr"][m], arr["rb"][m], arr["db"][m],
                                                arr["amb"][m]))
        return clouds

    def _points_fast(self, power, spectra, cells: Cells) -> list[PointCloud]:
        """:meth:`_points` from the fused stage's outputs: the detected cells' refinement,
        SNR, TDM compensation and virtual-array vectors in one kernel
        (:func:`_detected_cells`), the estimator's own fast path, then the points of every
        frame in one more (:func:`_point_columns`)."""
        F = power.shape[0]
        f_idx, k_idx, r_idx, noise = cells
        n = len(f_idx)
        if n == 0:
            return [PointCloud.empty() for _ in range(F)]
        t, cfg = self._tables, self.config
        rng_m, vel, kk, snr, v_cells = _detected_cells(
            power, spectra, f_idx, k_idx, r_idx, noise, t["range_axis"], t["velocity_axis"], t["step_r"],
            t["step_v"], t["signed"], t["slot_ratio"], self.n_doppler_fft, self.interpolate,
            self.tdm_compensation and not self._ext)
        ambiguous = np.zeros(n, bool)
        if self._ext:
            wrap, ratio, c3 = disambiguate_velocity(v_cells.reshape(n, cfg.n_tx, -1), kk, cfg, self._tables["array"],
                                                    n_fft=self.n_doppler_fft)
            vel = vel + wrap * self.n_doppler_fft * t["step_v"]
            ambiguous = ratio >= self.ambiguity_ratio
            v_cells = c3.reshape(n, -1)
        cell, az, el, rel = self.estimator.estimate_arrays(v_cells)
        fov = self.aoa_fov_deg
        fcols, icols, amb, bounds = _point_columns(
            cell, az, el, rel, rng_m, vel, snr, r_idx, k_idx, f_idx, ambiguous, fov is not None,
            np.zeros(4) if fov is None else np.asarray(fov, dtype=float), F)
        return [PointCloud(*fcols[:, a:b], *icols[:, a:b], amb[a:b])  # type: ignore[call-arg]  # 8 + 2 + 1 columns
                for a, b in zip(bounds[:-1], bounds[1:])]


@njit(cache=True)
def _point_columns(cell, az, el, rel, rng_m, vel, snr, r_idx, k_idx, f_idx, ambiguous, use_fov, fov,
                   n_frames):  # pragma: no cover - compiled
    """The points' columns from the estimator's peaks (cell index, azimuth, elevation,
    relative power): those inside the angular field of view ``fov`` (min az, max az,
    min el, max el) when ``use_fov``, as :class:`PointCloud` rows: float32 (8, n) x, y, z
    (``spherical_to_cartesian``), velocity, SNR (the cell's plus the peak's relative
    power in dB), range, azimuth, elevation; int32 (2, n) range and Doppler bins; bool
    (n,) velocity ambiguity; and each frame's slice ``bounds[f]:bounds[f + 1]`` (the
    detections come in frame order)."""
    n = len(cell)
    keep = np.ones(n, np.bool_)
    m = 0
    for i in range(n):
        if use_fov:
            keep[i] = fov[0] <= az[i] <= fov[1] and fov[2] <= el[i] <= fov[3]
        m += keep[i]
    fc = np.empty((8, m), np.float32)
    ic = np.empty((2, m), np.int32)
    amb = np.empty(m, np.bool_)
    bounds = np.zeros(n_frames + 1, np.int64)
    j = 0
    deg = np.pi / 180.0  # np.deg2rad
    for i in range(n):
        if not keep[i]:
            continue
        c = cell[i]
        rg = rng_m[c]
        a = az[i] * deg
        e = el[i] * deg
        fc[0, j] = rg * np.cos(e) * np.sin(a)
        fc[1, j] = rg * np.cos(e) * np.cos(a)
        fc[2, j] = rg * np.sin(e)
        fc[3, j] = vel[c]
        fc[4, j] = snr[c] + 10 * np.log10(max(rel[i], 1e-12))
        fc[5, j] = rg
        fc[6, j] = az[i]
        fc[7, j] = el[i]
        ic[0, j] = r_idx[c]
        ic[1, j] = k_idx[c]
        amb[j] = ambiguous[c]
        bounds[f_idx[c] + 1] += 1
        j += 1
    for f in range(n_frames):
        bounds[f + 1] += bounds[f]
    return fc, ic, amb, bounds


@njit(cache=True, error_model="numpy")
def _detected_cells(power, spectra, f, k, r, noise, range_axis, velocity_axis, step_r, step_v, signed, slot_ratio,
                    n_fft, interpolate, compensate):  # pragma: no cover - compiled
    """Per detection (frame f, shifted Doppler bin k, range bin r, CFAR noise): the range
    and velocity refined by a parabola through the log power (as :meth:`Angles.refine`),
    the signed refined Doppler bin, the SNR in dB, and the cell's virtual-array vector
    (n, tx * rx) from ``spectra`` (frame, tx, rx, doppler unshifted, range),
    TDM-compensated at the refined bin when ``compensate`` (``exp(-j tdm_phase)``)."""
    n = len(f)
    D, B = power.shape[1], power.shape[2]
    T, Rx = spectra.shape[1], spectra.shape[2]
    h = n_fft // 2
    rng = np.empty(n)
    vel = np.empty(n)
    kk = np.empty(n)
    snr = np.empty(n)
    cells = np.empty((n, T * Rx), np.complex128)
    for i in range(n):
        fi, ki, ri = f[i], k[i], r[i]
        pc = power[fi, ki, ri]
        dr = 0.0
        dk = 0.0
        if interpolate:
            c = math.log(max(float(pc), 1e-30))
            if 0 < ri < B - 1:
                dr = parabolic_offset(math.log(max(float(power[fi, ki, ri - 1]), 1e-30)), c,
                                      math.log(max(float(power[fi, ki, ri + 1]), 1e-30)))
            dk = parabolic_offset(math.log(max(float(power[fi, (ki - 1) % D, ri]), 1e-30)), c,
                                  math.log(max(float(power[fi, (ki + 1) % D, ri]), 1e-30)))
        rng[i] = range_axis[ri] + dr * step_r
        vel[i] = velocity_axis[ki] + dk * step_v
        kk[i] = signed[ki] + dk
        snr[i] = 10 * np.log10(pc / noise[i])
        kr = (ki - h) % n_fft
        for t in range(T):
            comp = 1.0 + 0j
            if compensate:
                ph = 2 * np.pi * (kk[i] / n_fft) * slot_ratio[t]
                comp = complex(np.cos(ph), -np.sin(ph))
            for x in range(Rx):
                val = spectra[fi, t, x, kr, ri]
                cells[i, t * Rx + x] = val * comp if compensate else val
    return rng, vel, kk, snr, cells
