"""Rectification of images and points, the disparity search range, and raw -> fused coordinates.

Rectification resamples each camera's image onto the common rectified grid
(``cv2.initUndistortRectifyMap`` with R1/P1 for the left camera, R2/P2 for the right one, then
``cv2.remap``, bilinear).  All channels go through one ``cv2.remap`` call (a cube
(H, W, 3, 4) is viewed as (H, W, 12)).  Pixels mapped from outside the source image become
NaN, and NaN (invalid) source pixels spread to the rectified pixels they touch.

The search range follows from the calibration: a point at depth Z (mm) has rectified disparity
``f * B / Z`` (px), so config ``stereo.depth_range_mm = [near, far]`` gives the range, widened by a
margin for the vergence tilt of the rectified depth axis.
"""

from __future__ import annotations

import cv2
import numpy as np

from .params import StereoParams, load_params

UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
"""Iterations of ``cv2.undistortPoints`` (its default of 5 leaves errors of ~0.05 px)."""

_MAPS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _camera(params: StereoParams, side: str) -> tuple[np.ndarray, ...]:
    if side == "left":
        return params.K1, params.D1, params.R1, params.P1
    if side == "right":
        return params.K2, params.D2, params.R2, params.P2
    raise ValueError(f"side must be 'left' or 'right', got {side!r}")


def rectify_maps(params: StereoParams, side: str, pad: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Float32 maps (x, y), each (H, W + pad): rectified pixel -> source pixel of ``side``.

    ``pad`` columns are added on the left of the rectified grid: map column ``c`` is the
    rectified x = ``c - pad`` (the principal point of P moved right by ``pad``).  A verged
    right camera sees left of the rectified frame (:func:`right_margin`).
    """
    k, d, r, p = _camera(params, side)
    p = np.array(p, np.float64)
    p[0, 2] += pad
    key = (
        side,
        pad,
        params.image_size,
        *(np.asarray(a, np.float64).tobytes() for a in (k, d, r, p)),
    )
    if key not in _MAPS:
        if len(_MAPS) >= 4:
            _MAPS.clear()
        size = (params.image_size[0] + pad, params.image_size[1])
        _MAPS[key] = cv2.initUndistortRectifyMap(k, d, r, p, size, cv2.CV_32FC1)
    return _MAPS[key]


def right_margin(params: StereoParams, d_max: float) -> int:
    """Columns (px) of the right camera's raw frame that lie left of the rectified frame.

    A right pixel at rectified x < 0 is what a left pixel at x < d sees: without these columns
    the left band of the fused cube would have no right-camera data.  The left raw edge of the
    right camera (64 rows) is rectified; the margin is its leftmost x below 0, rounded up, at
    most ``d_max`` (no left pixel looks further).

    Parameters
    ----------
    params : StereoParams
        The rig.
    d_max : float
        Largest disparity searched, px.

    Returns
    -------
    int
        Margin, px (0 for a parallel rig).

    Examples
    --------
    >>> import numpy as np
    >>> from spectropol.stereo import from_rig
    >>> K = [[1000.0, 0.0, 320.0], [0.0, 1000.0, 240.0], [0.0, 0.0, 1.0]]
    >>> params = from_rig(K, np.zeros(5), K, np.zeros(5), np.eye(3), [-100.0, 0.0, 0.0],
    ...                   (640, 480))
    >>> right_margin(params, 200.0)
    0
    """
    h = params.shape[0]
    v = np.linspace(0.0, h - 1.0, 64)
    x = rectify_points(np.column_stack([np.zeros_like(v), v]), params, "right")[:, 0]
    return int(np.clip(np.ceil(-x.min()), 0, np.ceil(d_max)))


REMAP_CHANNELS = 4
"""Most channels per ``cv2.remap`` call (see ``remap``)."""


def remap(img: np.ndarray, mx: np.ndarray, my: np.ndarray) -> np.ndarray:
    """Bilinear ``cv2.remap`` of (H, W[, C]) float32; NaN where the map leaves the source.

    Border pixels are replicated for the interpolation (no NaN bleeding from outside), then
    targets whose source lies more than half a pixel outside are set to NaN.  Images of more
    than ``REMAP_CHANNELS`` channels are remapped in groups of at most that many: OpenCV
    (5.1) interpolates up to 4 channels with exact float weights but more with 1/32-px
    fixed-point weights, so one image would otherwise be warped differently by its channel
    count (e.g. a 12-channel cube and its 4-channel separated parts).
    """
    h, w = img.shape[:2]
    if img.ndim == 3 and img.shape[2] > REMAP_CHANNELS:
        out = np.empty((*mx.shape, img.shape[2]), np.float32)
        for c0 in range(0, img.shape[2], REMAP_CHANNELS):
            group = np.ascontiguousarray(img[..., c0 : c0 + REMAP_CHANNELS])
            part = cv2.remap(group, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            out[..., c0 : c0 + group.shape[2]] = part.reshape(*mx.shape, group.shape[2])
    else:
        out = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    outside = (mx < -0.5) | (mx > w - 0.5) | (my < -0.5) | (my > h - 0.5)
    out[outside] = np.nan
    return out


def rectify(
    image: np.ndarray, params: StereoParams, side: str = "left", pad: int = 0
) -> np.ndarray:
    """Rectify an image (H, W, ...) of camera ``side`` ('left'/'right'); float32, NaN outside.

    Trailing dims are flattened into channels (``remap``) and restored.  Bilinear; NaN where
    the rectified pixel maps from outside the source image or touches a NaN source pixel.

    Parameters
    ----------
    image : numpy.ndarray
        (H, W, ...) of that camera, the calibration's size.
    params : StereoParams
        The rig.
    side : str
        ``'left'`` (K1 D1 R1 P1) or ``'right'`` (K2 D2 R2 P2).
    pad : int
        Columns added on the left of the rectified grid (:func:`rectify_maps`).

    Returns
    -------
    numpy.ndarray
        (H, W + pad, ...), float32, on the rectified grid.

    Raises
    ------
    ValueError
        If the image size is not the calibration's or ``side`` is neither.

    Examples
    --------
    >>> import numpy as np
    >>> from spectropol.stereo import from_rig
    >>> K = [[1000.0, 0.0, 320.0], [0.0, 1000.0, 240.0], [0.0, 0.0, 1.0]]
    >>> params = from_rig(K, np.zeros(5), K, np.zeros(5), np.eye(3), [-100.0, 0.0, 0.0],
    ...                   (640, 480))
    >>> out = rectify(np.ones((480, 640, 3), np.float32), params, "left")
    >>> out.shape, out.dtype, float(np.nanmin(out)), float(np.nanmax(out))
    ((480, 640, 3), dtype('float32'), 1.0, 1.0)
    """
    h, w = params.shape
    if image.shape[:2] != (h, w):
        raise ValueError(f"image is {image.shape[:2]}, calibration is for {(h, w)}")
    mx, my = rectify_maps(params, side, pad)
    trailing = image.shape[2:]
    flat = np.ascontiguousarray(image, dtype=np.float32).reshape(h, w, -1)
    return remap(flat, mx, my).reshape(h, w + pad, *trailing)


def rectify_mask(mask: np.ndarray, params: StereoParams, side: str = "left") -> np.ndarray:
    """Rectify a boolean mask (H, W): True where every source pixel touched was True."""
    return rectify(mask.astype(np.float32), params, side) > 0.999


def rectify_points(uv: np.ndarray, params: StereoParams, side: str = "left") -> np.ndarray:
    """Raw pixel coordinates (N, 2) (u = column, v = row) -> rectified pixel coordinates (N, 2).

    ``cv2.undistortPoints`` with the side's R and P (``UNDISTORT_CRITERIA`` iterations).

    Parameters
    ----------
    uv : array_like
        (N, 2) raw pixel coordinates (u, v) of camera ``side``, px.
    params : StereoParams
        The rig.
    side : str
        ``'left'`` or ``'right'``.

    Returns
    -------
    numpy.ndarray
        (N, 2) float64 rectified (x, y) px.

    Examples
    --------
    >>> import numpy as np
    >>> from spectropol.stereo import from_rig
    >>> K = [[1000.0, 0.0, 320.0], [0.0, 1000.0, 240.0], [0.0, 0.0, 1.0]]
    >>> params = from_rig(K, np.zeros(5), K, np.zeros(5), np.eye(3), [-100.0, 0.0, 0.0],
    ...                   (640, 480))
    >>> rectify_points([[320.0, 240.0], [420.0, 240.0]], params).round(6).tolist()
    [[320.0, 240.0], [420.0, 240.0]]
    """
    k, d, r, p = _camera(params, side)
    pts = np.asarray(uv, np.float64).reshape(-1, 1, 2)
    out = cv2.undistortPoints(pts, k, d, R=r, P=p, criteria=UNDISTORT_CRITERIA)
    return out.reshape(-1, 2)


def raw_to_fused(
    uv: np.ndarray, params: StereoParams | str, crop_origin: tuple[int, int] | list[int]
) -> np.ndarray:
    """Left-camera raw pixel coordinates (N, 2) (u, v) -> fused-cube pixel coordinates (x, y).

    Undistorts and rectifies with K1 D1 R1 P1, then subtracts the cube's ``crop_origin``
    ([row, col], rectified-left px).

    Parameters
    ----------
    uv : array_like
        (N, 2) left-camera raw pixel coordinates (u = column, v = row), px.
    params : StereoParams, mapping or str
        The rig, its record or a ``stereo.json`` path (``load_params``).
    crop_origin : tuple or list of int
        The fused cube's attr ``crop_origin`` [row, col], rectified-left px.

    Returns
    -------
    numpy.ndarray
        (N, 2) float64 fused-cube (x, y) px.

    Examples
    --------
    >>> import numpy as np
    >>> from spectropol.stereo import from_rig
    >>> K = [[1000.0, 0.0, 320.0], [0.0, 1000.0, 240.0], [0.0, 0.0, 1.0]]
    >>> params = from_rig(K, np.zeros(5), K, np.zeros(5), np.eye(3), [-100.0, 0.0, 0.0],
    ...                   (640, 480))
    >>> raw_to_fused([[320.0, 240.0]], params, [10, 20]).round(6).tolist()
    [[300.0, 230.0]]
    """
    rect = rectify_points(uv, load_params(params), "left")
    return rect - np.array([crop_origin[1], crop_origin[0]], dtype=np.float64)


def search_range(
    params: StereoParams, depth_range_mm: tuple[float, float], margin: float = 0.06
) -> tuple[float, float]:
    """Disparity range (min, max) px at full resolution for depths ``[near, far]`` mm.

    ``margin`` widens the range by that fraction on each side (vergence, depth-axis tilt).
    The range is ``(f B / far * (1 - margin), f B / near * (1 + margin))``, the minimum
    clipped at 0.

    Parameters
    ----------
    params : StereoParams
        The rig (rectified focal length px, baseline mm).
    depth_range_mm : tuple of float
        Nearest and farthest depth, mm (either order).
    margin : float
        Relative widening on each side.

    Returns
    -------
    tuple of float
        (min, max) disparity, px.

    Examples
    --------
    >>> import numpy as np
    >>> from spectropol.stereo import from_rig
    >>> K = [[1000.0, 0.0, 320.0], [0.0, 1000.0, 240.0], [0.0, 0.0, 1.0]]
    >>> params = from_rig(K, np.zeros(5), K, np.zeros(5), np.eye(3), [-100.0, 0.0, 0.0],
    ...                   (640, 480))
    >>> search_range(params, (500.0, 2000.0))
    (47.0, 212.0)
    """
    near, far = sorted(float(z) for z in depth_range_mm)
    d_max = float(params.disparity_px(near)) * (1 + margin)
    d_min = float(params.disparity_px(far)) * (1 - margin)
    return max(d_min, 0.0), d_max
