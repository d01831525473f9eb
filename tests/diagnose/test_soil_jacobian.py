"""The engine's analytic soil Jacobian (SoilAdapter.predict_jacobian through
Composite.stacked_jacobian) against forward differences of the same composite prediction.

The finite differences differentiate the model as it is evaluated: theta1 from two
chord-Newton steps, which leave |ln W_b - ln W| ~ 1e-5; the analytic columns are those of the
exactly balanced model. Their difference is the chord steps' own: measured up to 2.5e-3 of a
column's scale on the issue's soil family, so 1e-2 is the bound; a wrong chain through an
effect (a base column that ignores the effect, an effect column on a moved base) is an O(1)
error of that column.
"""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.diagnose.adapters import SoilAdapter
from terrainctl.diagnose.effects import builtin_registry
from terrainctl.diagnose.engine import output_weights
from terrainctl.diagnose.model import Composite, forward_differences
from terrainctl.simulate.testbed import simulate_testbed

RTOL = 1e-2


@pytest.fixture(scope="module")
def soil_problem():
    log, _ = simulate_testbed(seed=3, soil="sandy_loam", duration=6.0)
    ad = SoilAdapter()
    ds = ad.dataset([log])
    bound = ad.bound(ds)
    weights, first = output_weights(bound, ds)
    return bound, ds, weights, first


@pytest.mark.parametrize("effects", [(), ("bulldozing",), ("grouser",), ("rate-shear", "dynamics")])
def test_stacked_jacobian_matches_forward_differences(soil_problem, effects):
    bound, ds, weights, first = soil_problem
    reg = builtin_registry()
    comp = Composite(bound, [reg.get("soil", e) for e in effects])
    x = comp.start(first.params())
    # move the effects off their null so their columns see a non-trivial base
    for sl in comp.slices:
        x[sl] = np.clip(x[sl] + 0.5 * comp.scale[sl], comp.lower[sl], comp.upper[sl])
    cols = list(range(x.size))
    f0, J = comp.stacked_jacobian(x, ds.frame, weights, 1e-6 * comp.scale, cols)
    np.testing.assert_allclose(f0, comp.stacked(x, ds.frame, weights), rtol=1e-12)
    fd = forward_differences(lambda xx: comp.stacked(xx, ds.frame, weights), x, f0, comp.upper,
                             1e-6 * comp.scale, cols)
    for j, name in enumerate(comp.names):
        scale = float(np.max(np.abs(fd[:, j])))
        err = float(np.max(np.abs(J[:, j] - fd[:, j])))
        assert err <= RTOL * scale + 1e-9, f"{name}: |analytic - FD| {err:.3g} vs {scale:.3g}"


def test_fit_without_the_analytic_jacobian_finds_the_same_baseline(soil_problem, monkeypatch):
    bound, ds, _weights, first = soil_problem
    monkeypatch.setattr(SoilAdapter, "predict_jacobian", lambda self, theta, data: None)
    _, fd_first = output_weights(bound, ds)
    # both stop at relative RSS change 1e-6; the optimum is the same point
    assert abs(fd_first.rss / first.rss - 1.0) < 1e-4
    for name in ("c", "phi"):
        assert fd_first.params()[name] == pytest.approx(first.params()[name], rel=2e-3)
