"""Drawbar form: runs end to end and says honestly that K1..K3 absorb bulldozing."""

from __future__ import annotations

from terrainctl.diagnose import diagnose
from terrainctl.simulate.testbed import simulate_testbed


def test_drawbar_absorbs_bulldozing_and_says_so():
    log, _ = simulate_testbed(seed=51, effects=[("bulldozing", {})], duration=10.0)
    res = diagnose([log], "drawbar", with_=["bulldozing"], max_steps=1)
    d = res.to_dict()
    assert d["model"] == "drawbar" and d["baseline"]["heldout_rmse"] > 0
    assert any("absorb" in n for n in d["data"]["notes"])
    assert "--model soil" in d["message"]
    # K1..K3 soak up most of the resistance: adding the term gains far less than for the soil
    # model (which halves its DP error on the same kind of data)
    assert d["after"]["heldout_rmse"] > 0.6 * d["baseline"]["heldout_rmse"]
    # the constant K3 goes negative to carry the mean resistance
    assert d["baseline"]["params"]["K3"] < 0
