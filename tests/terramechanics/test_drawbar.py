"""Drawbar pull forms, calibration and calibration files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import integrate

from terrainctl.errors import ModelFileError
from terrainctl.simulate.testbed import simulate_testbed
from terrainctl.terramechanics import drawbar as db
from terrainctl.terramechanics.samples import testbed_samples

R, B = 0.1, 0.1


def _triangle(th, th1, thm, peak):
    return np.where(th <= thm, peak * th / thm, peak * (th1 - th) / (th1 - thm))


@pytest.mark.parametrize("th1,frac", [(0.2, 0.5), (0.5, 0.5), (0.4, 0.35), (0.6, 0.62)])
def test_triangular_closed_forms_match_quadrature(th1, frac):
    thm = frac * th1
    sig_m, tau_m = 2.0e4, 6.0e3
    q = lambda f: integrate.quad(f, 0, thm)[0] + integrate.quad(f, thm, th1)[0]  # noqa: E731
    W = R * B * q(lambda t: _triangle(t, th1, thm, tau_m) * math.sin(t) + _triangle(t, th1, thm, sig_m) * math.cos(t))
    DP = R * B * q(lambda t: _triangle(t, th1, thm, tau_m) * math.cos(t) - _triangle(t, th1, thm, sig_m) * math.sin(t))
    T = R * R * B * q(lambda t: _triangle(t, th1, thm, tau_m))
    f0 = R * B / (thm * (th1 - thm))
    f1 = th1 * math.cos(thm) - thm * math.cos(th1) - th1 + thm
    f2 = thm * math.sin(th1) - th1 * math.sin(thm)
    assert W == pytest.approx(f0 * (sig_m * f1 - tau_m * f2), rel=1e-9)
    assert DP == pytest.approx(f0 * (tau_m * f1 + sig_m * f2), rel=1e-9)
    assert T == pytest.approx(R * R * B * tau_m * th1 / 2, rel=1e-9)
    # the exact triangular DP/W form, with theta_m = frac * theta1
    got = db.dp_over_w_triangular(T, W, th1, R, slip=0.0, theta_m="c1c2", c1=frac, c2=0.0)
    assert float(got) == pytest.approx(DP / W, rel=1e-9)
    if frac == 0.5:
        # small-angle form: DP/W ~ (T/(rW))(1 + 5 theta1^2/48) - theta1/2, error O(theta1^3)
        approx = T / (R * W) * (1 + 5 * th1 ** 2 / 48) - th1 / 2
        assert approx == pytest.approx(DP / W, abs=0.05 * th1 ** 3 + 1e-12)


def test_first_order_rigid_limit():
    assert float(db.dp_over_w_first_order(2.0, 40.0, 0.0, R)) == pytest.approx(2.0 / (R * 40.0))


def _samples(seed, soil="sandy_loam", loads=(30.0, 80.0)):
    log, truth = simulate_testbed(soil, seed=seed, loads=loads, slip_range=(0.1, 0.8), rate_hz=20,
                                  duration=30)
    return testbed_samples(log), truth


@pytest.mark.parametrize("soil", ["dry_sand", "clayey_soil"])
def test_corrected_error_within_issue_tolerance_on_held_out_simulation(soil):
    # The chapter's simulation set-up: r = b = 0.1 m, W 30 and 80 N, slip 0.1-0.8, 20 Hz.
    cal_s, _ = _samples(0, soil)
    cal = db.calibrate(cal_s.T, cal_s.W, cal_s.theta1, cal_s.dp, R, B)
    s, _ = _samples(1, soil)
    cmp_ = db.compare(s.T, s.W, s.theta1, s.dp, R, cal)
    assert abs(cmp_.corrected["mean"]) < 0.01
    assert cmp_.corrected["sd"] < 0.03
    assert cmp_.corrected["n"] == s.n
    if soil == "dry_sand":
        # the uncorrected form underestimates DP, as in the chapter, and clearly more
        assert cmp_.first_order["mean"] < -0.01
        assert abs(cmp_.first_order["mean"]) > 3 * abs(cmp_.corrected["mean"])


def test_calibration_recovers_known_constants():
    rng = np.random.default_rng(0)
    T = rng.uniform(0.5, 4, 300)
    W = rng.uniform(20, 120, 300)
    th1 = rng.uniform(0.05, 0.6, 300)
    dpw = 1.02 * T / (R * W) - 0.99 * th1 / 2 - 0.09
    cal = db.calibrate(T, W, th1, dpw * W, R, B)
    assert (cal.k1, cal.k2, cal.k3) == pytest.approx((1.02, 0.99, -0.09), abs=1e-9)


def test_error_percent_as_the_chapter():
    st = db.error_stats(np.array([0.4, 0.38]), np.array([0.5, 0.48]))
    assert st["mean"] == pytest.approx(-0.1)
    assert st["error_percent"] == pytest.approx(100 * 0.1 / 0.49)


def test_calibration_file_round_trip_and_tamper(tmp_path):
    cal = db.calibrate(*(np.random.default_rng(1).uniform(0.1, 1, (4, 50)) * [[3], [100], [0.5], [20]]), R, B)
    p = tmp_path / "cal.json"
    db.save_calibration(cal, p)
    back = db.load_calibration(p)
    assert (back.k1, back.k2, back.k3) == (cal.k1, cal.k2, cal.k3)
    doc = json.loads(p.read_text())
    doc["k1"] = doc["k1"] + 0.1
    p.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="checksum"):
        db.load_calibration(p)
    doc = json.loads(json.dumps(db.calibration_document(cal)))
    doc["version"] = 99
    p.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="version"):
        db.load_calibration(p)
    p.write_text("{not json")
    with pytest.raises(ModelFileError):
        db.load_calibration(p)


from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(key=st.sampled_from(["k1", "k2", "k3", "version", "format", "wheel_radius", "n_samples", "sha256"]),
       value=st.one_of(st.none(), st.integers(-5, 5), st.floats(allow_nan=False, allow_infinity=False),
                       st.text(max_size=5)))
def test_any_edit_of_a_calibration_is_rejected_cleanly(tmp_path_factory, key, value):
    cal = db.calibrate(np.array([1.0, 2, 3, 4, 5]), np.array([50.0, 60, 40, 80, 30]),
                       np.array([0.1, 0.2, 0.3, 0.25, 0.15]), np.array([3.0, 5, 8, 6, 4]), R, B)
    doc = db.calibration_document(cal)
    if doc.get(key) == value:
        return
    doc[key] = value
    p = tmp_path_factory.mktemp("cal") / "c.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError):
        db.load_calibration(p)
