"""Tendon actuation: command validation, tension-mode hold, the displacement-mode tendon model."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_model.plant import Plant
from ccr_model.state import ChainState
from ccr_model.tendons import tendons
from ccr_sim.actuation import Actuator, CommandError, parse_command

NAMES = ("u1", "u2", "u3")


def test_parse_command_orders_by_names_and_reads_the_mode_array() -> None:
    v = parse_command("tension", NAMES, ["u3", "u1", "u2"], [3.0, 1.0, 2.0], [])
    np.testing.assert_array_equal(v, [1.0, 2.0, 3.0])
    v = parse_command("displacement", NAMES, [], [9.0, 9.0, 9.0], [0.001, -0.002, 0.003])
    np.testing.assert_array_equal(v, [0.001, -0.002, 0.003])


@pytest.mark.parametrize("mode,names,tension,displacement,why", [
    ("tension", [], [1.0, 2.0], [], "2 entries, expected 3"),
    ("tension", [], [], [0.0, 0.0, 0.0], "0 entries, expected 3"),
    ("displacement", [], [1.0, 2.0, 3.0], [], "0 entries, expected 3"),
    ("tension", [], [1.0, float("nan"), 0.0], [], "NaN or inf"),
    ("displacement", [], [], [0.0, float("inf"), 0.0], "NaN or inf"),
    ("tension", ["u1", "u2", "u9"], [1.0, 2.0, 3.0], [], "not a permutation"),
    ("tension", ["u1", "u2"], [1.0, 2.0, 3.0], [], "not a permutation"),
    ("tension", [], [1.0, 2.0, 3.0], [0.0, 0.0], "displacement\\[\\] has 2 entries"),
])
def test_malformed_commands_are_rejected(mode, names, tension, displacement, why) -> None:
    with pytest.raises(CommandError, match=why):
        parse_command(mode, NAMES, names, tension, displacement)


def test_unknown_mode_is_an_error(chain) -> None:
    with pytest.raises(ValueError, match="unknown actuation mode"):
        parse_command("torque", NAMES, [], [0.0] * 3, [])
    act = Actuator(chain)
    with pytest.raises(ValueError, match="unknown actuation mode"):
        act.set_mode("torque", np.zeros(chain.n), np.zeros(chain.n))
    assert act.mode == "tension"


def test_tension_mode_holds_and_clips_the_command(chain) -> None:
    act = Actuator(chain, "tension", bound=20.0)
    assert act.names == NAMES
    act.hold(np.array([5.0, -25.0, 30.0]))
    rng = np.random.default_rng(0)
    for _ in range(3):  # independent of the state: a zero-order hold
        u = act.tensions(rng.normal(0, 0.3, chain.n), rng.normal(0, 1.0, chain.n))
        np.testing.assert_array_equal(u, [5.0, -20.0, 20.0])
    np.testing.assert_array_equal(act.saturated(u), [False, True, True])
    assert not act.per_step


def test_displacement_mode_is_the_documented_spring_damper(chain, true_start) -> None:
    k, c, bound = 2.0e6, 3000.0, 20.0
    act = Actuator(chain, "displacement", bound=bound, stiffness=k, damping=c)
    assert act.per_step
    q = true_start + np.random.default_rng(1).normal(0.0, 0.05, chain.n)
    qd = np.random.default_rng(2).normal(0.0, 0.5, chain.n)
    S, dS = tendons(chain, ChainState(chain, q, qd))
    Sdot = dS @ qd
    offset = np.array([2e-6, -1e-6, 5e-7])  # m of commanded stretch
    act.hold(S + offset)
    expected = np.clip(k * offset - c * Sdot, -bound, bound)
    np.testing.assert_allclose(act.tensions(q, qd), expected, rtol=1e-12, atol=1e-12)
    # at rest the damping vanishes: u = k (S_cmd - S), sign from the stretch
    np.testing.assert_allclose(act.tensions(q, np.zeros(chain.n)), k * offset, rtol=1e-12)
    # a large stretch saturates at the bound, both ways
    act.hold(S + np.array([0.01, -0.01, 0.0]))
    np.testing.assert_allclose(act.tensions(q, np.zeros(chain.n)), [bound, -bound, 0.0],
                               atol=1e-9)


def test_neutral_and_mode_switch_do_not_jump(chain, true_start) -> None:
    q, qd = true_start, np.zeros(chain.n)
    act = Actuator(chain, "displacement")
    act.neutral(q, qd)
    np.testing.assert_allclose(act.tensions(q, qd), 0.0, atol=1e-9)
    act.set_mode("tension", q, qd)
    act.hold(np.array([3.0, -2.0, 1.0]))
    act.set_mode("displacement", q, qd)
    np.testing.assert_allclose(act.tensions(q, qd), [3.0, -2.0, 1.0], rtol=1e-9)
    act.set_mode("tension", q, qd)
    np.testing.assert_allclose(act.tensions(q, qd), [3.0, -2.0, 1.0], rtol=1e-9)


def test_a_stretched_tendon_pulls_the_arm_toward_the_commanded_length(chain, true_start) -> None:
    """Dynamics with the default stiff tendon: commanding 5 um more of u1 first stretches the
    tendon (u1 = k * 5 um = 15 N), then arm 1 bends until it has taken up most of the length
    (the tendon is ~10x stiffer than the arm in tendon space) and the tension relaxes."""
    plant = Plant(chain, inertia_scale=0.7)
    act = Actuator(chain, "displacement")
    q, qd = true_start.copy(), np.zeros(chain.n)
    S0 = tendons(chain, ChainState(chain, q)).S
    step = np.array([5e-6, 0.0, 0.0])
    act.hold(S0 + step)
    u0 = act.tensions(q, qd)
    np.testing.assert_allclose(u0, act.stiffness * step, atol=1e-9)
    for _ in range(150):  # 0.15 s at dt = 1 ms
        q, qd = plant.step(q, qd, act.tensions(q, qd), 1e-3)
    S = tendons(chain, ChainState(chain, q)).S
    u = act.tensions(q, np.zeros(chain.n))
    assert S[0] - S0[0] > 0.7 * step[0]  # the arm took up most of the commanded length
    assert 0.0 < u[0] < 0.3 * u0[0]  # so the stretch, and the tension, came down
    assert np.all(np.abs(u[1:]) < 0.3 * u0[0])


def test_displacement_commands_are_measured_from_the_rest_state(chain, true_start) -> None:
    """TendonCommand.displacement is zero at the zero-tension rest (the servos' zero), as the
    driver and the controller read it: a zero command there pulls nothing."""
    q, qd = true_start, np.zeros(chain.n)
    S_rest = tendons(chain, ChainState(chain, q)).S
    assert np.max(np.abs(S_rest)) > 1e-4  # the arch bends the arms: S itself is not zero
    act = Actuator(chain, "displacement", rest_displacement=S_rest)
    act.hold(np.zeros(3))
    np.testing.assert_allclose(act.tensions(q, qd), 0.0, atol=1e-9)
    act.hold(np.array([2e-6, 0.0, 0.0]))
    np.testing.assert_allclose(act.tensions(q, qd), [act.stiffness * 2e-6, 0.0, 0.0], atol=1e-9)
