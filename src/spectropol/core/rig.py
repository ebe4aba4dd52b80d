"""Rig facts shared by every stage: the calibration checkerboard's geometry."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Board:
    """A planar checkerboard: inner-corner counts and square size (mm)."""

    columns: int
    rows: int
    square_mm: float

    @property
    def size(self) -> tuple[int, int]:
        """OpenCV pattern size (columns, rows)."""
        return (self.columns, self.rows)

    def object_points(self) -> np.ndarray:
        """Corner positions on the board plane, (N, 3) float32, mm."""
        grid = np.mgrid[0 : self.columns, 0 : self.rows].T.reshape(-1, 2)
        pts = np.zeros((self.columns * self.rows, 3), np.float32)
        pts[:, :2] = grid * self.square_mm
        return pts
