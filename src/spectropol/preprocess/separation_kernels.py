"""Per-pixel passes of the separation (``spectropol.preprocess.separation``), compiled by numba.

Each pass reads the cube (H, W, 3 colours, 4 angles) once and writes only its own maps, so a
full-size frame needs no (3, 3, H, W) copy of the illuminant-unit planes and the arithmetic runs
in one loop instead of dozens of full-frame numpy temporaries.  Units and formulas are those of
the separation's module doc: ``x_c = S0_c / w_c``, ``q_c = (S1_c + i S2_c) / w_c``.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def _pixel(cube, y, x, inv, xs, qr, qi):  # pragma: no cover - numba
    """Illuminant-unit x, qr, qi (3,) of one pixel into ``xs, qr, qi``; False if not finite."""
    finite = True
    for c in range(3):
        i0, i45, i90, i135 = cube[y, x, c, 0], cube[y, x, c, 1], cube[y, x, c, 2], cube[y, x, c, 3]
        xs[c] = (i0 + i45 + i90 + i135) * np.float32(0.5) * inv[c]
        qr[c] = (i0 - i90) * inv[c]
        qi[c] = (i45 - i135) * inv[c]
        if not (np.isfinite(xs[c]) and np.isfinite(qr[c]) and np.isfinite(qi[c])):
            finite = False
    if not finite:
        for c in range(3):
            xs[c] = 0.0
            qr[c] = 0.0
            qi[c] = 0.0
    return finite


@nb.njit(cache=True, nogil=True)
def colour_sums(cube, inv):  # pragma: no cover - numba
    """Pass 1: ``x`` (3, H, W) illuminant units, ``maps`` (6, H, W) = mean x, mean qr, mean qi,
    the colour regression's numerators sum dx qr, sum dx qi and its denominator sum dx^2
    (dx = x - mean x), and the finite mask (H, W)."""
    h, w = cube.shape[0], cube.shape[1]
    xo = np.empty((3, h, w), np.float32)
    maps = np.empty((6, h, w), np.float32)
    ok = np.empty((h, w), np.bool_)
    xs = np.empty(3, np.float32)
    qr = np.empty(3, np.float32)
    qi = np.empty(3, np.float32)
    third = np.float32(1.0 / 3.0)
    for y in range(h):
        for x in range(w):
            ok[y, x] = _pixel(cube, y, x, inv, xs, qr, qi)
            xm = (xs[0] + xs[1] + xs[2]) * third
            nr = np.float32(0.0)
            ni = np.float32(0.0)
            own = np.float32(0.0)
            for c in range(3):
                xo[c, y, x] = xs[c]
                dx = xs[c] - xm
                nr += dx * qr[c]
                ni += dx * qi[c]
                own += dx * dx
            maps[0, y, x] = xm
            maps[1, y, x] = (qr[0] + qr[1] + qr[2]) * third
            maps[2, y, x] = (qi[0] + qi[1] + qi[2]) * third
            maps[3, y, x] = nr
            maps[4, y, x] = ni
            maps[5, y, x] = own
    return xo, maps, ok


@nb.njit(cache=True, nogil=True)
def colour_residual(cube, inv, rr, ri, br, bi):  # pragma: no cover - numba
    """Pass 2: the squared residual (H, W) of ``q_c = R + x_c B`` summed over the colours."""
    h, w = cube.shape[0], cube.shape[1]
    out = np.empty((h, w), np.float32)
    xs = np.empty(3, np.float32)
    qr = np.empty(3, np.float32)
    qi = np.empty(3, np.float32)
    for y in range(h):
        for x in range(w):
            _pixel(cube, y, x, inv, xs, qr, qi)
            e2 = np.float32(0.0)
            for c in range(3):
                er = qr[c] - rr[y, x] - xs[c] * br[y, x]
                ei = qi[c] - ri[y, x] - xs[c] * bi[y, x]
                e2 += er * er + ei * ei
            out[y, x] = e2
    return out


@nb.njit(cache=True, nogil=True)
def specular_share(
    br,
    bi,
    rr,
    ri,
    res2,
    xm,
    own,
    chroma,
    qrm,
    qim,
    lut,
    lut_scale,
    rho_d_max,
    floor_frac,
    rho_min,
):  # pragma: no cover - numba
    """Pass 3: the specular share of the mean light (H, W) from the slope B, the residual R and
    its error (module doc step 2); ``lut`` rho_s on uniform steps of rho_d (``lut_scale``)."""
    h, w = br.shape
    out = np.empty((h, w), np.float32)
    n = lut.shape[0]
    for y in range(h):
        for x in range(w):
            b_r, b_i, r_r, r_i, e2 = br[y, x], bi[y, x], rr[y, x], ri[y, x], res2[y, x]
            m = xm[y, x]
            bmag = np.sqrt(b_r * b_r + b_i * b_i)
            rho_d = min(bmag, rho_d_max)
            k = min(int(rho_d * lut_scale), n - 1)
            rho_s = lut[k]
            b_err = np.sqrt(e2 / max(own[y, x], np.float32(1e-12)))
            rel = (bmag / max(b_err, np.float32(1e-12)) - np.float32(2.0)) * np.float32(0.5)
            rel = min(max(rel, np.float32(0.0)), np.float32(1.0)) * chroma[y, x]
            floor = floor_frac * m
            opp = -(r_r * b_r + r_i * b_i) / max(bmag, np.float32(1e-12)) - floor
            opp = max(opp, np.float32(0.0))
            mag = max(np.sqrt(r_r * r_r + r_i * r_i) - floor, np.float32(0.0))
            mag2 = mag * mag
            gate = mag2 / max(mag2 + e2, np.float32(1e-20))
            s = rel * gate * opp / max(rho_s + rho_d, rho_min)
            pol = np.sqrt(qrm[y, x] * qrm[y, x] + qim[y, x] * qim[y, x]) - floor
            s += (np.float32(1.0) - rel) * max(pol, np.float32(0.0))
            out[y, x] = s / max(m, np.float32(1e-12))
    return out


@nb.njit(cache=True, nogil=True)
def diffuse_parts(x, ok, w, share, ramp, xm):  # pragma: no cover - numba
    """Pass 4: specular (H, W, illuminant units) = share x ramp x mean light, clipped to
    ``[0, min_c x_c]``, and the diffuse light (H, W, 3) = (x_c - s) w_c; NaN where not ok."""
    h, wd = share.shape
    spec = np.empty((h, wd), np.float32)
    diffuse = np.empty((h, wd, 3), np.float32)
    nan = np.float32(np.nan)
    for y in range(h):
        for i in range(wd):
            if not ok[y, i]:
                spec[y, i] = nan
                for c in range(3):
                    diffuse[y, i, c] = nan
                continue
            lo = min(min(x[0, y, i], x[1, y, i]), x[2, y, i])
            s = share[y, i] * ramp[y, i] * xm[y, i]
            s = min(max(s, np.float32(0.0)), max(lo, np.float32(0.0)))
            spec[y, i] = s
            for c in range(3):
                diffuse[y, i, c] = (x[c, y, i] - s) * w[c]
    return spec, diffuse
