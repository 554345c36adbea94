"""Statics against beam theory: cantilevers (self-weight, tendon, large-deflection elastica) and a
clamped-clamped rod closed by two fixed joints, with its reactions read from the multipliers."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.tendons import tendons

VERTICAL = {"position": [0.0, 0.0, 0.0], "rotation_rpy": [0.0, -np.pi / 2, 0.0]}  # local x = +z


def _props(chain, i: int = 0) -> tuple[float, float, float]:
    """w (N/m), EI (N m^2), L (m) of body i."""
    b = chain.bodies[i]
    g = float(np.linalg.norm(chain.gravity))
    return b.density * b.section.area * g, b.youngs_modulus * b.section.inertia, b.length


def _tip(chain, q: np.ndarray) -> np.ndarray:
    return ChainState(chain, q).bodies[0].tip.g


def test_cantilever_small_self_weight_deflection(make_beam, chain_from) -> None:
    """Horizontal steel cantilever, 1 m: tip deflection w L^4 / (8 E I), slope w L^3 / (6 E I)."""
    chain = chain_from({"gravity": [0.0, 0.0, -9.81], "bodies": [make_beam(order=2)]})
    eq = solve_equilibrium(chain)
    w, EI, L = _props(chain)
    g = _tip(chain, eq.q)
    delta = w * L**4 / (8 * EI)
    assert delta / L < 3e-3  # small deflection: geometric terms below 1e-5 relative
    assert -g[2, 3] == pytest.approx(delta, rel=1e-4)
    assert np.arctan2(-g[2, 0], g[0, 0]) == pytest.approx(w * L**3 / (6 * EI), rel=1e-4)
    assert abs(g[1, 3]) < 1e-12 and eq.residual < 1e-9
    assert len(eq.multipliers) == 0


@pytest.mark.parametrize(("offset", "direction"), [
    ((0.0, -0.0018), (1.0, 0.0)),   # local z = world -x: a tendon at -z bends toward +x
    ((0.0018, 0.0), (0.0, 1.0)),    # local y = world y
])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_cantilever_under_tendon_is_an_exact_arc(offset, direction, sign, make_beam,
                                                 chain_from) -> None:
    """A straight tendon at offset r gives constant curvature kappa = T r / (E I) toward it;
    a negative tension pulls the antagonist of the pair and bends the other way."""
    body = make_beam(length=0.4, radius=0.0009, youngs_modulus=120e9, modes=("ky", "kz"),
                     order=2, base=VERTICAL)
    chain = chain_from({"gravity": [0.0, 0.0, 0.0], "bodies": [body],
                        "tendons": [{"name": "u1", "body": "beam", "offset": list(offset)}]})
    _, EI, L = _props(chain)
    r = float(np.hypot(*offset))
    T = 1.2 * EI / (r * L)  # kappa L = 1.2 rad: far from small deflection
    eq = solve_equilibrium(chain, np.array([sign * T]))
    kappa = abs(T) * r / EI
    g = _tip(chain, eq.q)
    lateral = sign * (1.0 - np.cos(kappa * L)) / kappa
    np.testing.assert_allclose(g[:3, 3], [lateral * direction[0], lateral * direction[1],
                                          np.sin(kappa * L) / kappa], rtol=0, atol=1e-10)
    # the tip has turned by kappa L toward the tendon
    tilt = np.arccos(np.clip(g[2, 0], -1.0, 1.0))
    assert tilt == pytest.approx(kappa * L, rel=1e-8)
    # the curvature is constant along the body (to the solver tolerance, 1e-9)
    b = chain.bodies[0]
    curv = np.array([b.basis(X) @ eq.q for X in np.linspace(0.0, L, 5)])
    np.testing.assert_allclose(np.linalg.norm(curv[:, 1:3], axis=1), kappa, rtol=1e-8)
    # the tendon is pulled in by r kappa L (the pulling side of the pair)
    S, _ = tendons(chain, ChainState(chain, eq.q))
    assert S[0] == pytest.approx(sign * r * kappa * L, rel=1e-8)


@pytest.mark.parametrize(("beta", "order", "ref"), [
    (10.0, 3, (0.70020, 0.34365, 1.05264)),
    (1.0, 2, (0.12347, 0.00875, 0.16512)),
])
def test_cantilever_large_self_weight_deflection_matches_the_elastica(beta, order, ref,
                                                                      make_beam,
                                                                      chain_from) -> None:
    """beta = w L^3 / (E I): tip vertical drop, horizontal shortening (per L) and slope (rad)."""
    L, radius, rho = 0.5, 0.001, 7800.0
    w = rho * np.pi * radius**2 * 9.81
    E = w * L**3 / (beta * np.pi * radius**4 / 4)
    chain = chain_from({"gravity": [0.0, 0.0, -9.81],
                        "bodies": [make_beam(length=L, radius=radius, density=rho,
                                             youngs_modulus=E, order=order)]})
    w_c, EI_c, _ = _props(chain)
    assert w_c * L**3 / EI_c == pytest.approx(beta, rel=1e-12)
    eq = solve_equilibrium(chain)
    g = _tip(chain, eq.q)
    drop, shortening = -g[2, 3] / L, (L - g[0, 3]) / L
    slope = np.arctan2(-g[2, 0], g[0, 0])
    assert drop == pytest.approx(ref[0], rel=0.01)
    assert shortening == pytest.approx(ref[1], rel=0.01)
    assert slope == pytest.approx(ref[2], rel=0.01)


def test_clamped_clamped_rod_deflection_and_reactions(clamped_clamped, chain_from) -> None:
    """Midspan deflection w L^4 / (384 E I); reactions from the multipliers.

    Multiplier j is the wrench [moment; force] that joint j applies to side a's end, in the frame
    of side b (A^T lambda enters the force balance). Frames are the world's up to ~1e-4 rad here.
    World joint (on the right tip): shear +w L / 2 (up, +z) and the clamping moment +w L^2 / 12
    about +y (it turns the tip's tangent from the upward slope a free end would take back to
    level). Midspan joint (on the left half's tip): no shear and -w L^2 / 24 about +y, from the
    left half's moment balance about the wall: -w L^2/12 + (w L/2)(L/4) + M = 0.
    """
    L = 1.0
    chain = chain_from(clamped_clamped(L, 9.81))
    assert (chain.n, chain.n_c) == (30, 12)
    eq = solve_equilibrium(chain)
    w, EI, _ = _props(chain)
    kin = ChainState(chain, eq.q)
    mid = kin.bodies[0].tip.g[:3, 3]
    delta = w * L**4 / (384 * EI)
    assert mid[0] == pytest.approx(L / 2, abs=1e-9)
    assert -mid[2] == pytest.approx(delta, rel=0.01)
    assert -mid[2] == pytest.approx(delta, rel=1e-4)  # the order-2 halves are exact here
    lam_mid, lam_wall = eq.multipliers[:6], eq.multipliers[6:]
    np.testing.assert_allclose(lam_wall[[1, 5]], [w * L**2 / 12, w * L / 2], rtol=1e-3)
    np.testing.assert_allclose(lam_mid[1], -w * L**2 / 24, rtol=1e-3)
    assert abs(lam_mid[5]) < 1e-6 * w * L  # no shear at midspan (symmetry)
    # out of plane: nothing
    for lam in (lam_mid, lam_wall):
        np.testing.assert_allclose(lam[[0, 2, 4]], 0.0, atol=1e-9)
    # the small axial tension is the membrane force of the sag: EA/(2L) int w'^2 dx
    b = chain.bodies[0]
    EA = b.youngs_modulus * b.section.area
    membrane = EA / (2 * L) * 4 * (w / (24 * EI)) ** 2 * L**7 / 210
    assert lam_mid[3] == pytest.approx(membrane, rel=0.02)
    assert lam_wall[3] == pytest.approx(membrane, rel=0.02)


def test_equilibrium_rejects_wrong_tension_count(rig) -> None:
    with pytest.raises(ValueError, match="expected 3 tensions"):
        solve_equilibrium(rig, np.zeros(4))


def test_unreachable_clamp_raises_a_clear_error(make_beam, chain_from) -> None:
    """An inextensible 1 m beam clamped to the world 2 m away cannot be in equilibrium."""
    from ccr_model.statics import EquilibriumError

    data = {"gravity": [0.0, 0.0, -9.81], "bodies": [make_beam(modes=("kx", "ky", "kz"), order=1)],
            "joints": [{"type": "fixed", "a": "beam:tip", "b": "world",
                        "position": [2.0, 0.0, 0.0]}]}
    with pytest.raises(EquilibriumError, match="did not converge|stalled"):
        solve_equilibrium(chain_from(data))
