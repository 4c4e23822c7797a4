"""Numba kernels of the IF simulator (private; see :func:`mmwave.sim.simulate_if`)."""

from __future__ import annotations

import math

from numba import njit, prange

_C = 299_792_458.0
_TWO_PI = 2.0 * math.pi


@njit(cache=True, parallel=True)
def _accumulate_if(out, pos, vel, amp, steer, phase0, slot_f0, slot_slope, slot_adc_start,
                   fs, tau_frame, migrate):  # pragma: no cover - compiled
    """Add every scatterer's dechirped IF to ``out``.

    out        (F, C, T, R, N) complex128, accumulated in place
    pos, vel   (F, C, T, K, 3) float64, scatterer state at each ramp start
    amp        (F, C, T, K) float64, amplitude (ADC counts) at each ramp start
    steer      (F, C, T, R, K) complex128, array response incl. TX set and RX polarity
    phase0     (K,) float64, reflection phase
    slot_*     (T,) float64, start frequency (Hz), slope (Hz/s), ADC start (s) per slot
    tau_frame  (F, K) float64, round-trip delay at the frame start (no-migration mode)

    Sample n of a chirp is taken ``t_n = adcStart + n / fs`` after the ramp starts; the
    scatterer is then at ``p + v t_n`` with delay ``tau = 2 |p + v t_n| / c`` and the
    dechirped phase is ``2 pi (f0 tau + S tau_b t_n - S tau_b^2 / 2)``, with
    ``tau_b = tau`` (range migration) or the frame-start delay. That phase is evaluated
    exactly at three samples and followed by a phasor recurrence in between (parity
    with the sample-by-sample formula to ~1e-8 relative, tested).
    """
    F, C, T, R, N = out.shape
    K = pos.shape[3]
    M = N - 1
    m = M // 2
    for fc in prange(F * C):
        f = fc // C
        c = fc % C
        for t in range(T):
            f0 = slot_f0[t]
            s = slot_slope[t]
            t0 = slot_adc_start[t]
            for k in range(K):
                a = amp[f, c, t, k]
                if a == 0.0:
                    continue
                px, py, pz = pos[f, c, t, k, 0], pos[f, c, t, k, 1], pos[f, c, t, k, 2]
                vx, vy, vz = vel[f, c, t, k, 0], vel[f, c, t, k, 1], vel[f, c, t, k, 2]
                tbf = tau_frame[f, k]
                if N < 3:
                    for n in range(N):
                        ph = _phase(n, t0, fs, px, py, pz, vx, vy, vz, f0, s, tbf, migrate) + phase0[k]
                        e = a * complex(math.cos(ph), math.sin(ph))
                        for r in range(R):
                            out[f, c, t, r, n] += e * steer[f, c, t, r, k]
                    continue
                # The phase is quadratic in n to within ~1e-9 rad over a chirp (the range
                # is linear in time to within picometres), so fit phi0 + B n + C n^2
                # through n = 0, M/2, M and rotate a phasor instead of a sin/cos a sample.
                p0 = _phase(0, t0, fs, px, py, pz, vx, vy, vz, f0, s, tbf, migrate)
                pm = _phase(m, t0, fs, px, py, pz, vx, vy, vz, f0, s, tbf, migrate)
                pM = _phase(M, t0, fs, px, py, pz, vx, vy, vz, f0, s, tbf, migrate)
                cq = ((pM - p0) / M - (pm - p0) / m) / (M - m)
                bq = (pm - p0) / m - cq * m
                ph = p0 + phase0[k]
                cur = a * complex(math.cos(ph), math.sin(ph))
                w = complex(math.cos(bq + cq), math.sin(bq + cq))
                z = complex(math.cos(2.0 * cq), math.sin(2.0 * cq))
                for n in range(N):
                    for r in range(R):
                        out[f, c, t, r, n] += cur * steer[f, c, t, r, k]
                    cur *= w
                    w *= z


@njit(cache=True, inline="always")
def _phase(n, t0, fs, px, py, pz, vx, vy, vz, f0, s, tbf, migrate):  # pragma: no cover - compiled
    """Dechirped phase (rad) of sample ``n`` (see :func:`_accumulate_if`)."""
    tn = t0 + n / fs
    x = px + vx * tn
    y = py + vy * tn
    z = pz + vz * tn
    tau = 2.0 * math.sqrt(x * x + y * y + z * z) / _C
    tb = tau if migrate else tbf
    return _TWO_PI * (f0 * tau + s * tb * tn - 0.5 * s * tb * tb)
