"""Effects whose null is their lower bound: the fit differentiates them there and moves off.

least_squares' diff_step is relative to |u|; at a null on its bound (made strictly feasible,
u ~ 1e-10) its forward step was ~1e-16 and the Jacobian column rounding noise. With 6
Gauss-Legendre nodes the noise pointed into the bound on this log, and `--with bulldozing`
stopped at once (scale 1e-11, error unchanged). model.fit now differences with absolute steps
in the scaled parameters, and the engine starts new terms one bounded Gauss-Newton step inside.
"""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.diagnose.adapters import SoilAdapter
from terrainctl.diagnose.effects import Effect, builtin_registry
from terrainctl.diagnose.engine import forward_select
from terrainctl.diagnose.model import Composite, fit

from .helpers import LineAdapter, synthetic_frame


def test_jacobian_column_exact_for_a_parameter_ending_on_its_bound():
    # y = 2 + 3x - x^2 + noise with q >= 0: q ends on its bound 0, where the column of
    # y += q x^2 is x^2 exactly (the term is linear in q).
    frame = synthetic_frame(3, quad=-1.0)
    ad = LineAdapter(frame)
    ds = ad.dataset()
    eff = Effect("convex", "soil", "curvature >= 0", "y += q x^2", {"q": (0.0, 0.0, 10.0, "-")},
                 lambda p, d, b: p["q"] * d["x"].to_numpy(float) ** 2, variables=("x",),
                 source="test")
    comp = Composite(ad, [eff])
    res = fit(comp, ds, np.arange(ds.n), {"y": 1.0})
    assert res.x[-1] < 1e-6
    x2 = frame["x"].to_numpy(float) ** 2
    assert np.allclose(res.jac[:, -1], x2, rtol=1e-6, atol=1e-9 * x2.max())


@pytest.fixture(scope="module")
def soil_6_nodes():
    log, _ = simulate_log()
    ad = SoilAdapter()
    ad.nodes = 6
    ds = ad.dataset([log])
    sel = forward_select(ad, ds, [], max_steps=0)
    # dataset() leaves the adapter as it was; the adapter on the data's problem is bound(ds).
    return ad.bound(ds), ds, sel


def simulate_log():
    from terrainctl.simulate.testbed import simulate_testbed
    return simulate_testbed(seed=11, effects=[("bulldozing", {})], duration=15.0, rate_hz=10.0)


def test_fit_started_on_the_bound_moves_off(soil_6_nodes):
    # The start the engine used for --with before: base optimum, scale at its null 0.
    ad, ds, sel = soil_6_nodes
    comp = Composite(ad, [builtin_registry().get("soil", "bulldozing")])
    res = fit(comp, ds, np.arange(ds.n), sel.base.weights, comp.start(sel.base.params()))
    assert abs(res.x[-1] - 0.1) < 0.03          # the simulator's default scale
    # The planted resistance is most of the base model's error (test_soil: held-out RMSE
    # falls by > 25 %); in-sample the weighted RSS at least halves.
    assert res.rss < 0.5 * sel.base.fit.rss


def test_forced_effect_moves_off_its_bound(soil_6_nodes):
    ad, ds, sel = soil_6_nodes
    forced = forward_select(ad, ds, [], forced=[builtin_registry().get("soil", "bulldozing")],
                            max_steps=0).forced
    assert abs(forced.params()["bulldozing.scale"] - 0.1) < 0.03
    assert forced.fit.rss < 0.5 * sel.base.fit.rss
