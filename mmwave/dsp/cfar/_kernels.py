"""Numba kernels of the CFAR detectors (private; see mmwave.dsp.cfar)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _halves_2d(power, valid, g_d, g_r, t_d, t_r, cyclic):  # pragma: no cover - compiled
    """Training-cell sums and counts on the two range sides of every cell.

    power : (M, D, R) float64 maps (doppler, range)
    valid : (D, R) bool, cells that may serve as training cells
    Returns lo_sum, hi_sum, mid_sum (M, D, R) and lo_n, hi_n, mid_n (D, R) where
    "lo"/"hi" are the training cells at lower/higher range and "mid" the cells in the
    cell's own range column (outside the guard in Doppler). The window is
    (2 (g_d + t_d) + 1) x (2 (g_r + t_r) + 1) minus the (2 g_d + 1) x (2 g_r + 1) guard
    block; Doppler wraps (cyclic), range is truncated at the edges. Box sums come from a
    summed-area table of the map padded in Doppler, O(1) per cell.
    """
    M, D, R = power.shape
    wd = g_d + t_d
    wr = g_r + t_r
    P = D + 2 * wd  # padded Doppler length
    sat = np.zeros((P + 1, R + 1))
    ones = np.zeros((P + 1, R + 1))
    # counts: a padded map of ones (zeros outside the map when not cyclic)
    for i in range(P):
        j = i - wd
        inside = cyclic or (0 <= j < D)
        jj = j % D
        for r in range(R):
            ok = inside and valid[jj, r]
            ones[i + 1, r + 1] = ones[i, r + 1] + ones[i + 1, r] - ones[i, r] + (1.0 if ok else 0.0)
    lo = np.empty((M, D, R))
    hi = np.empty((M, D, R))
    mid = np.empty((M, D, R))
    lo_n = np.empty((D, R), np.int64)
    hi_n = np.empty((D, R), np.int64)
    mid_n = np.empty((D, R), np.int64)

    def box(t, i0, i1, r0, r1):  # sum over padded rows i0..i1-1, range r0..r1-1
        return t[i1, r1] - t[i0, r1] - t[i1, r0] + t[i0, r0]

    for d in range(D):
        i_c = d + wd  # padded row of the cell
        for r in range(R):
            a0 = max(r - wr, 0)
            a1 = max(r - g_r, 0)
            b0 = min(r + g_r + 1, R)
            b1 = min(r + wr + 1, R)
            n_lo = box(ones, i_c - wd, i_c + wd + 1, a0, r) - box(ones, i_c - g_d, i_c + g_d + 1, a1, r)
            n_hi = box(ones, i_c - wd, i_c + wd + 1, r + 1, b1) - box(ones, i_c - g_d, i_c + g_d + 1, r + 1, b0)
            n_mid = box(ones, i_c - wd, i_c + wd + 1, r, r + 1) - box(ones, i_c - g_d, i_c + g_d + 1, r, r + 1)
            lo_n[d, r] = int(round(n_lo))
            hi_n[d, r] = int(round(n_hi))
            mid_n[d, r] = int(round(n_mid))
    for m in range(M):
        for i in range(P):
            j = i - wd
            if cyclic:
                j %= D
            for r in range(R):
                v = power[m, j, r] if (0 <= j < D and valid[j, r]) else 0.0
                sat[i + 1, r + 1] = sat[i, r + 1] + sat[i + 1, r] - sat[i, r] + v
        for d in range(D):
            i_c = d + wd
            for r in range(R):
                a0 = max(r - wr, 0)
                a1 = max(r - g_r, 0)
                b0 = min(r + g_r + 1, R)
                b1 = min(r + wr + 1, R)
                lo[m, d, r] = box(sat, i_c - wd, i_c + wd + 1, a0, r) - box(sat, i_c - g_d, i_c + g_d + 1, a1, r)
                hi[m, d, r] = box(sat, i_c - wd, i_c + wd + 1, r + 1, b1) - box(sat, i_c - g_d, i_c + g_d + 1, r + 1, b0)
                mid[m, d, r] = box(sat, i_c - wd, i_c + wd + 1, r, r + 1) - box(sat, i_c - g_d, i_c + g_d + 1, r, r + 1)
    return lo, hi, mid, lo_n, hi_n, mid_n


@njit(cache=True)
def _halves_1d(power, valid, g, t, cyclic):  # pragma: no cover - compiled
    """1-D along the last axis of (M, L): sums and counts before / after each cell.

    valid : (M, L) bool, the cells that may serve as training cells (per line)."""
    M, L = power.shape
    lo = np.zeros((M, L))
    hi = np.zeros((M, L))
    lo_n = np.zeros((M, L), np.int64)
    hi_n = np.zeros((M, L), np.int64)
    for m in range(M):
        for i in range(L):
            a = 0.0
            b = 0.0
            for o in range(g + 1, g + t + 1):
                j = i - o
                if cyclic:
                    j %= L
                if 0 <= j < L and valid[m, j]:
                    a += power[m, j]
                    lo_n[m, i] += 1
                j = i + o
                if cyclic:
                    j %= L
                if 0 <= j < L and valid[m, j]:
                    b += power[m, j]
                    hi_n[m, i] += 1
            lo[m, i] = a
            hi[m, i] = b
    return lo, hi, lo_n, hi_n


@njit(cache=True)
def _kth_smallest(a, n, k):  # pragma: no cover - compiled
    """The k-th smallest (1-based) of a[:n], by in-place quickselect (Hoare), O(n)."""
    lo, hi = 0, n - 1
    k -= 1
    while lo < hi:
        pivot = a[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return a[k]
    return a[k]


@njit(cache=True)
def _select_near(a, n, k, guess, mid):  # pragma: no cover - compiled
    """The k-th smallest (1-based) of a[:n], exactly, faster when ``guess`` is close to it.

    One pass counts the values below ``guess * (1 - 0.05)`` and copies those within
    +-5 % of ``guess`` into ``mid``; when the k-th smallest falls among them only they are
    searched (neighbouring cells share most training cells, so the previous cell's
    value is a good guess). Otherwise (or without a positive finite guess) quickselect
    on all of a[:n]. ``a`` is left untouched on the fast path.
    """
    if not (guess > 0.0 and guess < np.inf):
        return _kth_smallest(a, n, k)
    lo = guess * 0.95
    hi = guess * 1.05
    below = 0
    m = 0
    for i in range(n):  # branch-free: the comparisons are unpredictable
        v = a[i]
        below += v < lo
        mid[m] = v
        m += (v >= lo) & (v <= hi)
    if below < k <= below + m:
        return _kth_smallest(mid, m, k - below)
    return _kth_smallest(a, n, k)


@njit(cache=True, inline="always")
def _band_add(v, lo, hi, mid, nm):  # pragma: no cover - compiled
    """A value joins the window: 1 if below the band (else 0), and the new band count."""
    if v < lo:
        return 1, nm
    if v <= hi:
        mid[nm] = v
        return 0, nm + 1
    return 0, nm


@njit(cache=True, inline="always")
def _band_remove(v, lo, hi, mid, nm):  # pragma: no cover - compiled
    """A value leaves the window: 1 if it was below the band, the new band count, and
    whether it was found (a value in the band must be)."""
    if v < lo:
        return 1, nm, True
    if v <= hi:
        for i in range(nm):
            if mid[i] == v:
                mid[i] = mid[nm - 1]
                return 0, nm - 1, True
        return 0, nm, False
    return 0, nm, True


@njit(cache=True)
def _order_stat_2d(power, valid, g_d, g_r, t_d, t_r, cyclic, frac):  # pragma: no cover - compiled
    """k-th smallest training cell of every cell (k = round(frac * n), at least 1).

    Returns the order statistic (M, D, R) and (n, k) per cell (D, R).

    Along a Doppler row the window slides one range cell at a time. The kernel keeps the
    number of training cells below a band of +-5 % around a recent value and the values
    inside the band; moving on visits only the cells that enter or leave the window
    (two columns, and two more in the guard rows), and while the k-th smallest falls in
    the band it is selected there, exactly. Otherwise, and at the range edges, the
    window is gathered afresh and the band set around its k-th smallest.
    """
    M, D, R = power.shape
    wd = g_d + t_d
    wr = g_r + t_r
    size = (2 * wd + 1) * (2 * wr + 1)
    out = np.zeros((M, D, R))
    nmap = np.zeros((D, R), np.int64)
    kmap = np.zeros((D, R), np.int64)
    buf = np.empty(size)
    mid = np.empty(size)
    tmp = np.empty(size)
    rows = np.empty(2 * wd + 1, np.int64)
    rok = np.empty(2 * wd + 1, np.bool_)
    for m in range(M):
        for d in range(D):
            for t in range(2 * wd + 1):
                j = d + t - wd
                rok[t] = cyclic or (0 <= j < D)
                rows[t] = j % D
            ok = False  # the band state describes the window of cell r - 1
            n = 0
            below = 0
            nm = 0
            lo = 0.0
            hi = 0.0
            for r in range(R):
                val = 0.0
                if ok and t_r > 0 and r - 1 - wr >= 0 and r + wr < R:
                    cl = r - 1 - wr  # leaves (all rows)
                    ce = r + wr      # enters (all rows)
                    c1 = r - 1 - g_r  # leaves the guard: enters in the guard rows
                    c2 = r + g_r      # enters the guard: leaves in the guard rows
                    for t in range(2 * wd + 1):
                        if not rok[t]:
                            continue
                        j = rows[t]
                        if valid[j, cl]:
                            b, nm, found = _band_remove(power[m, j, cl], lo, hi, mid, nm)
                            below -= b
                            n -= 1
                            ok = ok and found
                        if valid[j, ce]:
                            b, nm = _band_add(power[m, j, ce], lo, hi, mid, nm)
                            below += b
                            n += 1
                        if abs(t - wd) <= g_d:
                            if valid[j, c1]:
                                b, nm = _band_add(power[m, j, c1], lo, hi, mid, nm)
                                below += b
                                n += 1
                            if valid[j, c2]:
                                b, nm, found = _band_remove(power[m, j, c2], lo, hi, mid, nm)
                                below -= b
                                n -= 1
                                ok = ok and found
                    kk = max(1, min(n, int(np.round(frac * n))))
                    ok = ok and n > 0 and below < kk <= below + nm
                    if ok:
                        for i in range(nm):
                            tmp[i] = mid[i]
                        val = _kth_smallest(tmp, nm, kk - below)
                else:
                    ok = False
                if not ok:  # gather the window afresh
                    n = 0
                    for t in range(2 * wd + 1):
                        if not rok[t]:
                            continue
                        j = rows[t]
                        guard_row = abs(t - wd) <= g_d
                        for c in range(max(r - wr, 0), min(r + wr + 1, R)):
                            if guard_row and r - g_r <= c <= r + g_r:
                                continue
                            if valid[j, c]:
                                buf[n] = power[m, j, c]
                                n += 1
                    kk = max(1, min(n, int(np.round(frac * n))))
                    if n == 0:
                        val = np.inf
                    else:
                        val = _kth_smallest(buf, n, kk)
                        lo = val * 0.95
                        hi = val * 1.05
                        below = 0
                        nm = 0
                        for i in range(n):
                            v = buf[i]
                            below += v < lo
                            mid[nm] = v
                            nm += (v >= lo) & (v <= hi)
                        ok = val > 0.0 and val < np.inf
                nmap[d, r] = n  # the mask is the same for every map
                kmap[d, r] = kk
                out[m, d, r] = val
    return out, nmap, kmap


@njit(cache=True)
def _order_stat_1d(power, valid, g, t, cyclic, frac):  # pragma: no cover - compiled
    M, L = power.shape
    out = np.zeros((M, L))
    nmap = np.zeros((M, L), np.int64)
    kmap = np.zeros((M, L), np.int64)
    buf = np.empty(2 * t)
    mid = np.empty(2 * t)
    prev = 0.0
    for m in range(M):
        for i in range(L):
            n = 0
            for o in range(g + 1, g + t + 1):
                for sgn in (-1, 1):
                    j = i + sgn * o
                    if cyclic:
                        j %= L
                    elif j < 0 or j >= L:
                        continue
                    if not valid[m, j]:
                        continue
                    buf[n] = power[m, j]
                    n += 1
            nmap[m, i] = n
            kmap[m, i] = max(1, min(n, int(np.round(frac * n))))
            if n == 0:
                out[m, i] = np.inf
            else:
                prev = _select_near(buf, n, kmap[m, i], prev, mid)
                out[m, i] = prev
    return out, nmap, kmap


# ------------------------------------------------------------ calibration
@njit(cache=True)
def _gamma_q_sums(N, alpha, z, w):  # pragma: no cover - compiled
    """Per row i: ``S_i = sum_j w[i, j] Q(N, alpha_i z[i, j])`` and
    ``dS_i = sum_j w[i, j] x f_N(x)`` at ``x = alpha_i z[i, j]``, for integer N.

    ``Q(N, x) = exp(-x) sum_{m<N} x^m / m!`` (the Poisson form of the regularized upper
    incomplete gamma) and ``x f_N(x) = x^N exp(-x) / (N - 1)!`` = N times the next
    term; the terms are Poisson probabilities, built by recursion (in logs past
    x = 700, where exp(-x) would underflow).
    """
    K, J = z.shape
    S = np.zeros(K)
    dS = np.zeros(K)
    lg = np.zeros(N + 1)
    for m in range(1, N + 1):
        lg[m] = lg[m - 1] + np.log(m)
    for i in range(K):
        a = alpha[i]
        s = 0.0
        d = 0.0
        for j in range(J):
            x = a * z[i, j]
            if x <= 700.0:
                t = np.exp(-x)
                q = 0.0
                for m in range(N):
                    q += t
                    t *= x / (m + 1)
                # t is now x^N e^-x / N!
            else:
                lx = np.log(x)
                top = -x + N * lx - lg[N]
                t = np.exp(top)
                q = 0.0
                for m in range(N):
                    q += np.exp(-x + m * lx - lg[m])
            s += w[i, j] * q
            d += w[i, j] * N * t
        S[i] = s
        dS[i] = d
    return S, dS


@njit(cache=True)
def _strip_order_stats(z, lb_idx, lb_val, la_idx, la_val, cells, ncell, ks, out, col):  # pragma: no cover
    """Order statistics of training windows drawn from a separable covariance.

    z : (m, S, N, B) complex64, white CN(0, 1) numbers: m samples of N channels over a
        strip of S Doppler rows and B range columns
    lb_idx, lb_val : (B, nb) the nonzero columns and values of every row of the range
        factor Lb (``Lb Lb^H`` = the range correlation of the columns), index -1 pads
    la_idx, la_val : (S, na) the same for the Doppler factor of the strip's rows
    cells : (n_keys, S * B) int64, the training cells of each key (flat strip index
        ``row * B + column``), the first ncell[u] used; ks : (n_keys,) their ranks
    out : (n_keys, total) float64, written at columns col .. col + m - 1
    Per sample: ``x = La z Lb^T`` per channel, the square-law sum over channels, and
    for every key the k-th smallest of its cells.
    """
    m, S, N, B = z.shape
    nk = cells.shape[0]
    w = np.empty((S, N, B), np.complex128)
    y = np.empty(S * B)
    buf = np.empty(S * B)
    mid = np.empty(S * B)
    for s in range(m):
        for a in range(S):  # range factor
            for n in range(N):
                for b in range(B):
                    acc = 0j
                    for t in range(lb_idx.shape[1]):
                        j = lb_idx[b, t]
                        if j < 0:
                            break
                        acc += lb_val[b, t] * z[s, a, n, j]
                    w[a, n, b] = acc
        for a in range(S):  # Doppler factor and the square-law sum
            for b in range(B):
                y[a * B + b] = 0.0
            for n in range(N):
                for b in range(B):
                    acc = 0j
                    for t in range(la_idx.shape[1]):
                        i = la_idx[a, t]
                        if i < 0:
                            break
                        acc += la_val[a, t] * w[i, n, b]
                    y[a * B + b] += acc.real * acc.real + acc.imag * acc.imag
        prev = 0.0  # neighbouring keys have close values: one guides the next
        for u in range(nk):
            n = ncell[u]
            for i in range(n):
                buf[i] = y[cells[u, i]]
            prev = _select_near(buf, n, ks[u], prev, mid)
            out[u, col + s] = prev


# ------------------------------------------------ the chain's fused CA decision
@njit(cache=True, error_model="numpy")
def _ca_peaks_2d(power, rows, cells, opts, sat, idx, noise_out):  # pragma: no cover - compiled
    """CA-CFAR decision, field of view and peak grouping in one pass, listing detections.

    power : (M, D, R) float32 maps; only range columns ``< nb`` are read
    rows : (2, D) float64: the row normalisation (``1 / row power``, 0 for empty rows)
        and the row noise power g
    cells : (4, D, R) float64: per cell the factor alpha, the number of valid training
        cells, whether it may train (1/0; empty rows excluded) and whether it is in the
        field of view and in a row with noise (1/0)
    opts : int64 (g_d, g_r, t_d, t_r, cyclic, group, nb)
    sat : (D + 2 (g_d + t_d) + 1, nb + 1) float64 zeros, the summed-area table
    idx : (3, M D nb) int64, noise_out : (M D nb,) float64: filled with the frame,
        Doppler and range index and the noise estimate of every detection, in
        ``np.nonzero`` order; their number is returned. (The caller allocates every
        array: each allocation signature compiles apart in numba, 0.1 to 0.3 s.) A cell is tested only if it is in view
    and (with ``group``) a local maximum as :func:`mmwave.dsp.cfar.grouping._group_cells`
    has it (> the 4 neighbours before it, >= the 4 after); its threshold is computed
    exactly as ``_halves_2d`` + ``CACFAR`` + ``CFAR.threshold`` compute it: the same
    summed-area table (of columns ``< nb`` only: a cell's window must end there) and the
    same float64 operations in the same order, so the decisions are the plain
    detector's, bit for bit.
    """
    M, D, R = power.shape
    g_d, g_r, t_d, t_r = opts[0], opts[1], opts[2], opts[3]
    cyclic, group, nb = opts[4] != 0, opts[5] != 0, opts[6]
    scale, g = rows[0], rows[1]
    alpha, count, valid, fov = cells[0], cells[1], cells[2], cells[3]
    wd = g_d + t_d
    wr = g_r + t_r
    P = D + 2 * wd
    n_out = 0
    for m in range(M):
        for i in range(P):
            j = i - wd
            if cyclic:
                j %= D
            inside = 0 <= j < D
            for r in range(nb):
                v = np.float64(power[m, j, r]) * scale[j] if (inside and valid[j, r] != 0) else 0.0
                sat[i + 1, r + 1] = sat[i, r + 1] + sat[i + 1, r] - sat[i, r] + v
        for d in range(D):
            jm = (d - 1) % D if cyclic else d - 1
            jp = (d + 1) % D if cyclic else d + 1
            has_m = 0 <= jm < D
            has_p = 0 <= jp < D
            row = power[m, d]
            rm = power[m, jm if has_m else d]
            rp = power[m, jp if has_p else d]
            i0 = d  # padded rows of the window and of the guard block
            i1 = d + 2 * wd + 1
            k0 = d + wd - g_d
            k1 = d + wd + g_d + 1
            for r in range(nb):
                if fov[d, r] == 0:
                    continue
                v = row[r]
                if group:
                    lo_ok = r > 0
                    hi_ok = r + 1 < R
                    if hi_ok and not v >= row[r + 1]:
                        continue
                    if lo_ok and not v > row[r - 1]:
                        continue
                    if has_m and (not v > rm[r] or (lo_ok and not v > rm[r - 1]) or (hi_ok and not v > rm[r + 1])):
                        continue
                    if has_p and (not v >= rp[r] or (lo_ok and not v >= rp[r - 1])
                                  or (hi_ok and not v >= rp[r + 1])):
                        continue
                n = count[d, r]
                a = alpha[d, r]
                if n == 0 or not math.isfinite(a):
                    continue  # no training cell: an infinite threshold
                a0 = r - wr if r > wr else 0  # (conditionals, not max/min: cheaper to compile)
                a1 = r - g_r if r > g_r else 0
                b0 = r + g_r + 1 if r + g_r + 1 < R else R
                b1 = r + wr + 1 if r + wr + 1 < R else R
                # box(t, i0, i1, c0, c1) = t[i1, c1] - t[i0, c1] - t[i1, c0] + t[i0, c0]
                lo = (sat[i1, r] - sat[i0, r] - sat[i1, a0] + sat[i0, a0]) \
                    - (sat[k1, r] - sat[k0, r] - sat[k1, a1] + sat[k0, a1])
                hi = (sat[i1, b1] - sat[i0, b1] - sat[i1, r + 1] + sat[i0, r + 1]) \
                    - (sat[k1, b0] - sat[k0, b0] - sat[k1, r + 1] + sat[k0, r + 1])
                mid = (sat[i1, r + 1] - sat[i0, r + 1] - sat[i1, r] + sat[i0, r]) \
                    - (sat[k1, r + 1] - sat[k0, r + 1] - sat[k1, r] + sat[k0, r])
                noise = (lo + hi + mid) / n * g[d]
                if np.float64(v) > noise * a:
                    idx[0, n_out] = m
                    idx[1, n_out] = d
                    idx[2, n_out] = r
                    noise_out[n_out] = noise
                    n_out += 1
    return n_out
