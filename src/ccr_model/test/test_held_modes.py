"""ccr_model.held_modes: the rig's free motion with its tendon displacements held."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_model.constraints import constraints
from ccr_model.held_modes import held_modes
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.tendons import tendons


def test_the_rig_keeps_one_held_mode_moving_neither_loops_nor_tendons(rig, rig_eq) -> None:
    chain, rest = rig, rig_eq.q
    modes = held_modes(chain, rest)
    assert len(modes) == chain.n - chain.n_c - len(chain.actuated) == 1
    m = modes[0]
    assert 3.0 < m.frequency < 7.0 and 0.0 < m.damping_ratio < 0.1
    state = ChainState(chain, rest)
    v = m.shape / np.linalg.norm(m.shape)
    assert np.abs(constraints(chain, state).A @ v).max() < 1e-10  # the loops stay closed
    assert np.abs(tendons(chain, state).dS @ v).max() < 1e-10  # no tendon moves


def test_a_heavier_chain_rings_lower_about_as_the_square_root_of_its_inertia(rig) -> None:
    """Inertia scales mass and weight: the frequency goes as 1/sqrt(scale) but for gravity's
    share of the stiffness (a few per cent here)."""
    chain = rig
    f = {}
    for scale in (0.7, 1.0, 1.5):
        theta = scale * chain.theta_nominal
        q = solve_equilibrium(chain, theta=theta).q
        f[scale] = held_modes(chain, q, theta)[0].frequency
    for scale in (0.7, 1.5):
        assert f[scale] / f[1.0] == pytest.approx(np.sqrt(1.0 / scale), rel=0.03)
    assert f[1.5] < f[1.0] < f[0.7]
