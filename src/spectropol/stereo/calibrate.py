"""Stereo calibration from checkerboard views of both cameras.

1. Corners are found per view and camera (:func:`spectropol.stereo.board.find_corners`, sub-pixel,
   camera-independent order); a view is used only when both cameras see the whole board, the
   others are listed with the reason.
2. Each camera's intrinsics (K; distortion k1, k2, p1, p2 - k3 is fixed at 0 by default, since
   with views that do not reach the image corners it only extrapolates badly there) are fitted
   on its own views
   (``cv2.calibrateCameraExtended``), views whose error is far above the median are dropped once.
3. ``cv2.stereoCalibrateExtended`` starts from those intrinsics and refines everything jointly
   (``CALIB_USE_INTRINSIC_GUESS``), giving R, T (mm), E, F and per-view errors.
4. ``cv2.stereoRectify`` (``CALIB_ZERO_DISPARITY``, ``alpha`` = 0: every rectified pixel is
   inside both images) gives R1 R2 P1 P2 Q.

The left camera is OpenCV's camera 1.  A calibration whose baseline points the wrong way
(right camera to the left of the left one) means the configured roles are swapped and is refused.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence

import cv2
import numpy as np

from ..core.errors import InputError
from .board import Board, find_corners
from .params import StereoParams, from_rig

log = logging.getLogger(__name__)

OUTLIER_FACTOR = 3.0
"""A view whose single-camera RMS exceeds this multiple of the median (and 0.3 px) is dropped."""


def _intrinsics(
    obj: list[np.ndarray], pts: list[np.ndarray], size: tuple[int, int], flags: int
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 200, 1e-12)
    rms, k, d, _, _, _, _, errs = cv2.calibrateCameraExtended(
        obj, pts, size, None, None, flags=flags, criteria=criteria
    )
    return float(rms), k, d.ravel()[:5], np.asarray(errs).ravel()


def calibrate_corners(
    corners_left: Mapping[str, np.ndarray],
    corners_right: Mapping[str, np.ndarray],
    board: Board,
    image_size: tuple[int, int],
    *,
    left: str = "bg",
    right: str = "y",
    min_views: int = 8,
    flags: int = cv2.CALIB_FIX_K3,
) -> StereoParams:
    """Calibrate from per-view corner arrays (N, 2) keyed by view name (present in both).

    ``image_size`` is (width, height) px.  Raises InputError with fewer than ``min_views`` views.

    Each camera's intrinsics are calibrated first; views whose single-camera RMS exceeds
    ``OUTLIER_FACTOR`` times the median (and 0.3 px) are dropped (if ``min_views`` remain) and
    the intrinsics refitted; then ``cv2.stereoCalibrateExtended`` refines both with R and T.

    Parameters
    ----------
    corners_left, corners_right : mapping of str to numpy.ndarray
        Canonical corners (N, 2) (x, y) px per view (``find_corners``); views present in both
        are used.
    board : Board
        The board the corners belong to.
    image_size : tuple of int
        (width, height) px.
    left, right : str
        Camera names of the two corner sets.
    min_views : int
        Fewest views usable in both cameras (config ``stereo.min_views``).
    flags : int
        OpenCV calibration flags (default: fix k3).

    Returns
    -------
    StereoParams
        The rig (``from_rig``); ``rms`` px and ``extra``: ``views_used``, ``views_dropped``,
        ``per_view_rms_px`` (per view and camera).

    Raises
    ------
    InputError
        Fewer than ``min_views`` common views, or a baseline pointing the wrong way (``left`` is
        the right camera: set ``rig.left``).
    """
    views = sorted(set(corners_left) & set(corners_right))
    too_few = too_few_views(views, min_views)
    if too_few is not None:
        raise too_few
    objp = board.object_points()
    obj = [objp] * len(views)
    pl = [np.asarray(corners_left[v], np.float32).reshape(-1, 1, 2) for v in views]
    pr = [np.asarray(corners_right[v], np.float32).reshape(-1, 1, 2) for v in views]
    _, k1, d1, e1 = _intrinsics(obj, pl, image_size, flags)
    _, k2, d2, e2 = _intrinsics(obj, pr, image_size, flags)
    worst = np.maximum(e1, e2)
    limit = max(OUTLIER_FACTOR * float(np.median(worst)), 0.3)
    keep = [i for i in range(len(views)) if worst[i] <= limit]
    dropped = {
        views[i]: f"outlier: {worst[i]:.3f} px > {limit:.3f} px"
        for i in range(len(views))
        if worst[i] > limit
    }
    if dropped and len(keep) >= min_views:
        log.warning("dropping outlier checkerboard views %s", dropped)
        views = [views[i] for i in keep]
        pl, pr = [pl[i] for i in keep], [pr[i] for i in keep]
        obj = [objp] * len(views)
        _, k1, d1, _ = _intrinsics(obj, pl, image_size, flags)
        _, k2, d2, _ = _intrinsics(obj, pr, image_size, flags)
    else:
        dropped = {}
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 300, 1e-12)
    out = cv2.stereoCalibrateExtended(
        obj,
        pl,
        pr,
        k1,
        d1,
        k2,
        d2,
        image_size,
        None,
        None,
        flags=flags | cv2.CALIB_USE_INTRINSIC_GUESS,
        criteria=criteria,
    )
    rms, k1, d1, k2, d2, rot, t, e, f = out[:9]
    per_view = out[-1]
    t = np.asarray(t, np.float64).reshape(3, 1)
    if t[0, 0] > 0:
        raise InputError(
            f"calibrated baseline points from camera {left!r} to the left (T = {t.ravel()} mm): "
            f"{left!r} is the right camera",
            fix=f"set rig.left to {right!r} (config rig.left or rig.yaml)",
        )
    per_view = np.asarray(per_view).reshape(len(views), 2)
    extra = {
        "views_used": views,
        "views_dropped": dropped,
        "per_view_rms_px": {
            v: {"left": float(a), "right": float(b)}
            for v, (a, b) in zip(views, per_view, strict=True)
        },
    }
    return from_rig(
        k1, d1, k2, d2, rot, t, image_size, left=left, right=right, rms=float(rms), extra=extra
    )


def too_few_views(
    views: Sequence[str], min_views: int, skipped: Mapping[str, str] | None = None
) -> InputError | None:
    """The error for fewer than ``min_views`` usable views (None when there are enough).

    ``skipped``: views dropped and why (``detect_views``), appended to the message.
    """
    if len(views) >= min_views:
        return None
    what = (
        f"only {len(views)} checkerboard views usable in both cameras ({sorted(views)}), "
        f"need stereo.min_views = {min_views}"
    )
    if skipped:
        what += f"; skipped views: {dict(skipped)}"
    return InputError(what, fix="capture more views with the whole board visible in both cameras")


def calibrate(
    left_images: Mapping[str, np.ndarray],
    right_images: Mapping[str, np.ndarray],
    board: Board,
    *,
    left: str = "bg",
    right: str = "y",
    min_views: int = 8,
    max_rms_px: float = 0.5,
    rms_policy: str = "warn",
) -> StereoParams:
    """Calibrate the rig from grey checkerboard images (H, W) keyed by view name.

    Views where either camera misses the board are skipped and listed in
    ``extra['views_skipped']``.  An RMS above ``max_rms_px`` warns (``rms_policy='warn'``) or
    raises InputError (``'fail'``).  :func:`solve` on :func:`detect_view` of every view.

    Parameters
    ----------
    left_images, right_images : mapping of str to numpy.ndarray
        Grey checkerboard images (H, W) of each camera, same view names and sizes.
    board : Board
        The board (``board_from_rig``).
    left, right : str
        Camera names.
    min_views : int
        Fewest views found in both cameras.
    max_rms_px : float
        Largest acceptable stereo reprojection RMS, px.
    rms_policy : str
        ``'warn'`` (log, and record ``extra['rms_warning']``) or ``'fail'`` above ``max_rms_px``.

    Returns
    -------
    StereoParams
        As ``calibrate_corners``, ``extra`` also holding ``views_skipped`` (view -> reason) and
        ``max_rms_px``.

    Raises
    ------
    InputError
        Views in one camera only, images of different sizes, too few views (naming the skipped
        ones), or the RMS above ``max_rms_px`` with ``rms_policy='fail'``.
    """
    names = sorted(left_images)
    if sorted(right_images) != names:
        only = sorted(set(left_images) ^ set(right_images))
        raise InputError(
            f"checkerboard views {only} exist in one camera only",
            fix="keep the same view names for both cameras",
        )
    views = {
        v: detect_view(left_images[v], right_images[v], board, left=left, right=right)
        for v in names
    }
    return solve(
        views,
        board,
        left=left,
        right=right,
        min_views=min_views,
        max_rms_px=max_rms_px,
        rms_policy=rms_policy,
    )


def detect_view(
    left_image: np.ndarray,
    right_image: np.ndarray,
    board: Board,
    *,
    left: str = "bg",
    right: str = "y",
    coarse: bool = False,
) -> dict:
    """Corners of one checkerboard view in both cameras (the per-view job).

    ``coarse``: detect at half resolution, refine at full (``find_corners``).

    Returns
    -------
    dict
        ``image_size`` [width, height] px (both images' shape, which must agree), ``corners``
        {camera: (N, 2) array px, or None where the board is not found}.
    """
    shapes = {np.shape(left_image)[:2], np.shape(right_image)[:2]}
    if len(shapes) != 1:
        raise InputError(
            f"checkerboard images differ in size: {sorted(shapes)}",
            fix="all frames of both cameras must have the same size",
        )
    h, w = next(iter(shapes))
    return {
        "image_size": [int(w), int(h)],
        "corners": {
            left: find_corners(left_image, board, coarse=coarse),
            right: find_corners(right_image, board, coarse=coarse),
        },
    }


def solve(
    views: Mapping[str, Mapping],
    board: Board,
    *,
    left: str = "bg",
    right: str = "y",
    min_views: int = 8,
    max_rms_px: float = 0.5,
    rms_policy: str = "warn",
) -> StereoParams:
    """Calibrate from every view's :func:`detect_view` result (keyed by view name).

    Views where either camera misses the board are skipped and listed in
    ``extra['views_skipped']``; all views must share one image size.  An RMS above
    ``max_rms_px`` warns (``rms_policy='warn'``) or raises InputError (``'fail'``).
    """
    names = sorted(views)
    sizes = {tuple(views[v]["image_size"]) for v in names}
    if len(sizes) > 1:
        raise InputError(
            f"checkerboard images differ in size: {sorted((h, w) for w, h in sizes)}",
            fix="all frames of both cameras must have the same size",
        )
    w, h = next(iter(sizes)) if sizes else (0, 0)
    found_l, found_r, skipped = usable_views({v: views[v]["corners"] for v in names}, left, right)
    too_few = too_few_views(sorted(found_l), min_views, skipped)
    if too_few is not None:
        raise too_few
    try:
        params = calibrate_corners(
            found_l, found_r, board, (w, h), left=left, right=right, min_views=min_views
        )
    except InputError as exc:
        if skipped:
            raise InputError(f"{exc.what}; skipped views: {skipped}", fix=exc.fix) from None
        raise
    params.extra["views_skipped"] = skipped
    params.extra["max_rms_px"] = float(max_rms_px)
    if params.rms > max_rms_px:
        worst = sorted(
            params.extra["per_view_rms_px"].items(), key=lambda kv: -max(kv[1].values())
        )[:3]
        msg = (
            f"stereo reprojection RMS {params.rms:.3f} px exceeds stereo.max_rms_px = "
            f"{max_rms_px}; worst views {[v for v, _ in worst]}"
        )
        if rms_policy == "fail":
            raise InputError(msg, fix="remove blurred or partial views, or raise max_rms_px")
        log.warning(msg)
        params.extra["rms_warning"] = msg
    return params


def detect_views(
    names: Sequence[str],
    left_images: Mapping[str, np.ndarray],
    right_images: Mapping[str, np.ndarray],
    board: Board,
    left: str,
    right: str,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, str]]:
    """Board corners of each view in both cameras (``find_corners``), as the calibration finds
    them: corners of the left and right camera by view, and the skipped views with the reason
    (``board not found in <cameras>``)."""
    corners = {
        view: {left: find_corners(left_images[view], board),
               right: find_corners(right_images[view], board)}
        for view in names
    }  # fmt: skip
    return usable_views(corners, left, right)


def usable_views(
    corners: Mapping[str, Mapping[str, np.ndarray | None]], left: str, right: str
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, str]]:
    """Split per-view corners ({view: {camera: (N, 2) px or None}}) into the left and right
    camera's corners of the views found in both (float32), and the skipped views with the
    reason (``board not found in <cameras>``)."""
    found_l: dict[str, np.ndarray] = {}
    found_r: dict[str, np.ndarray] = {}
    skipped: dict[str, str] = {}
    for view in sorted(corners):
        cl, cr = (corners[view].get(cam) for cam in (left, right))
        missing = [cam for cam, c in ((left, cl), (right, cr)) if c is None]
        if missing:
            skipped[view] = f"board not found in {', '.join(missing)}"
            log.info("view %s skipped: %s", view, skipped[view])
            continue
        found_l[view] = np.asarray(cl, np.float32)
        found_r[view] = np.asarray(cr, np.float32)
    return found_l, found_r, skipped
