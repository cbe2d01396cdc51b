"""The delay-aware ball estimator: consistency on its own noise model, the fusion of late frames,
and its refusals."""

import numpy as np
import pytest
from scipy.stats import chi2

from butterfly_mj.errors import UserInputError
from butterfly_mj.sensing.ekf import BallEKF

DT = 1e-3


def _plates(k):
    """A plate motion (theta, theta') at control step k: a swing that moves the ball."""
    t = k * DT
    return 0.6 * np.sin(2.0 * t), 1.2 * np.cos(2.0 * t)


def _truth_and_filter(params, geometry, seed, *, delay_steps=8, frame_every=17, steps=2000,
                      sigma=1e-3, psd=0.05, compensate=True):  # fmt: skip
    """A truth propagated by the filter's own step plus its process noise, frames of it with
    the filter's measurement noise; returns (errors (steps, 2), covariances (steps, 3))."""
    rng = np.random.default_rng(seed)
    truth = BallEKF(params, dt=DT, sigma_phi=sigma, accel_psd=psd, geometry=geometry)
    ekf = BallEKF(params, dt=DT, sigma_phi=sigma, accel_psd=psd, geometry=geometry)
    x = np.array([0.3, 0.0])
    ekf.reset(x[0] + rng.normal(0, sigma), 0.0, (sigma**2, 0.0, 1.0))
    x[1] = rng.normal(0, 1.0)  # the prior on phi' is N(0, 1)
    q = psd / DT
    G = np.array([0.5 * DT * DT, DT])
    frames, errors, covs = [], [], []
    for k in range(steps):
        enc0, enc1 = _plates(k), _plates(k + 1)
        x = np.array(truth._step((x[0], x[1], 0.0), enc0, enc1, 0.0)[:2]) + G * rng.normal(
            0, np.sqrt(q)
        )
        ekf.predict(enc0, enc1, 0.0)
        if (k + 1) % frame_every == 0:
            frames.append((k + 1 + delay_steps, k + 1, x[0] + rng.normal(0, sigma)))
        while frames and frames[0][0] <= k + 1:
            _, exposed, phi = frames.pop(0)
            ekf.update(phi, steps_ago=(k + 1 - exposed) if compensate else 0)
        errors.append(x - ekf.x)
        covs.append(ekf.P)
    return np.array(errors), np.array(covs)


def test_the_normalised_estimation_error_is_within_its_chi2_band(params, geometry):
    """NEES averaged over 24 runs at each step: inside the two-sided 95 % band of chi2(2 * 24)/24
    at (about) 95 % of the steps, and its mean near the state dimension 2."""
    runs = 24
    nees = []
    for seed in range(runs):
        e, P = _truth_and_filter(params, geometry, seed, steps=1200)
        det = P[:, 0] * P[:, 2] - P[:, 1] ** 2
        inv = np.stack([P[:, 2], -P[:, 1], P[:, 0]], axis=1) / det[:, None]
        nees.append(
            inv[:, 0] * e[:, 0] ** 2 + 2 * inv[:, 1] * e[:, 0] * e[:, 1] + inv[:, 2] * e[:, 1] ** 2
        )
    mean = np.mean(nees, axis=0)[100:]  # after the first frames
    lo, hi = chi2.ppf([0.025, 0.975], 2 * runs) / runs
    inside = np.mean((mean > lo) & (mean < hi))
    assert inside > 0.85, inside
    assert 1.6 < np.mean(mean) < 2.4


def test_late_frames_fused_at_their_exposure_beat_frames_taken_as_current(params, geometry):
    good, _ = _truth_and_filter(params, geometry, 7, delay_steps=30, compensate=True)
    late, _ = _truth_and_filter(params, geometry, 7, delay_steps=30, compensate=False)
    rms = lambda e: np.sqrt(np.mean(e[200:, 1] ** 2))  # noqa: E731
    assert rms(good) < 0.5 * rms(late)


def test_a_late_update_equals_updating_then_and_predicting_since(params, geometry):
    """Fusing a frame 5 periods late (history, re-propagation) gives what a filter that fused it
    on time and then predicted 5 periods gives."""
    a = BallEKF(params, dt=DT, sigma_phi=1e-3, geometry=geometry)
    b = BallEKF(params, dt=DT, sigma_phi=1e-3, geometry=geometry)
    for f in (a, b):
        f.reset(0.2, 0.5)
    for k in range(20):
        a.predict(_plates(k), _plates(k + 1), 0.001)
        b.predict(_plates(k), _plates(k + 1), 0.001)
    b.update(0.215)
    for k in range(20, 25):
        a.predict(_plates(k), _plates(k + 1), 0.001)
        b.predict(_plates(k), _plates(k + 1), 0.001)
    a.update(0.215, steps_ago=5)
    assert np.allclose(a.x, b.x, rtol=0, atol=1e-14)
    assert np.allclose(a.P, b.P, rtol=1e-12, atol=0)


def test_refusals(params, geometry):
    with pytest.raises(UserInputError, match="sigma_phi"):
        BallEKF(params, dt=DT, sigma_phi=0.0, geometry=geometry)
    f = BallEKF(params, dt=DT, sigma_phi=1e-3, history=4, geometry=geometry)
    f.reset(0.0, 0.0)
    f.predict((0.0, 0.0), (0.0, 0.0), 0.0)
    with pytest.raises(UserInputError, match="older than the history"):
        f.update(0.0, steps_ago=9)


def test_the_bias_state_learns_a_constant_model_error(params, geometry):
    """A plant whose phi'' is the model's plus 0.5 rad/s^2: the three-state filter finds the
    offset and tracks phi' better than the two-state one."""
    truth = BallEKF(params, dt=DT, sigma_phi=1e-4, geometry=geometry)
    plain = BallEKF(params, dt=DT, sigma_phi=1e-4, geometry=geometry)
    biased = BallEKF(params, dt=DT, sigma_phi=1e-4, geometry=geometry, bias_psd=1e-4,
                     bias_sigma=1.0)  # fmt: skip
    rng = np.random.default_rng(1)
    x = (0.3, 0.0, 0.5)
    for f in (plain, biased):
        f.reset(0.3, 0.0)
    err = {"plain": [], "biased": []}
    for k in range(4000):
        x = truth._step(x, _plates(k), _plates(k + 1), 0.0)
        for name, f in (("plain", plain), ("biased", biased)):
            f.predict(_plates(k), _plates(k + 1), 0.0)
            if (k + 1) % 17 == 0:
                f.update(x[0] + rng.normal(0, 1e-4), steps_ago=0)
            err[name].append(f.dphi - x[1])
    assert abs(biased.bias - 0.5) < 0.05
    rms = {n: np.sqrt(np.mean(np.square(e[2000:]))) for n, e in err.items()}
    assert rms["biased"] < 0.5 * rms["plain"]
