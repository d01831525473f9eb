"""Simulators: known-answer robot and testbed logs with a JSON truth sidecar."""
