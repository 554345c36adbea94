"""The paper's rig (config/ccr_two_arm.yaml): its zero-tension equilibrium against an independent
planar elastica shooting solution, the internal forces, and the tendon directions.

The geometry (bases 0.629 m apart, vertical clamps, rod collinear with both tips) is what the
model implements. Its exact elastica (below) puts the midpoint at 0.3509 m, and so does the model:
19 mm above the paper's reference centre c_z = 0.3323 m, and not the flatter arch with a midpoint
at 0.3344 m that a rough estimate gives (docs/rig_geometry.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from ccr_model.chain import ClosedChain
from ccr_model.state import ChainState
from ccr_model.statics import Equilibrium, solve_equilibrium
from ccr_model.task import task

SPAN = 0.629


@dataclass
class Elastica:
    """Left half of the symmetric arch; n = force of the distal part on the proximal part."""

    H: float  # horizontal internal force (constant), N; > 0: the rod pulls arm1's tip toward +x
    base_moment: float  # moment at arm1's base about +y, N m
    tip: np.ndarray  # (x, z) of arm1's tip
    tip_angle: float  # tangent angle from vertical at arm1's tip, rad
    tip_moment: float  # moment of the rod on arm1's tip about +y, N m
    midpoint: np.ndarray  # (x, z) of the arch's apex


def _props(chain: ClosedChain, name: str) -> tuple[float, float, float]:
    b = chain.bodies[chain.body_index(name)]
    return (b.youngs_modulus * b.section.inertia,
            b.density * b.section.area * float(np.linalg.norm(chain.gravity)), b.length)


def shoot_arch(EI_a: float, w_a: float, L_a: float, EI_r: float, w_r: float, L_r: float,
               span: float) -> Elastica:
    """Planar inextensible elastica: arm (vertical clamp at x = 0) then half the rod to the apex.

    State (x, z, phi, m): phi from the vertical toward +x, m = EI phi' (about +y). Equilibrium:
    n' = (0, w), m' = sin(phi) n_z - cos(phi) n_x. By symmetry the apex has phi = pi/2 and no
    vertical force, so n_z(0) = -(w_a L_a + w_r L_r / 2); unknowns H = n_x and m(0), found by
    shooting on phi(apex) = pi/2 and x(apex) = span / 2.
    """
    W = w_a * L_a + w_r * L_r / 2

    def rhs(EI: float, w: float, s0: float, nz0: float, H: float):
        def f(s: float, y: np.ndarray) -> list[float]:
            _, _, phi, m = y
            return [np.sin(phi), np.cos(phi), m / EI,
                    np.sin(phi) * (nz0 + w * (s - s0)) - np.cos(phi) * H]
        return f

    def run(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        H, m0 = p
        arm = solve_ivp(rhs(EI_a, w_a, 0.0, -W, H), (0.0, L_a), [0.0, 0.0, 0.0, m0],
                        rtol=1e-12, atol=1e-14).y[:, -1]
        rod = solve_ivp(rhs(EI_r, w_r, L_a, -W + w_a * L_a, H), (L_a, L_a + L_r / 2), arm,
                        rtol=1e-12, atol=1e-14).y[:, -1]
        return arm, rod

    def residual(p: np.ndarray) -> list[float]:
        _, apex = run(p)
        return [apex[2] - np.pi / 2, apex[0] - span / 2]

    p, info, ok, msg = fsolve(residual, [0.3, 0.2], xtol=1e-13, full_output=True)
    assert ok == 1, msg
    arm, apex = run(p)
    assert np.abs(residual(p)).max() < 1e-10
    return Elastica(float(p[0]), float(p[1]), arm[:2], float(arm[2]), float(arm[3]), apex[:2])


@pytest.fixture(scope="module")
def elastica(rig: ClosedChain) -> Elastica:
    return shoot_arch(*_props(rig, "arm1"), *_props(rig, "rod"), SPAN)


def test_rig_parameters_are_the_papers(rig: ClosedChain) -> None:
    """Table I as read in docs/rig_geometry.md, and the shape the controller relies on."""
    EI_a, w_a, L_a = _props(rig, "arm1")
    EI_r, w_r, L_r = _props(rig, "rod")
    assert (EI_a, w_a, L_a) == pytest.approx((0.0618, 0.9815, 0.4), rel=1e-3)
    assert (EI_r, w_r, L_r) == pytest.approx((0.0161, 0.1272, 0.22), rel=1e-3)
    assert _props(rig, "arm2") == _props(rig, "arm1")
    assert (rig.n, rig.n_c, rig.n_theta) == (16, 12, 12)
    assert [t.name for t in rig.tendons] == ["u1", "u2", "u3", "u4"]
    assert [rig.tendons[i].name for i in rig.actuated] == ["u1", "u2", "u3"]
    for t in rig.tendons:
        assert float(np.hypot(*t.offset)) == pytest.approx(0.0018)
    kin = ChainState(rig, np.zeros(rig.n))
    np.testing.assert_allclose(kin.bodies[1].base.g[:3, 3], [SPAN, 0.0, 0.0], atol=1e-15)
    for i in (0, 1):  # both arms point up
        np.testing.assert_allclose(kin.bodies[i].base.g[:3, 0], [0.0, 0.0, 1.0], atol=1e-15)


def test_shooting_solution_is_the_symmetric_arch(elastica: Elastica) -> None:
    """The reference itself: the elastica column of docs/rig_geometry.md."""
    assert elastica.midpoint == pytest.approx([0.3145, 0.35086], abs=2e-5)
    assert elastica.tip == pytest.approx([0.2102, 0.3209], abs=1e-4)
    assert np.degrees(elastica.tip_angle) == pytest.approx(57.24, abs=0.02)
    assert elastica.H == pytest.approx(0.3311, abs=2e-4)
    assert elastica.base_moment / 0.0618359682 == pytest.approx(3.725, abs=2e-3)  # 1/m
    # not the flatter arch of a rough estimate (midpoint 0.3344 m, tip tangent 69 deg, H 0.21 N)
    assert elastica.midpoint[1] - 0.3344 > 0.015


def test_rig_equilibrium_matches_the_elastica(rig: ClosedChain, rig_eq: Equilibrium,
                                              elastica: Elastica) -> None:
    assert rig_eq.residual < 1e-8
    kin = ChainState(rig, rig_eq.q)
    mid = task(rig, kin).x
    np.testing.assert_allclose(mid[[0, 2]], elastica.midpoint, rtol=0, atol=1e-3)
    # x and y of the paper's reference centre hold; its z (0.3323 m) does not (see above)
    np.testing.assert_allclose(mid[:2], [0.3146, 0.0], rtol=0, atol=5e-3)
    tip1 = kin.bodies[0].tip.g[:3, 3]
    tip2 = kin.bodies[1].tip.g[:3, 3]
    np.testing.assert_allclose(tip1[[0, 2]], elastica.tip, rtol=0, atol=1e-3)
    np.testing.assert_allclose(tip2[[0, 2]], [SPAN - elastica.tip[0], elastica.tip[1]], rtol=0,
                               atol=1e-3)
    assert abs(tip1[1]) < 1e-9 and abs(tip2[1]) < 1e-9 and abs(mid[1]) < 1e-9
    tangent = kin.bodies[0].tip.g[:3, 0]
    assert np.arctan2(tangent[0], tangent[2]) == pytest.approx(elastica.tip_angle, abs=0.01)
    # the rod's ends sit on the tips (the loops are closed)
    np.testing.assert_allclose(kin.bodies[2].base.g[:3, 3], tip1, atol=1e-9)
    np.testing.assert_allclose(kin.bodies[2].tip.g[:3, 3], tip2, atol=1e-9)


def _tip_wrench_world(rig: ClosedChain, kin, lam: np.ndarray, j: int) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """Moment and force of joint j on its side-a end (an arm tip), in world axes."""
    joint = rig.joints[j]
    R = (kin.end_state(joint.a).g @ joint.offset)[:3, :3]
    w = lam[6 * j:6 * j + 6]
    return R @ w[:3], R @ w[3:]


def test_rig_internal_forces_from_the_multipliers(rig: ClosedChain, rig_eq: Equilibrium,
                                                  elastica: Elastica) -> None:
    """The rod pulls each arm tip toward the other with the arch's horizontal force H, carries
    half its own weight into each tip, and bends each tip with the arch's moment there."""
    kin = ChainState(rig, rig_eq.q)
    _, w_r, L_r = _props(rig, "rod")
    M1, F1 = _tip_wrench_world(rig, kin, rig_eq.multipliers, 0)
    M2, F2 = _tip_wrench_world(rig, kin, rig_eq.multipliers, 1)
    # the paper's coarse basis (linear curvature) is 0.85 % stiff here; order 5 gives 0.01 %
    assert F1[0] == pytest.approx(elastica.H, rel=0.015)
    assert F2[0] == pytest.approx(-elastica.H, rel=0.015)
    assert F1[2] == pytest.approx(-w_r * L_r / 2, rel=1e-6)  # exact: statics of the rod
    assert F2[2] == pytest.approx(-w_r * L_r / 2, rel=1e-6)
    assert M1[1] == pytest.approx(elastica.tip_moment, rel=0.01)
    assert M2[1] == pytest.approx(-elastica.tip_moment, rel=0.01)
    for v in (M1[[0, 2]], M2[[0, 2]], F1[[1]], F2[[1]]):
        np.testing.assert_allclose(v, 0.0, atol=1e-9)


def test_finer_basis_converges_to_the_elastica(rig_dict, chain_from, elastica: Elastica) -> None:
    """With order-5 arms and an order-3 rod (12 Gauss points) the model is the elastica."""
    data = {**rig_dict, "tendons": [], "bodies": []}
    for b in rig_dict["bodies"]:
        order = 3 if b["name"] == "rod" else 5
        data["bodies"].append({**b, "strain": {"modes": ["ky", "kz"], "order": order},
                               "quadrature_points": 12})
    chain = chain_from(data)
    eq = solve_equilibrium(chain)
    kin = ChainState(chain, eq.q)
    np.testing.assert_allclose(task(chain, kin).x[[0, 2]], elastica.midpoint, atol=5e-5)
    np.testing.assert_allclose(kin.bodies[0].tip.g[[0, 2], 3], elastica.tip, atol=5e-5)
    _, F1 = _tip_wrench_world(chain, kin, eq.multipliers, 0)
    assert F1[0] == pytest.approx(elastica.H, rel=1e-3)


def test_rig_tendon_directions(rig_dict, chain_from) -> None:
    """u1 bends arm1 toward arm2 (+x), u2 toward +y, u3 bends arm2 toward arm1 (-x); u4 (the
    unactuated pair of arm2) bends it toward -y (its local y is the world's -y). Each arm alone,
    no gravity, 0.5 N."""
    expected = {"u1": ("arm1", 0), "u2": ("arm1", 1), "u3": ("arm2", 0), "u4": ("arm2", 1)}
    sign = {"u1": 1.0, "u2": 1.0, "u3": -1.0, "u4": -1.0}
    for name, (arm, axis) in expected.items():
        body = next(b for b in rig_dict["bodies"] if b["name"] == arm)
        tendon = {**next(t for t in rig_dict["tendons"] if t["name"] == name), "actuated": True}
        chain = chain_from({"gravity": [0.0, 0.0, 0.0], "bodies": [body], "tendons": [tendon]})
        eq = solve_equilibrium(chain, np.array([0.5]))
        kin0 = ChainState(chain, np.zeros(chain.n))
        d = ChainState(chain, eq.q).bodies[0].tip.g[:3, 3] - kin0.bodies[0].tip.g[:3, 3]
        assert sign[name] * d[axis] > 1e-3, (name, d)
        assert abs(d[1 - axis]) < 1e-9, (name, d)
