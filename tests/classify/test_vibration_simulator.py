"""Known answers of the vibration simulator: spectra per terrain, the speed-scaling of spatial
profiles, the Eq 17 inversion recovering the terrain spectrum, labels and determinism."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from terrainctl.simulate.vibration import TERRAINS, simulate_vibration, terrain_profile
from terrainctl.vibration.features import TICSpec, tic_segments, virtual_input_features
from terrainctl.vibration.model import load_vehicle_model, pioneer3at


def test_profile_spectrum_matches_its_terrain_psd():
    # Welch estimate of a long profile vs the defining S(n) times the patchiness inflation
    # E[exp(2 s g - s^2)] = exp(s^2); 60 averages -> ~13 % standard error per bin, 4 bins pooled.
    dx = 1e-3
    for name in ("sand", "gravel", "asphalt"):
        spec = TERRAINS[name]
        prof = terrain_profile(name, 400.0, dx, np.random.default_rng(3))
        n, p = signal.welch(prof, fs=1 / dx, nperseg=8192)
        for n_c in (5.0, 20.0, 60.0):
            sel = (n > n_c / 1.15) & (n < n_c * 1.15)
            ratio = p[sel].mean() / (spec.psd(n[sel]).mean() * np.exp(spec.patchiness ** 2))
            assert 0.7 < ratio < 1.4, (name, n_c, ratio)


def test_terrain_spectra_differ_by_terrain():
    n = np.array([2.0, 10.0, 40.0])
    assert np.all(TERRAINS["asphalt"].psd(n) < 0.1 * TERRAINS["sand"].psd(n))
    # gravel is rough at short wavelengths, sand at long ones
    assert TERRAINS["gravel"].psd(40.0) > 3 * TERRAINS["sand"].psd(40.0)
    assert TERRAINS["sand"].psd(2.0) > 3 * TERRAINS["gravel"].psd(2.0)


@pytest.mark.parametrize("v1,v2", [(0.3, 0.1), (0.2, 0.7), (1.0, 0.1)])
def test_speed_scaling_of_profile_inputs(v1, v2):
    """One spatial profile traversed at v1 and v2: a sinusoidal component of wavenumber n
    appears at w1 = 2 pi n v1 and w2 = 2 pi n v2, so with r = v1 / v2 the input amplitude
    spectra obey |U1(j r w)| = |U2(j w)| (the paper's Eq 5 with its r = w1 / w2)."""
    dx, fs, dist = 1e-3, 100.0, 20.0
    prof = terrain_profile("gravel", dist + 1, dx, np.random.default_rng(7), n_max=0.45 * fs / max(v1, v2))
    grid = np.arange(prof.size) * dx
    r = v1 / v2
    spectra = []
    for v in (v1, v2):
        t = np.arange(int(round(dist / v * fs))) / fs
        u = np.interp(v * t, grid, prof)
        spectra.append((np.fft.rfftfreq(t.size, 1 / fs), np.abs(np.fft.rfft(u)) / t.size))
    (f1, a1), (f2, a2) = spectra
    w2 = f2[1:200]
    u1_at_rw = np.interp(r * w2, f1, a1)
    u2 = a2[1:200]
    big = u2 > 0.05 * u2.max()
    assert big.sum() > 20
    rel = np.abs(u1_at_rw[big] / u2[big] - 1)
    # sample counts round to whole samples, so the two DFT grids differ by < 1 bin: leakage
    assert np.median(rel) < 0.02 and rel.max() < 0.15, (np.median(rel), rel.max())
    # Outputs do not obey it (Y1(jrw) != Y2(jw)): the vehicle filter is speed-blind.
    g1 = pioneer3at().g1
    y1 = np.abs(g1.response(r * w2)) * u1_at_rw
    y2 = np.abs(g1.response(w2)) * u2
    assert np.median(np.abs(np.log(y1[big] / y2[big]))) > 0.1


def test_virtual_inputs_recover_terrain_spectrum():
    """Eq 17 on noise-free outputs gives X1 = (x_fl + x_rl)/2, whose spatial PSD is
    S(n) exp(s^2) cos^2(pi n L): check where the wheelbase comb is at its maximum (n = k/L)."""
    log, truth = simulate_vibration(["grass"], speed=0.5, duration=400, seed=4, noise_level=0.0)
    spec = TICSpec(segment_m=4.0, window_m=2.0, n_grid=(1.0, 40.0), n_points=200)
    seg = tic_segments(log, spec)
    left, right = virtual_input_features(seg, spec, load_vehicle_model(truth["model"]))
    n = spec.grid()
    L = truth["model"]["wheelbase_m"]
    measured = 10 ** np.mean(np.vstack([left, right]), axis=0)  # geometric mean over segments
    ts = TERRAINS["grass"]
    expected = ts.psd(n) * np.exp(ts.patchiness ** 2) * np.cos(np.pi * n * L) ** 2
    for k in (1, 2, 3):
        i = int(np.argmin(np.abs(n - k / L)))
        # geometric mean of chi^2-like estimates sits below the mean by ~exp(-0.58/dof)
        ratio = measured[i] / expected[i]
        assert 0.5 < ratio < 1.5, (k, ratio)


def test_labels_sides_and_changes():
    log, truth = simulate_vibration(left=["sand", "grass"], right=["asphalt"], speed=0.3, duration=20, seed=1)
    t = log["terrain_l"].t
    assert set(log["terrain_l"].v[t < 9.9]) == {"sand"} and set(log["terrain_l"].v[t > 10.1]) == {"grass"}
    assert set(log["terrain_r"].v) == {"asphalt"}
    assert set(log["terrain"].v) == {"mixed"}
    assert [(iv["left"], iv["right"]) for iv in truth["terrain_intervals"]] == [("sand", "asphalt"), ("grass", "asphalt")]
    np.testing.assert_array_equal(log["gyro_x"].v, log["roll_rate"].v)
    assert abs(np.mean(log["accel_z"].v) - 9.80665) < 0.05


def test_rougher_terrain_shakes_more_and_same_seed_same_signal():
    a, _ = simulate_vibration(["asphalt"], speed=0.3, duration=30, seed=5)
    g, _ = simulate_vibration(["gravel"], speed=0.3, duration=30, seed=5)
    g2, _ = simulate_vibration(["gravel"], speed=0.3, duration=30, seed=5)
    assert np.std(g["accel_z"].v) > 5 * np.std(a["accel_z"].v)
    np.testing.assert_array_equal(g["pitch_rate"].v, g2["pitch_rate"].v)


def test_rear_wheels_see_the_front_profile_delayed():
    """Pitch from Eq 12 is G2 (x1 + x2 - x3 - x4) = G2 (x_f - x_f(t - L/v)) summed over sides:
    its input vanishes at spatial frequencies n = k / L, so pitch-rate power dips there."""
    log, truth = simulate_vibration(["gravel"], speed=0.5, duration=300, seed=6, noise_level=0.0)
    L = truth["model"]["wheelbase_m"]
    f, p = signal.welch(log["pitch_rate"].v, fs=100.0, nperseg=2048)
    n = f / 0.5
    dip = p[np.argmin(np.abs(n - 1 / L))]
    peak = p[np.argmin(np.abs(n - 0.5 / L))]
    assert dip < 0.1 * peak


def test_eq17_closed_form_equals_the_2x2_inverse():
    from terrainctl.vibration.model import virtual_input_spectra
    m = pioneer3at()
    f = np.array([0.3, 2.0, 11.0, 40.0])
    rng = np.random.default_rng(0)
    y = rng.normal(size=4) + 1j * rng.normal(size=4)
    w = rng.normal(size=4) + 1j * rng.normal(size=4)
    left, right = virtual_input_spectra(m, f, y, w)
    g1, g3 = m.g1.response(f), m.g3.response(f)
    for k in range(f.size):
        A = np.array([[2 * g1[k], 2 * g1[k]], [2 * g3[k], -2 * g3[k]]])
        x = np.linalg.solve(A, np.array([y[k], w[k]]))
        np.testing.assert_allclose([left[k], right[k]], x, rtol=1e-12)
