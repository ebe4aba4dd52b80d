"""Edge-aware residual interpolation (EARI) for the colour-polarization mosaic (draft)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..constants import ANGLES_DEG, COLOURS
from ..layouts import Layout
from ._grid import BORDER, angle_offset, box, colour_masks, interpolate, upsample


@dataclass(frozen=True)
class EariParams:
    gain_radius: int = 1
    gf_radius: int = 2
    gf_eps: float = 1e-4
    pol_radius: int = 3
    pol_eps: float = 1e-3
    pol_step: bool = True
    directional: bool = True


def _phases(raw: np.ndarray) -> np.ndarray:
    h, w = raw.shape
    return np.ascontiguousarray(raw.reshape(h // 4, 4, w // 4, 4).transpose(1, 3, 0, 2))


def _unphases(ph: np.ndarray) -> np.ndarray:
    _, _, h4, w4 = ph.shape
    return np.ascontiguousarray(ph.transpose(2, 0, 3, 1).reshape(h4 * 4, w4 * 4))


def _dir_mean(img: np.ndarray, r: int, axis: int) -> np.ndarray:
    k = (2 * r + 1, 1) if axis == 1 else (1, 2 * r + 1)
    return cv2.boxFilter(img, cv2.CV_32F, k, normalize=True, borderType=BORDER)


_PPI = np.array([1, 2, 2, 2, 1], np.float32) / 8


def intensity_guide(raw: np.ndarray, p: EariParams) -> np.ndarray:
    ph = _phases(raw)  # (4, 4, h4, w4)
    lp = _phases(cv2.sepFilter2D(raw, cv2.CV_32F, _PPI, _PPI, borderType=BORDER))
    e = np.float32(1e-4)
    if not p.directional:
        m = np.stack([[box(ph[i, j], p.gain_radius) for j in range(4)] for i in range(4)])
        lum = np.stack([[box(lp[i, j], p.gain_radius) for j in range(4)] for i in range(4)])
        gain = (lum + e) / (m + e)
    else:
        r = p.gain_radius
        mh = np.stack([[_dir_mean(ph[i, j], r, 1) for j in range(4)] for i in range(4)])
        mv = np.stack([[_dir_mean(ph[i, j], r, 0) for j in range(4)] for i in range(4)])
        lh = np.stack([[_dir_mean(lp[i, j], r, 1) for j in range(4)] for i in range(4)])
        lv = np.stack([[_dir_mean(lp[i, j], r, 0) for j in range(4)] for i in range(4)])
        lum = lp.mean(axis=(0, 1))
        kx = np.array([-1, 0, 1], np.float32)
        one = np.ones(1, np.float32)
        dh = np.abs(cv2.sepFilter2D(lum, cv2.CV_32F, kx, one, borderType=BORDER))
        dv = np.abs(cv2.sepFilter2D(lum, cv2.CV_32F, one, kx, borderType=BORDER))
        dh = box(dh, 1)
        dv = box(dv, 1)
        wh = 1.0 / (dh + 1e-3) ** 2
        wv = 1.0 / (dv + 1e-3) ** 2
        gain = (wh * (lh + e) / (mh + e) + wv * (lv + e) / (mv + e)) / (wh + wv)
    return _unphases(ph * gain)


def _guided_channel(cell, guide_cell, mask, quincunx, p):
    n = box(mask, p.gf_radius)
    mg = box(mask * guide_cell, p.gf_radius) / n
    mp = box(mask * cell, p.gf_radius) / n
    mgg = box(mask * guide_cell * guide_cell, p.gf_radius) / n
    mgp = box(mask * guide_cell * cell, p.gf_radius) / n
    a = (mgp - mg * mp) / (mgg - mg * mg + p.gf_eps)
    b = mp - a * mg
    a = box(a, p.gf_radius)
    b = box(b, p.gf_radius)
    resid = mask * (cell - a * guide_cell - b)
    return a, b + interpolate(resid, mask, quincunx)


def residual_interpolation(raw, guide, layout, p):
    shape = raw.shape
    out = np.empty((*shape, len(COLOURS), len(ANGLES_DEG)), dtype=np.float32)
    masks = None
    for ai, angle in enumerate(ANGLES_DEG):
        off = angle_offset(layout, angle)
        cell = np.ascontiguousarray(raw[off[0] :: 2, off[1] :: 2])
        gcell = np.ascontiguousarray(guide[off[0] :: 2, off[1] :: 2])
        if masks is None:
            masks = colour_masks(layout, cell.shape)
        for ci, colour in enumerate(COLOURS):
            a, b = _guided_channel(cell, gcell, masks[ci], colour == "G", p)
            out[..., ci, ai] = upsample(a, off, shape) * guide + upsample(b, off, shape)
    return out


def _fast_guided(guide, srcs, r, eps):
    """Guided filter of several sources by one guide, statistics at half resolution."""
    h, w = guide.shape
    g = cv2.resize(guide, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    mg = box(g, r)
    vg = box(g * g, r) - mg * mg
    outs = []
    for s in srcs:
        sl = cv2.resize(s, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        ms = box(sl, r)
        a = (box(g * sl, r) - mg * ms) / (vg + eps)
        b = ms - a * mg
        a = cv2.resize(box(a, r), (w, h), interpolation=cv2.INTER_LINEAR)
        b = cv2.resize(box(b, r), (w, h), interpolation=cv2.INTER_LINEAR)
        outs.append(a * guide + b)
    return outs


def polarization_step(cube, p):
    i0, i45, i90, i135 = (cube[..., k] for k in range(4))
    pa = np.maximum(i0 + i90, 1e-4)
    pb = np.maximum(i45 + i135, 1e-4)
    n1 = np.clip((i0 - i90) / pa, -1, 1)
    n2 = np.clip((i45 - i135) / pb, -1, 1)
    s0 = 0.5 * (pa + pb)
    n3 = (pa - pb) / (pa + pb)
    for ci in range(cube.shape[2]):
        f1, f2, f3 = _fast_guided(
            s0[..., ci], [n1[..., ci], n2[..., ci], n3[..., ci]], p.pol_radius, p.pol_eps
        )
        a = s0[..., ci] * (1 + f3)
        b = s0[..., ci] * (1 - f3)
        cube[..., ci, 0] = 0.5 * a * (1 + f1)
        cube[..., ci, 2] = 0.5 * a * (1 - f1)
        cube[..., ci, 1] = 0.5 * b * (1 + f2)
        cube[..., ci, 3] = 0.5 * b * (1 - f2)
    return cube


def eari(raw: np.ndarray, layout: Layout, params: EariParams | None = None) -> np.ndarray:
    p = params or EariParams()
    guide = intensity_guide(raw, p)
    cube = residual_interpolation(raw, guide, layout, p)
    np.maximum(cube, 0, out=cube)
    if p.pol_step:
        cube = polarization_step(cube, p)
    return cube
