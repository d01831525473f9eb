"""Vibration features: segments, Welch log-PSD, vehicle transfer-function models, virtual inputs."""
