"""The gyro rate at the (slower) current stamps: the time average over each current period,
free of the one-sided windows that stamps on the gyro grid used to get by rounding."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from terrainctl.log import Channel, Pairing
from terrainctl.mcr.samples import _rate_at

# (gyro Hz, current Hz) pairs whose current period is a whole number of gyro periods, so that
# with phase 0 every window edge falls on a gyro stamp: the case rounding used to break.
RATES = [(100.0, 25.0), (100.0, 20.0), (100.0, 10.0), (200.0, 50.0), (50.0, 10.0), (400.0, 100.0)]


def _stamps(rate: float, t0: float, span: float) -> np.ndarray:
    # k / rate, the way a simulator or a log at a fixed rate writes them (not t0 + k * dt)
    return (np.arange(round(span * rate) + 1) + round(t0 * rate)) / rate


@settings(max_examples=150, deadline=None)
@given(rates=st.sampled_from(RATES), on_grid=st.booleans(), phase=st.floats(0.0, 1.0),
       t0=st.floats(0.0, 5e4), a=st.floats(-2.0, 2.0), b=st.floats(-3.0, 3.0))
def test_a_ramp_averages_to_its_centre_value(rates, on_grid, phase, t0, a, b):
    gyro_hz, cur_hz = rates
    tg = _stamps(gyro_hz, t0, 4.0)
    tc = _stamps(cur_hz, t0 + 0.5, 3.0)
    if not on_grid:
        tc = tc + phase / gyro_hz
    t_mid = tg[tg.size // 2]
    gyro = Channel("omega", "rad/s", tg, a + b * (tg - t_mid), "")
    got = _rate_at(gyro, tc)
    want = a + b * (tc - t_mid)
    # the average of a straight line over a centred window is its centre value exactly; a
    # one-sided window is off by b / (2 gyro_hz) (0.015 rad/s at b = 3 rad/s^2, 100 Hz)
    tol = 1e-9 * (1.0 + abs(b) * (t0 + 4.0))
    assert np.all(np.abs(got - want) <= tol), float(np.max(np.abs(got - want)))


@settings(max_examples=60, deadline=None)
@given(rates=st.sampled_from(RATES), freq=st.floats(0.1, 2.0), amp=st.floats(0.1, 1.5),
       phase=st.floats(0.0, 1.0))
def test_a_sinusoid_gets_the_box_filtered_value(rates, freq, amp, phase):
    gyro_hz, cur_hz = rates
    tg = _stamps(gyro_hz, 0.0, 12.0)
    tc = _stamps(cur_hz, 1.0, 10.0) + phase / gyro_hz
    w = 2.0 * math.pi * freq
    gyro = Channel("omega", "rad/s", tg, amp * np.sin(w * tg), "")
    got = _rate_at(gyro, tc)
    h = 1.0 / cur_hz
    # mean of A sin(w t) over [tc - h/2, tc + h/2] = A sin(w tc) sinc(w h / 2)
    want = amp * np.sin(w * tc) * math.sin(w * h / 2) / (w * h / 2)
    # trapezoid rule on the gyro samples: error <= dt^2 / 12 max|f''| = dt^2 A w^2 / 12
    tol = (1.0 / gyro_hz) ** 2 * amp * w * w / 12.0 + 1e-12
    assert np.all(np.abs(got - want) <= tol)


@settings(max_examples=60, deadline=None)
@given(rates=st.sampled_from(RATES), seed=st.integers(0, 2**31 - 1))
def test_the_average_is_continuous_in_the_stamps(rates, seed):
    """Moving every stamp by a rounding error moves the average by a rounding error: no window
    gains or loses a sample."""
    gyro_hz, cur_hz = rates
    rng = np.random.default_rng(seed)
    tg = _stamps(gyro_hz, 0.0, 6.0)
    gyro = Channel("omega", "rad/s", tg, rng.normal(0.0, 1.0, tg.size), "")
    tc = _stamps(cur_hz, 1.0, 4.0)
    eps = 1e-9 / gyro_hz
    lo, mid, hi = (_rate_at(gyro, tc + d) for d in (-eps, 0.0, eps))
    # |d mean / d t| <= 2 max|v| / h for a window of length h
    bound = 2.0 * np.max(np.abs(gyro.v)) * cur_hz * eps + 1e-12
    assert np.all(np.abs(lo - mid) <= bound) and np.all(np.abs(hi - mid) <= bound)


def test_gaps_and_nan_samples_are_left_out_of_the_window():
    tg = np.arange(0.0, 10.0, 0.01)
    v = np.full(tg.size, 1.0)
    v[400] = np.nan                                # one non-finite sample (t = 4 s)
    keep = ~((tg > 6.0) & (tg < 6.5))              # a 0.5 s gap in the topic
    gyro = Channel("omega", "rad/s", tg[keep], np.where(tg[keep] > 6.4, 3.0, v[keep]), "")
    tc = np.arange(1.0, 9.0, 0.05)
    got = _rate_at(gyro, tc)
    near_nan = np.abs(tc - 4.0) < 0.5
    assert np.allclose(got[(tc < 5.9) & ~near_nan], 1.0)
    assert np.all(np.isfinite(got[near_nan])) and np.allclose(got[near_nan], 1.0)
    # stamps inside the gap have no rate; those just after it average only what follows it
    assert np.all(np.isnan(got[(tc > 6.02) & (tc < 6.48)]))
    assert np.allclose(got[(tc > 6.53) & (tc < 8.9)], 3.0)


def test_slow_gyro_is_interpolated():
    tg = np.arange(0.0, 10.0, 0.1)
    gyro = Channel("omega", "rad/s", tg, 0.5 * tg, "")
    tc = np.arange(1.0, 9.0, 0.05)
    assert np.allclose(_rate_at(gyro, tc), 0.5 * tc)


@settings(max_examples=60, deadline=None)
@given(rates=st.sampled_from(RATES), freq=st.floats(0.1, 2.0), width=st.floats(0.02, 0.5),
       delay=st.floats(-0.3, 0.3), phase=st.floats(0.0, 1.0))
def test_a_window_of_given_length_and_delay_gets_its_box_filtered_value(rates, freq, width,
                                                                        delay, phase):
    gyro_hz, cur_hz = rates
    tg = _stamps(gyro_hz, 0.0, 12.0)
    tc = _stamps(cur_hz, 2.0, 8.0) + phase / gyro_hz
    w = 2.0 * math.pi * freq
    gyro = Channel("omega", "rad/s", tg, np.sin(w * tg), "")
    got = _rate_at(gyro, tc, Pairing(width, delay))
    # mean of sin over [tc - delay - L/2, tc - delay + L/2] = sin(w (tc - delay)) sinc(w L / 2)
    want = np.sin(w * (tc - delay)) * math.sin(w * width / 2) / (w * width / 2)
    # the linear interpolant is within dt^2 / 8 max|f''| of the signal everywhere, so is its
    # mean over any window (edges inside a gyro interval included)
    tol = (1.0 / gyro_hz) ** 2 * w * w / 8.0 + 1e-12
    assert np.all(np.abs(got - want) <= tol)


def test_instant_pairing_interpolates_at_the_delayed_stamp():
    tg = _stamps(100.0, 0.0, 10.0)
    gyro = Channel("omega", "rad/s", tg, np.sin(1.3 * tg), "")
    tc = _stamps(6.5, 1.0, 8.0)
    for pairing in (Pairing("instant", 0.0), Pairing(0.0, 0.0), Pairing("instant", 0.12)):
        want = np.interp(tc - pairing.delay, tg, np.sin(1.3 * tg))
        np.testing.assert_allclose(_rate_at(gyro, tc, pairing), want, atol=1e-12)
    # the period window at 6.5 Hz is not the instant: a 1.3 rad/s sinusoid loses 0.07 %
    # of its amplitude (sinc(1.3 h / 2), h = 1/6.5 s), far above the 1e-12 above
    period = _rate_at(gyro, tc, Pairing("period", 0.0))
    assert np.max(np.abs(period - np.sin(1.3 * tc))) > 1e-4
