"""MCR analysis: motor current vs rate of turn curves, noise and slip features (methods.md 1)."""

from __future__ import annotations

from .analysis import CurveFits, McrResult, analyze_mcr, average_sides, fit_curves
from .features import FEATURE_KEYS, mcr_feature_vector, mcr_window_features
from .fit import CubicFit, ExponentialFit, fit_mcr_cubic, fit_mcr_exponential, noise_std
from .models import mcr_cubic, mcr_exponential
from .samples import McrData, mcr_data, mcr_samples
from .slip import SlipPoint, odometry_rate, slip_at_peaks, slip_summary

__all__ = [
    "FEATURE_KEYS", "CubicFit", "CurveFits", "ExponentialFit", "McrData", "McrResult",
    "SlipPoint", "analyze_mcr", "average_sides", "fit_curves", "fit_mcr_cubic",
    "fit_mcr_exponential", "mcr_cubic", "mcr_data", "mcr_exponential", "mcr_feature_vector",
    "mcr_samples", "mcr_window_features", "noise_std", "odometry_rate", "slip_at_peaks",
    "slip_summary",
]
