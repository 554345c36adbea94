"""The control law (Eqs. (43) and (46)) in its three modes against hand-checked values."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller.adaptation import PAPER
from ccr_controller.gains import Gains
from ccr_controller.law import ControllerFaultError, ProjectedController
from ccr_controller.reference import ReferenceSample
from ccr_model import config
from ccr_model.constraints import constraints, projector
from ccr_model.dynamics import coriolis_matrix, gravity_force, mass_matrix, regressor
from ccr_model.state import ChainState
from ccr_model.task import task
from ccr_model.tendons import tendon_map

L, RADIUS, RHO, E, ETA, G, R_T = 0.2, 0.001, 7800.0, 2.0e11, 1.0e7, 9.81, 0.002


@pytest.fixture(scope="module")
def cantilever():
    """One horizontal rod, clamped at the origin, constant curvature ky (n = 1, no loops).

    By hand: tip x = (L, 0, 0); dz_tip/dkappa = -L^2/2; K = E I L; D = eta I L;
    F_g = rho A g L^3 / 6; M = rho A L^5/20 + rho J_y L^3/3; a tendon at +z offset r gives
    B = -r L (pulling bends the rod up, toward the tendon).
    """
    d = {"gravity": [0, 0, -G],
         "bodies": [{"name": "rod", "length": L, "radius": RADIUS, "density": RHO,
                     "youngs_modulus": E, "poisson_ratio": 0.3, "damping": ETA,
                     "strain": {"modes": ["ky"], "order": 0}, "quadrature_points": 5,
                     "base": {"position": [0, 0, 0], "rotation_rpy": [0, 0, 0]}}],
         "tendons": [{"name": "u1", "body": "rod", "offset": [0.0, R_T]}],
         "task_point": {"body": "rod", "X": L}}
    return config.system_from_dict(d)


def _sample(x: list[float]) -> ReferenceSample:
    return ReferenceSample(np.array(x), np.zeros(3), np.zeros(3))


def _controller(chain, mode: str, ks: float = 1e-4, gamma: float = 1.0, bound: float = 20.0):
    """The paper's law (eq. 46): the hand-checked values below are its."""
    gains = Gains.make([1.0, 1.0, 50.0], ks, gamma, chain.n, chain.n_theta)
    return ProjectedController(chain, gains, mode, tension_bound=bound, adaptation=PAPER)


def test_cantilever_by_hand(cantilever) -> None:
    ch = cantilever
    A, I_y = np.pi * RADIUS**2, np.pi * RADIUS**4 / 4
    terms = ChainState(ch, np.zeros(1), np.zeros(1))
    x, J = task(ch, terms).x, task(ch, terms).J
    assert x == pytest.approx([L, 0.0, 0.0], abs=1e-15)
    assert J[:, 0] == pytest.approx([0.0, 0.0, -L**2 / 2], abs=1e-15)
    assert ch.K[0, 0] == pytest.approx(E * I_y * L, rel=1e-12)
    assert gravity_force(ch, terms)[0] == pytest.approx(RHO * A * G * L**3 / 6, rel=1e-12)
    assert tendon_map(ch, terms)[0, 0] == pytest.approx(-R_T * L, rel=1e-12)
    Fg = RHO * A * G * L**3 / 6
    ks = 1e-4
    # first update, at rest, target 1 mm below the tip: e_z = -1e-3, xdot_r,z = 50 e_z,
    # qdot_r = J^+ xdot_r = (-L^2/2)(-0.05) / (L^4/4) = 2.5, s = -2.5, qddot_r = 0
    ref1 = _sample([L, 0.0, -0.001])
    expected_tau = {"nominal": -Fg + ks * 2.5, "adaptive": -Fg + ks * 2.5, "baseline": ks * 2.5}
    for mode, tau in expected_tau.items():
        c = _controller(ch, mode, ks)
        step = c.update(0.0, terms, ref1)
        assert step.e == pytest.approx([0.0, 0.0, -0.001], abs=1e-15)
        assert step.qd_r == pytest.approx([2.5], rel=1e-12)
        assert step.s == pytest.approx([-2.5], rel=1e-12)
        assert step.qdd_r == pytest.approx([0.0])
        assert step.tau_p == pytest.approx([tau], rel=1e-10), mode
        assert step.u == pytest.approx([tau / (-R_T * L)], rel=1e-10), mode
    # nominal: u = (-3.2052e-4 + 2.5e-4) / -4e-4 = 0.1763 N; baseline: -0.625 N
    assert _controller(ch, "baseline", ks).update(0.0, terms, ref1).u[0] == pytest.approx(-0.625)


def test_cantilever_adaptation_and_discrete_qddot_r(cantilever) -> None:
    ch = cantilever
    A = np.pi * RADIUS**2
    c = _controller(ch, "adaptive", ks=1e-4, gamma=1.0)
    th0 = ch.theta_nominal.copy()
    s1 = c.update(0.0, ChainState(ch, np.zeros(1), np.zeros(1)), _sample([L, 0.0, -0.001]))
    # Y at rest is -Y_g only: Y_A = -g L^3/6, so theta_A_dot = -Gamma Y_A s = -(g L^3/6)(2.5)
    Y_A = -G * L**3 / 6
    assert s1.theta_rate[:3] == pytest.approx(np.zeros(3), abs=1e-20)
    assert s1.theta_rate[3] == pytest.approx(-1.0 * Y_A * -2.5, rel=1e-10)
    assert s1.theta_rate[3] == pytest.approx(-0.0327, rel=1e-3)
    # second update 10 ms later, moving at 0.1 1/s, target 2 mm below: qdot_r = 5,
    # qddot_r = (5 - 2.5) / 0.01 = 250, theta_hat = theta_nom + 0.01 theta_dot
    dt = 0.01
    terms2 = ChainState(ch, np.zeros(1), np.array([0.1]))
    s2 = c.update(dt, terms2, _sample([L, 0.0, -0.002]))
    th2 = th0 + dt * s1.theta_rate
    assert s2.theta_hat == pytest.approx(th2, rel=1e-12)
    assert s2.qd_r == pytest.approx([5.0], rel=1e-12)
    assert s2.qdd_r == pytest.approx([250.0], rel=1e-9)
    assert s2.s == pytest.approx([0.1 - 5.0], rel=1e-12)
    # tau_p by the other road: M, C, F_g of the model at theta_hat instead of the regressor
    kin = terms2
    tau = (ch.D[0, 0] * 0.1 + mass_matrix(ch, kin, th2)[0, 0] * 250.0
           + coriolis_matrix(ch, kin, th2)[0, 0] * 5.0 - gravity_force(ch, kin, th2)[0]
           + 1e-4 * 4.9)
    assert s2.tau_p == pytest.approx([tau], rel=1e-10)
    assert gravity_force(ch, kin, th2)[0] == pytest.approx(th2[3] * G * L**3 / 6, rel=1e-12)
    assert th2[3] == pytest.approx(RHO * A - dt * 0.0327, rel=1e-3)


def test_modes_differ_only_where_they_should(cantilever) -> None:
    ch = cantilever
    steps = {}
    for mode in ("adaptive", "nominal", "baseline"):
        c = _controller(ch, mode, ks=1e-4, gamma=1.0)
        a = c.update(0.0, ChainState(ch, np.array([0.3]), np.array([0.2])),
                     _sample([0.19, 0.0, -0.03]))
        b = c.update(0.01, ChainState(ch, np.array([0.31]), np.array([0.25])),
                     _sample([0.19, 0.0, -0.035]))
        steps[mode] = (a, b, c)
    ref_a, ref_b, _ = steps["nominal"]
    for mode, (a, b, _) in steps.items():
        for f in ("e", "xd_r", "qd_r", "qdd_r", "s"):  # the reference side is mode-free
            assert getattr(a, f) == pytest.approx(getattr(ref_a, f), abs=0), (mode, f)
            assert getattr(b, f) == pytest.approx(getattr(ref_b, f), abs=0), (mode, f)
    ad_a, ad_b, ad = steps["adaptive"]
    nom_a, nom_b, nom = steps["nominal"]
    base_a, base_b, base = steps["baseline"]
    th = ch.theta_nominal
    kin_a = ChainState(ch, np.array([0.3]), np.array([0.2]))
    Y_a = regressor(ch, kin_a, nom_a.qd_r, nom_a.qdd_r)
    assert nom_a.tau_p - base_a.tau_p == pytest.approx(Y_a @ th, rel=1e-12)  # P = I here
    assert ad_a.tau_p == pytest.approx(nom_a.tau_p, abs=0)  # theta_hat still nominal
    assert np.abs(ad_a.theta_rate).max() > 0 and not nom_a.theta_rate.any()
    assert not base_a.theta_rate.any()
    assert nom_b.theta_hat == pytest.approx(th, abs=0) and base_b.theta_hat == pytest.approx(th)
    kin_b = ChainState(ch, np.array([0.31]), np.array([0.25]))
    Y_b = regressor(ch, kin_b, nom_b.qd_r, nom_b.qdd_r)
    assert ad_b.theta_hat == pytest.approx(th + 0.01 * ad_a.theta_rate, rel=1e-14)
    assert ad_b.tau_p - nom_b.tau_p == pytest.approx(Y_b @ (ad_b.theta_hat - th), rel=1e-9)


def test_rig_projected_law_and_mode_differences() -> None:
    chain = config.load_system(config.default_system_path())
    rng = np.random.default_rng(3)
    q = np.zeros(chain.n)
    q[chain.slices[0]] = [2.5, -1.2, 0.05, 0.0]  # near the rig's rest shape, loops not closed
    terms = ChainState(chain, q, 1e-3 * rng.normal(size=chain.n))
    P = projector(chain, terms)
    gains = Gains.make([2e4, 1e3, 5e3], 1e-3, 1e-4, chain.n, chain.n_theta)
    ref = ReferenceSample(task(chain, terms).x + np.array([0.001, 0.01, -0.002]), np.zeros(3),
                          np.zeros(3))
    out = {m: ProjectedController(chain, gains, m).update(0.0, terms, ref)
           for m in ("adaptive", "nominal", "baseline")}
    nom = out["nominal"]
    A = constraints(chain, terms).A
    assert np.abs(A @ nom.qd_r).max() < 1e-10 * np.abs(nom.qd_r).max()  # A qdot_r = 0 (Assump. 1)
    J = task(chain, terms).J
    assert nom.qd_r == pytest.approx(P @ np.linalg.pinv(J) @ nom.xd_r, rel=1e-9, abs=1e-12)
    Y = regressor(chain, terms, nom.qd_r, nom.qdd_r)
    base = out["baseline"]
    assert nom.tau_p - base.tau_p == pytest.approx(P @ Y @ chain.theta_nominal, abs=1e-14)
    expected_base = P @ (chain.K @ terms.q + chain.D @ terms.qd) - 1e-3 * nom.s
    assert base.tau_p == pytest.approx(expected_base, abs=1e-14)
    # tensions: least squares of P B u = tau_p, then clipped
    for m, st in out.items():
        u_ls = np.linalg.lstsq(P @ tendon_map(chain, terms), st.tau_p, rcond=None)[0]
        assert st.allocation.u_raw == pytest.approx(u_ls, rel=1e-9), m
        assert st.u == pytest.approx(np.clip(u_ls, -20, 20), rel=1e-9), m
        assert st.saturation_events == int(np.sum(np.abs(u_ls) >= 20.0))


def test_non_finite_input_faults_without_changing_state(cantilever) -> None:
    ch = cantilever
    c = _controller(ch, "adaptive")
    terms = ChainState(ch, np.zeros(1), np.zeros(1))
    c.update(0.0, terms, _sample([L, 0.0, -0.001]))
    th, events = c.theta_hat.copy(), c.saturation_events
    with pytest.raises(ControllerFaultError, match="non-finite"):
        c.update(0.01, terms, _sample([L, 0.0, float("nan")]))
    assert c.theta_hat == pytest.approx(th, abs=0) and c.saturation_events == events
    with pytest.raises(ValueError, match="backwards"):
        c.update(-1.0, terms, _sample([L, 0.0, -0.001]))
    with pytest.raises(ValueError, match="unknown controller mode"):
        _controller(ch, "robust")
