"""Model vs measurement: where a model fails, which physical effect is missing, and the error
falling when it is added (docs/diagnose.md).

User effects: define ``EFFECTS = [Effect(...)]`` in a Python file and pass ``--effects-file``;
see ``terrainctl.diagnose.effects`` for the protocol.
"""

from .api import VERDICTS, DiagnoseResult, diagnose, list_effects, make_registry
from .effects import Base, Effect, Registry, builtin_registry, load_effects_file

__all__ = ["VERDICTS", "Base", "DiagnoseResult", "Effect", "Registry", "builtin_registry",
           "diagnose", "list_effects", "load_effects_file", "make_registry"]
