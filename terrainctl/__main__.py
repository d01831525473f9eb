"""``python -m terrainctl``: the same entry point as the ``terrainctl`` script."""

from .cli.main import run

if __name__ == "__main__":
    run()
