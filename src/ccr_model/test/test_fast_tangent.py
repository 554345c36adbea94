"""The compiled tangent operator's blocks (fast.se3.tangent_blocks) against se3's T and dT/dt."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_model import se3
from ccr_model.fast import se3 as fast_se3

# through both series switches of the coefficients to a half turn
ANGLES = [0.0, 1e-12, 1e-6, 0.999e-4, 1.001e-4, 1e-2, se3.SERIES_SWITCH * (1 - 1e-9),
          se3.SERIES_SWITCH * (1 + 1e-9), 0.7, 2.0, np.pi - 1e-4, np.pi]


def _blocks(Omega: np.ndarray, Omega_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """T and dT/dt assembled from the blocks, applied to the identity by tangent_apply."""
    c, d, Tb = np.empty(4), np.empty(4), np.empty((4, 3, 3))
    fast_se3.tangent_blocks(Omega, Omega_dot, c, d, Tb)
    T, Td = np.empty((6, 6)), np.empty((6, 6))
    fast_se3.tangent_apply(Tb[0], Tb[1], np.eye(6), 6, T)
    fast_se3.tangent_apply(Tb[2], Tb[3], np.eye(6), 6, Td)
    return T, Td


@pytest.mark.parametrize("angle", ANGLES)
def test_tangent_blocks_equal_se3(angle: float, rng: np.random.Generator) -> None:
    for _ in range(4):
        axis = rng.standard_normal(3)
        Omega = np.concatenate([angle * axis / np.linalg.norm(axis), rng.standard_normal(3)])
        Omega_dot = rng.standard_normal(6)
        T_ref, Td_ref = se3.tangent_and_rate(Omega, Omega_dot)
        T, Td = _blocks(Omega, Omega_dot)
        np.testing.assert_allclose(T, T_ref, rtol=0, atol=1e-14)
        np.testing.assert_allclose(Td, Td_ref, rtol=0, atol=1e-13)
        # the structure the blocks rely on: no angular part from the linear one
        assert not np.any(T[:3, 3:]) and not np.any(Td[:3, 3:])


def test_tangent_apply_touches_only_the_first_m_columns(rng: np.random.Generator) -> None:
    Tb = rng.standard_normal((2, 3, 3))
    X = rng.standard_normal((6, 5))
    out = np.full((6, 5), 7.0)
    fast_se3.tangent_apply(Tb[0], Tb[1], X, 3, out)
    T = np.block([[Tb[0], np.zeros((3, 3))], [Tb[1], Tb[0]]])
    np.testing.assert_allclose(out[:, :3], T @ X[:, :3], rtol=0, atol=1e-14)
    assert np.all(out[:, 3:] == 7.0)
