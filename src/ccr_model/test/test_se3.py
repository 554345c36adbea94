"""SE(3): exp/log, the tangent operator T(Omega) and its rate, series against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from ccr_model import se3
from ccr_model.fast import se3 as fast_se3

# rotation angles from zero through both series switches to a half turn
ANGLES = [0.0, 1e-12, 1e-8, 1e-5, 0.999e-4, 1.001e-4, 1e-3, 0.1, se3.SERIES_SWITCH * (1 - 1e-9),
          se3.SERIES_SWITCH, se3.SERIES_SWITCH * (1 + 1e-9), 1.0, 2.0, 3.0]
NEAR_PI = [np.pi - 1e-2, np.pi - 1e-3, np.pi - 1.001e-4, np.pi - 0.999e-4, np.pi - 1e-5,
           np.pi - 1e-6, np.pi - 1e-8, np.pi]


def _twist(rng: np.random.Generator, angle: float, v_scale: float = 1.0) -> np.ndarray:
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    return np.concatenate([angle * axis, v_scale * rng.standard_normal(3)])


def test_conventions_ad_Ad_coadjoint(rng: np.random.Generator) -> None:
    xi, eta = rng.standard_normal(6), rng.standard_normal(6)
    # ad_xi eta is the twist of the matrix commutator [xi^, eta^]
    X, H = se3.hat6(xi), se3.hat6(eta)
    np.testing.assert_allclose(se3.ad(xi) @ eta, se3.vee6(X @ H - H @ X), atol=1e-14)
    g = se3.exp_se3(rng.standard_normal(6))
    # Ad_g eta is the twist of g eta^ g^-1
    np.testing.assert_allclose(se3.Ad(g) @ eta, se3.vee6(g @ H @ se3.inv(g)), atol=1e-13)
    np.testing.assert_allclose(se3.Ad_inv(g) @ se3.Ad(g), np.eye(6), atol=1e-13)
    np.testing.assert_allclose(se3.coad(xi), -se3.ad(xi).T, atol=0)
    # Abar(mu) eta = -ad*_eta mu, and Abar is skew
    mu = rng.standard_normal(6)
    np.testing.assert_allclose(se3.abar(mu) @ eta, -se3.coad(eta) @ mu, atol=1e-14)
    np.testing.assert_allclose(se3.abar(mu), -se3.abar(mu).T, atol=0)
    # rotation_rpy [0, -pi/2, 0] points local x along world +z (docs/model.md, the rig's bases)
    R = se3.rpy_to_rotation([0.0, -np.pi / 2, 0.0])
    np.testing.assert_allclose(R[:, 0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(R[:, 2], [-1.0, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("angle", ANGLES + NEAR_PI)
def test_exp_matches_matrix_exponential(angle: float, rng: np.random.Generator) -> None:
    for _ in range(10):
        xi = _twist(rng, angle)
        np.testing.assert_allclose(se3.exp_se3(xi), expm(se3.hat6(xi)), rtol=0, atol=1e-13)


@pytest.mark.parametrize("angle", ANGLES)
def test_log_inverts_exp(angle: float, rng: np.random.Generator) -> None:
    for _ in range(10):
        xi = _twist(rng, angle)
        np.testing.assert_allclose(se3.log_se3(se3.exp_se3(xi)), xi, rtol=0, atol=1e-12)


def _logs() -> list:
    """se3.log_se3 and its compiled twin (the joint error uses it)."""
    return [pytest.param(se3.log_se3, id="se3"), pytest.param(fast_se3.log_se3, id="fast")]


@pytest.mark.parametrize("log", _logs())
def test_log_near_half_turn_is_inverse_of_exp(log, rng: np.random.Generator) -> None:
    """Near pi the axis sign is ambiguous only at pi itself: exp(log(g)) must give g back.

    A rotation 1e-4 short of a half turn is an ordinary rotation; its log must be as accurate
    as anywhere else (an atan2 angle and the symmetric part of R for the axis reach ~1e-15).
    """
    misses = []
    for angle in NEAR_PI:
        worst_g = worst_angle = 0.0
        for _ in range(10):
            g = se3.exp_se3(_twist(rng, angle))
            xi = log(np.ascontiguousarray(g))
            assert np.linalg.norm(xi[:3]) <= np.pi + 1e-12
            worst_g = max(worst_g, float(np.abs(se3.exp_se3(xi) - g).max()))
            worst_angle = max(worst_angle, abs(float(np.linalg.norm(xi[:3])) - angle))
        if worst_g > 1e-12 or worst_angle > 1e-12:
            misses.append(f"pi - {np.pi - angle:.3e}: |exp(log g) - g| {worst_g:.1e}, "
                          f"angle error {worst_angle:.1e}")
    assert not misses, "log is inaccurate near a half turn:\n" + "\n".join(misses)


def _dexp_fd(Omega: np.ndarray, delta: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Body twist of exp((Omega + t delta)^) per unit t, by central differences."""
    gp, gm = se3.exp_se3(Omega + h * delta), se3.exp_se3(Omega - h * delta)
    return se3.vee6(se3.inv(se3.exp_se3(Omega)) @ (gp - gm) / (2 * h))


@pytest.mark.parametrize("angle", [0.0, 1e-6, 0.05, se3.SERIES_SWITCH * 0.999,
                                   se3.SERIES_SWITCH * 1.001, 0.8, 2.0, 3.0])
def test_tangent_against_finite_differences_of_exp(angle: float,
                                                   rng: np.random.Generator) -> None:
    for _ in range(5):
        Omega = _twist(rng, angle, v_scale=0.7)
        T = se3.tangent(Omega)
        for _ in range(3):
            delta = rng.standard_normal(6)
            np.testing.assert_allclose(T @ delta, _dexp_fd(Omega, delta), rtol=0, atol=2e-9)


@pytest.mark.parametrize("angle", [0.0, 0.1, 0.25, 1.0, 2.5])
def test_tangent_equals_its_power_series(angle: float, rng: np.random.Generator) -> None:
    """T = sum_k (-ad_Omega)^k / (k+1)!, summed far past convergence."""
    Omega = _twist(rng, angle, v_scale=0.5)
    a = -se3.ad(Omega)
    term, total, fact = np.eye(6), np.eye(6), 1.0
    for k in range(1, 40):
        term = term @ a
        fact *= k + 1
        total = total + term / fact
    np.testing.assert_allclose(se3.tangent(Omega), total, rtol=0, atol=1e-13)


@pytest.mark.parametrize("angle", [0.0, 1e-5, 0.1, se3.SERIES_SWITCH * 0.999,
                                   se3.SERIES_SWITCH * 1.001, 1.2, 2.9])
def test_tangent_rate_against_finite_differences(angle: float, rng: np.random.Generator) -> None:
    h = 1e-6
    for _ in range(5):
        Omega = _twist(rng, angle, v_scale=0.7)
        Omega_dot = rng.standard_normal(6)
        T, Tdot = se3.tangent_and_rate(Omega, Omega_dot)
        np.testing.assert_allclose(T, se3.tangent(Omega), rtol=0, atol=1e-15)
        fd = (se3.tangent(Omega + h * Omega_dot) - se3.tangent(Omega - h * Omega_dot)) / (2 * h)
        np.testing.assert_allclose(Tdot, fd, rtol=0, atol=1e-8)


def test_series_and_closed_forms_agree_at_the_switch() -> None:
    s = se3.SERIES_SWITCH
    below, above = s * (1 - 1e-13), s * (1 + 1e-13)
    c_lo, d_lo = se3.tangent_coefficients(below)
    c_hi, d_hi = se3.tangent_coefficients(above)
    np.testing.assert_allclose(c_lo, c_hi, rtol=1e-11, atol=0)
    np.testing.assert_allclose(d_lo, d_hi, rtol=1e-9, atol=0)
    # the same comparison for exp and log: one twist evaluated on each side of the switch
    v = np.array([0.3, -0.2, 0.5])
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    g_lo = se3.exp_se3(np.concatenate([below * axis, v]))
    g_hi = se3.exp_se3(np.concatenate([above * axis, v]))
    np.testing.assert_allclose(g_lo, g_hi, rtol=0, atol=1e-13)
    np.testing.assert_allclose(se3.log_se3(g_lo), se3.log_se3(g_hi), rtol=0, atol=1e-12)


@pytest.mark.parametrize("theta", [0.05, 0.2, 0.3, 1.0, 2.5])
def test_tangent_coefficient_rates(theta: float) -> None:
    """d_k = (dc_k/dtheta) / theta, the coefficients dT/dt is built from (5-point stencil)."""
    h = 1e-3
    c = [se3.tangent_coefficients(theta + k * h)[0] for k in (-2, -1, 1, 2)]
    dc = (c[0] - 8 * c[1] + 8 * c[2] - c[3]) / (12 * h)
    _, d = se3.tangent_coefficients(theta)
    np.testing.assert_allclose(d, dc / theta, rtol=1e-6, atol=1e-10)
