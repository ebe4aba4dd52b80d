"""Spectral calibration: patch measurement, estimators of M (36 x 6), metrics, figures.

``fit_matrix(intensities (6, N), reflectances (36, N), method=None) -> M (36, 6)`` and
``reconstruct(M, intensities) -> (36, N)`` take plain arrays (channel order R_bg G_bg B_bg
R_y G_y B_y, flat-field normalised; reflectance 0..1 on 380..730 nm step 10).
"""

from .chart import PATCH_COLUMNS, measure_chart, read_patch_table
from .detect import DetectionError, GridDetection, detect_grid
from .estimators import (
    DEFAULT_METHOD,
    METHODS,
    calibrate_uncertainty,
    estimate,
    fit_matrix,
    loo_predict,
    posterior_std,
    reconstruct,
)
from .evaluate import CHANNEL_SETS, evaluate, improvement, summary
from .metrics import METRICS, aggregate, de2000, gfc_cosine, gfc_method, patch_metrics, rmse
from .noise import NoiseModel, noise_model
from .patches import ChartCapture, combine_angles, measure_capture, measure_patches, open_capture
from .positions import locate_patches, raw_to_fused
from .reference import read_patch_centres, read_reference, resample_reflectance
from .stage import calibrate_chart, evaluate_charts, read_matrix, write_matrix

__all__ = [
    "CHANNEL_SETS",
    "DEFAULT_METHOD",
    "METHODS",
    "METRICS",
    "NoiseModel",
    "PATCH_COLUMNS",
    "ChartCapture",
    "DetectionError",
    "GridDetection",
    "aggregate",
    "calibrate_uncertainty",
    "calibrate_chart",
    "combine_angles",
    "de2000",
    "detect_grid",
    "estimate",
    "evaluate",
    "evaluate_charts",
    "fit_matrix",
    "gfc_cosine",
    "gfc_method",
    "improvement",
    "locate_patches",
    "loo_predict",
    "measure_capture",
    "measure_chart",
    "measure_patches",
    "noise_model",
    "open_capture",
    "patch_metrics",
    "posterior_std",
    "raw_to_fused",
    "read_matrix",
    "read_patch_centres",
    "read_patch_table",
    "read_reference",
    "reconstruct",
    "resample_reflectance",
    "rmse",
    "summary",
    "write_matrix",
]
