"""The stereo calibration record (``results/calibration/stereo.json``) as a typed object.

Camera 1 of every OpenCV name is the configured *left* camera (the fused cube's reference grid),
camera 2 the right one.  ``T`` is in mm; ``R, T`` map left-camera coordinates into the right
camera (``X2 = R X1 + T``).  ``R1, R2, P1, P2, Q`` come from ``cv2.stereoRectify`` with
``CALIB_ZERO_DISPARITY``, so rectified disparity is ``d = f * B / Z`` (px).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..core.errors import InputError

MATRICES = ("K1", "D1", "K2", "D2", "R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q")
UNITS = {
    "K1": "px",
    "K2": "px",
    "D1": "OpenCV (k1, k2, p1, p2, k3), dimensionless",
    "D2": "OpenCV (k1, k2, p1, p2, k3), dimensionless",
    "R": "rotation left -> right camera",
    "T": "mm, left -> right camera",
    "E": "mm (essential matrix [T]x R)",
    "F": "px^-1 (fundamental matrix)",
    "R1": "rotation left camera -> rectified",
    "R2": "rotation right camera -> rectified",
    "P1": "px (rectified left projection)",
    "P2": "px; P2[0, 3] = -f * baseline_mm",
    "Q": "disparity (px) -> 3-D point (mm)",
    "image_size": "px [width, height]",
    "rms": "px",
    "baseline_mm": "mm",
}


@dataclass
class StereoParams:
    """Calibrated and rectified stereo rig; arrays are float64.

    Made by ``from_rig`` (or ``calibrate``), read back by ``load_params``; the field names are
    OpenCV's, camera 1 the left camera (module docstring; units in ``UNITS``).

    Parameters
    ----------
    K1, K2 : numpy.ndarray
        Camera matrices (3, 3), px.
    D1, D2 : numpy.ndarray
        Distortion (k1, k2, p1, p2, k3), dimensionless.
    R : numpy.ndarray
        Rotation (3, 3) left -> right camera.
    T : numpy.ndarray
        Translation (3, 1) left -> right camera, mm.
    E, F : numpy.ndarray
        Essential (mm) and fundamental (px^-1) matrices (3, 3).
    R1, R2 : numpy.ndarray
        Rectifying rotations (3, 3) of the left and right camera.
    P1, P2 : numpy.ndarray
        Rectified projections (3, 4), px; ``P2[0, 3] = -f * baseline_mm``.
    Q : numpy.ndarray
        Disparity-to-depth matrix (4, 4), disparity px -> point mm.
    image_size : tuple of int
        (width, height) px.
    left, right : str
        Camera names of camera 1 and camera 2.
    rms : float
        Stereo reprojection RMS, px (NaN if not calibrated).
    extra : dict
        Further record keys (views used, per-view RMS, ...), written by ``to_dict``.

    Examples
    --------
    >>> import numpy as np
    >>> K = [[1000.0, 0.0, 320.0], [0.0, 1000.0, 240.0], [0.0, 0.0, 1.0]]
    >>> params = from_rig(K, np.zeros(5), K, np.zeros(5), np.eye(3), [-100.0, 0.0, 0.0],
    ...                   (640, 480))
    >>> params.focal_px, params.baseline_mm, params.shape
    (1000.0, 100.0, (480, 640))
    >>> float(params.disparity_px(1000.0))
    100.0
    """

    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    E: np.ndarray
    F: np.ndarray
    R1: np.ndarray
    R2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    Q: np.ndarray
    image_size: tuple[int, int]
    left: str = "bg"
    right: str = "y"
    rms: float = float("nan")
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        """Image shape (rows, columns)."""
        return (int(self.image_size[1]), int(self.image_size[0]))

    @property
    def focal_px(self) -> float:
        """Rectified focal length (px)."""
        return float(self.P1[0, 0])

    @property
    def baseline_mm(self) -> float:
        """Rectified baseline (mm)."""
        return float(-self.P2[0, 3] / self.P2[0, 0])

    def disparity_px(self, depth_mm: float | np.ndarray) -> float | np.ndarray:
        """Rectified disparity (px) of a point at depth ``depth_mm`` (mm)."""
        return self.focal_px * self.baseline_mm / np.asarray(depth_mm, dtype=np.float64)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (OpenCV names, units, roles, extras)."""
        out: dict[str, Any] = {k: np.asarray(getattr(self, k)).tolist() for k in MATRICES}
        out["T"] = np.asarray(self.T).ravel().tolist()
        out.update(
            image_size=[int(v) for v in self.image_size],
            rms=float(self.rms),
            baseline_mm=self.baseline_mm,
            cameras={"left": self.left, "right": self.right},
            units=UNITS,
        )
        out.update(self.extra)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], path: str | Path | None = None) -> StereoParams:
        """Parse a record written by :meth:`to_dict`; InputError names missing keys."""
        missing = [k for k in (*MATRICES, "image_size", "cameras") if k not in data]
        if missing:
            raise InputError(
                f"stereo calibration lacks {missing}",
                path=path,
                fix="rerun the stereo_calibration rule",
            )
        arrays = {k: np.asarray(data[k], dtype=np.float64) for k in MATRICES}
        arrays["T"] = arrays["T"].reshape(3, 1)
        known = {*MATRICES, "image_size", "cameras", "rms", "units", "baseline_mm"}
        return cls(
            **arrays,
            image_size=(int(data["image_size"][0]), int(data["image_size"][1])),
            left=str(data["cameras"]["left"]),
            right=str(data["cameras"]["right"]),
            rms=float(data.get("rms", float("nan"))),
            extra={k: v for k, v in data.items() if k not in known},
        )


def load_params(source: StereoParams | Mapping[str, Any] | str | Path) -> StereoParams:
    """StereoParams from an object, a dict, or a ``stereo.json`` path.

    Parameters
    ----------
    source : StereoParams, mapping, str or pathlib.Path
        Returned as is; a record as ``StereoParams.to_dict`` writes it; or the JSON file of one.

    Returns
    -------
    StereoParams
        The rig.

    Raises
    ------
    InputError
        If the file is missing or not JSON, or the record lacks a key.

    Examples
    --------
    >>> import numpy as np
    >>> K = [[1000.0, 0.0, 320.0], [0.0, 1000.0, 240.0], [0.0, 0.0, 1.0]]
    >>> params = from_rig(K, np.zeros(5), K, np.zeros(5), np.eye(3), [-100.0, 0.0, 0.0],
    ...                   (640, 480))
    >>> again = load_params(params.to_dict())
    >>> again.baseline_mm, again.T.shape
    (100.0, (3, 1))
    """
    if isinstance(source, StereoParams):
        return source
    if isinstance(source, Mapping):
        return StereoParams.from_dict(source)
    path = Path(source)
    if not path.is_file():
        raise InputError("stereo calibration is missing", path=path, fix="run stereo_calibration")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"stereo calibration is not valid JSON ({exc})", path=path) from None
    return StereoParams.from_dict(data, path=path)


def from_rig(
    K1: np.ndarray,
    D1: np.ndarray,
    K2: np.ndarray,
    D2: np.ndarray,
    R: np.ndarray,
    T: np.ndarray,
    image_size: tuple[int, int],
    *,
    left: str = "bg",
    right: str = "y",
    rms: float = float("nan"),
    extra: dict[str, Any] | None = None,
) -> StereoParams:
    """StereoParams of a rig (K, D per camera; R, T mm left -> right): E, F and rectification.

    Rectification: ``cv2.stereoRectify`` with ``CALIB_ZERO_DISPARITY`` and ``alpha = 0``.
    ``E = [T]x R`` and ``F = K2^-T E K1^-1``.

    Parameters
    ----------
    K1, K2 : array_like
        Camera matrices (3, 3), px.
    D1, D2 : array_like
        Distortion coefficients (OpenCV order), dimensionless.
    R : array_like
        Rotation (3, 3) left -> right camera (``X2 = R X1 + T``).
    T : array_like
        Translation (3,) or (3, 1) left -> right camera, mm.
    image_size : tuple of int
        (width, height) px.
    left, right : str
        Camera names.
    rms : float
        Reprojection RMS to record, px.
    extra : dict, optional
        Further keys to record.

    Returns
    -------
    StereoParams
        The rig with E, F, R1, R2, P1, P2 and Q filled in.

    Examples
    --------
    >>> import numpy as np
    >>> K = [[1000.0, 0.0, 320.0], [0.0, 1000.0, 240.0], [0.0, 0.0, 1.0]]
    >>> params = from_rig(K, np.zeros(5), K, np.zeros(5), np.eye(3), [-100.0, 0.0, 0.0],
    ...                   (640, 480))
    >>> float(params.P2[0, 3])
    -100000.0
    """
    k1, k2 = np.asarray(K1, np.float64), np.asarray(K2, np.float64)
    d1, d2 = np.asarray(D1, np.float64).ravel(), np.asarray(D2, np.float64).ravel()
    rot, t = np.asarray(R, np.float64), np.asarray(T, np.float64).reshape(3, 1)
    tx = np.array([[0, -t[2, 0], t[1, 0]], [t[2, 0], 0, -t[0, 0]], [-t[1, 0], t[0, 0], 0]])
    e = tx @ rot
    f = np.linalg.inv(k2).T @ e @ np.linalg.inv(k1)
    size = (int(image_size[0]), int(image_size[1]))
    r1, r2, p1, p2, q, _, _ = cv2.stereoRectify(
        k1, d1, k2, d2, size, rot, t, flags=cv2.CALIB_ZERO_DISPARITY, alpha=0.0
    )
    return StereoParams(
        K1=k1,
        D1=d1,
        K2=k2,
        D2=d2,
        R=rot,
        T=t,
        E=e,
        F=f,
        R1=r1,
        R2=r2,
        P1=p1,
        P2=p2,
        Q=q,
        image_size=size,
        left=left,
        right=right,
        rms=rms,
        extra=dict(extra or {}),
    )
