"""MCR analysis: motor current vs rate of turn curves, noise and slip features (methods.md 1)."""

from __future__ import annotations

from .models import mcr_cubic, mcr_exponential
from .samples import McrData, mcr_data, mcr_samples

__all__ = ["McrData", "mcr_cubic", "mcr_data", "mcr_exponential", "mcr_samples"]
