"""A user effect for `terrainctl diagnose --effects-file`: motor current rises as the battery sags.

A drive that delivers a given mechanical power draws more current from a lower battery voltage
(I V ~ const), so the MCR curve fitted to current reads high late in a discharge. The effect is
not in the built-in registry; without this file `diagnose --model mcr` reports
"unexplained-structure" naming battery_voltage, with it the effect is screened, accepted and
added like a built-in one.

    terrainctl effects --model mcr --effects-file docs/examples/battery_sag_effect.py
    terrainctl diagnose LOGS... --model mcr --effects-file docs/examples/battery_sag_effect.py
    terrainctl diagnose LOGS... --model mcr --effects-file docs/examples/battery_sag_effect.py --with battery-sag
"""

import numpy as np

from terrainctl.diagnose import Effect

# Voltage at which the MCR curve is meant to hold (a full 12 V lead-acid pack, ~13 V).
V_NOMINAL = 13.0


def battery_sag(params, data, base):
    """Factor on the base current: 1 + a (V0 - V_batt).

    params: this effect's parameters by name; data: the model's sample table (columns listed by
    `terrainctl effects --model mcr`); base: the prediction before this effect (unused here: a
    "multiply" term only returns the factor)."""
    return 1.0 + params["a"] * (V_NOMINAL - data["battery_voltage"].to_numpy(float))


EFFECTS = [
    Effect(
        name="battery-sag",                      # what --with NAME refers to
        model="mcr",                             # "soil" | "drawbar" | "mcr", or a tuple
        description="the drive draws more current at lower battery voltage",
        equation="I = I_MCR (1 + a (13 V - V_batt))",
        # name -> (initial, lower, upper, unit); the initial value must mean "effect absent"
        # (0 here: factor 1), because the screening test is taken there.
        parameters={"a": (0.0, -1.0, 1.0, "1/V")},
        term=battery_sag,
        mode="multiply",                         # y = base * term ("add": y = base + term)
        variables=("battery_voltage",),          # columns it needs; missing -> "not-testable"
    )
]
