"""terrainctl: turn ground-robot logs into physical knowledge of the terrain under the wheels."""

__version__ = "0.1.0"
