"""Rig facts shared by every stage: the calibration checkerboard's geometry."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Board:
    """A planar checkerboard: inner-corner counts and square size (mm).

    Parameters
    ----------
    columns : int
        Inner corners along a row (OpenCV pattern width).
    rows : int
        Inner corners along a column (OpenCV pattern height).
    square_mm : float
        Side of one square, mm.

    Examples
    --------
    >>> board = Board(columns=3, rows=2, square_mm=10.0)
    >>> board.size
    (3, 2)
    >>> points = board.object_points()
    >>> points.shape, points.dtype
    ((6, 3), dtype('float32'))
    >>> points[[0, 1, 3]].tolist()
    [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]]
    """

    columns: int
    rows: int
    square_mm: float

    @property
    def size(self) -> tuple[int, int]:
        """OpenCV pattern size (columns, rows)."""
        return (self.columns, self.rows)

    def object_points(self) -> np.ndarray:
        """Corner positions on the board plane, (N, 3) float32, mm.

        Returns
        -------
        numpy.ndarray
            (columns * rows, 3) float32 (x, y, 0) in mm, x fastest (OpenCV's corner order).
        """
        grid = np.mgrid[0 : self.columns, 0 : self.rows].T.reshape(-1, 2)
        pts = np.zeros((self.columns * self.rows, 3), np.float32)
        pts[:, :2] = grid * self.square_mm
        return pts
