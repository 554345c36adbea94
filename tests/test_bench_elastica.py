"""The fast pieces of the PyElastica benchmark: our cantilever set-up against beam theory, the
trajectory metric, the Hermite resampling and the clamp layout (PyElastica itself is not run)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from ccr_model.config import system_from_dict
from ccr_model.dynamics import mass_matrix
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.task import task
from studies import bench_elastica as bench

L = bench.ARM["length"]
AREA = math.pi * bench.ARM["radius"] ** 2
EI = bench.ARM["youngs_modulus"] * math.pi * bench.ARM["radius"] ** 4 / 4.0
RHO_A = bench.ARM["density"] * AREA


def _gravity_for(beta: float) -> float:
    """g that gives the load parameter beta = w L^3 / EI with w = rho A g."""
    return beta * EI / (RHO_A * L**3)


def _static_tip(order: int, gravity: float) -> np.ndarray:
    chain = system_from_dict(bench.cantilever_system(order, 7, gravity), "<test>")
    eq = solve_equilibrium(chain)
    return task(chain, ChainState(chain, eq.q)).x


def test_the_benchmark_load_is_large_deflection() -> None:
    # beta ~ 1 at the real gravity: the comparison is not a linear-beam one
    assert RHO_A * bench.GRAVITY * L**3 / EI == pytest.approx(1.016, abs=1e-3)


def test_cantilever_matches_small_deflection_statics() -> None:
    beta = 0.01
    tip = _static_tip(2, _gravity_for(beta))
    w = RHO_A * _gravity_for(beta)
    assert tip[2] == pytest.approx(-w * L**4 / (8.0 * EI), rel=1e-4)
    assert abs(tip[1]) < 1e-12  # bending stays in the gravity plane
    # the shortening is second order: (3/5) (wL^3/8EI)^2 ... about 9e-7 m here
    assert 0.0 < L - tip[0] < 2e-6


def test_cantilever_matches_the_elastica_at_the_benchmark_load() -> None:
    # the planar elastica (docs/speed.md): beta = 1 gives a tip 0.12347 L down and 0.00875 L back
    tip = _static_tip(3, _gravity_for(1.0))
    assert -tip[2] / L == pytest.approx(0.12347, rel=2e-4)
    assert (L - tip[0]) / L == pytest.approx(0.00875, rel=2e-3)


def test_first_bending_frequencies_match_euler_bernoulli() -> None:
    chain = system_from_dict(bench.cantilever_system(3, 7), "<test>")
    kin = ChainState(chain, np.zeros(chain.n))
    omega = np.sqrt(sla.eigh(chain.K, mass_matrix(chain, kin), eigvals_only=True))
    scale = math.sqrt(EI / RHO_A) / L**2
    assert omega[0] == pytest.approx(1.8751041**2 * scale, rel=1e-3)
    assert omega[1] == pytest.approx(4.6940911**2 * scale, rel=1e-2)


def _swing(t: np.ndarray, amplitude: float = 0.1) -> np.ndarray:
    """A made-up tip path (x, z) starting at the straight tip (L, 0)."""
    z = -0.5 * amplitude * (1.0 - np.cos(17.0 * t))
    return np.column_stack([L - 0.1 * z**2 / L, z])


def test_trajectory_error_is_the_worst_miss_over_the_largest_deflection() -> None:
    t = bench.SAMPLE_PERIOD * np.arange(bench.sample_count())
    ref = _swing(t)
    scale = bench.max_deflection(ref)
    assert scale == pytest.approx(float(np.max(np.hypot(ref[:, 0] - L, ref[:, 1]))))
    assert 0.09 < scale < 0.11
    tips = ref.copy()
    tips[400] += [0.0003, -0.0004]  # one sample off by 0.5 mm, the others exact
    tips[700] += [0.0001, 0.0]
    assert bench.trajectory_error(tips, ref) == pytest.approx(0.0005 / scale, rel=1e-9)
    assert bench.trajectory_error(ref, ref) == 0.0
    # a 1 % miss is on the bar: a uniform 1.2 % shift fails it, 0.8 % passes
    up = np.array([0.0, 1.0])
    assert bench.trajectory_error(ref + 0.012 * scale * up, ref) > bench.TOLERANCE
    assert bench.trajectory_error(ref + 0.008 * scale * up, ref) < bench.TOLERANCE


def test_trajectory_error_rejects_short_or_diverged_runs() -> None:
    t = bench.SAMPLE_PERIOD * np.arange(bench.sample_count())
    ref = _swing(t)
    assert math.isinf(bench.trajectory_error(ref[:-1], ref))
    blown = ref.copy()
    blown[-5:] = np.nan
    assert math.isinf(bench.trajectory_error(blown, ref))
    with pytest.raises(ValueError, match="never moves"):
        bench.trajectory_error(ref, np.tile([L, 0.0], (len(t), 1)))


def test_hermite_resample_is_exact_for_cubics_and_fourth_order() -> None:
    ts = np.linspace(0.0, 1.0, 8) ** 1.3  # uneven steps
    samples = np.linspace(0.0, 1.0, 101)

    def cubic(t: np.ndarray) -> np.ndarray:
        return np.column_stack([2.0 * t**3 - t + 0.3, -t**2 + 0.5 * t**3])

    def cubic_rate(t: np.ndarray) -> np.ndarray:
        return np.column_stack([6.0 * t**2 - 1.0, -2.0 * t + 1.5 * t**2])

    got = bench.hermite_resample(ts, cubic(ts), cubic_rate(ts), samples)
    np.testing.assert_allclose(got, cubic(samples), atol=1e-13)

    errors = []
    for n in (20, 40):
        ts = np.linspace(0.0, 1.0, n + 1)
        x = np.sin(5.0 * ts)[:, None]
        v = 5.0 * np.cos(5.0 * ts)[:, None]
        errors.append(float(np.max(np.abs(
            bench.hermite_resample(ts, x, v, samples)[:, 0] - np.sin(5.0 * samples)))))
    assert 12.0 < errors[0] / errors[1] < 20.0  # 2^4 = 16


def test_steps_per_sample() -> None:
    assert bench.steps_per_sample(1e-4) == 10
    assert bench.steps_per_sample(1e-3) == 1
    assert bench.steps_per_sample(4.5e-3) == 0
    assert bench.steps_per_sample(3e-4) == 0


def test_clamped_element_straddles_the_wall() -> None:
    x0, h, length = bench.elastica_rod_layout(17)
    assert h == pytest.approx(L / 16.5)
    assert x0 + 0.5 * h == pytest.approx(0.0, abs=1e-15)  # middle of the clamped element
    assert x0 + length == pytest.approx(L)  # the tip node
    with pytest.raises(ValueError):
        bench.elastica_rod_layout(1)


def test_our_run_samples_every_millisecond_with_either_step() -> None:
    duration = 0.1
    direct = bench.run_ours(2, 1e-3, "rk4", 5, duration=duration)
    interpolated = bench.run_ours(2, 4.5e-3, "rk4", 5, duration=duration)
    n = bench.sample_count(duration)
    assert direct.tips.shape == interpolated.tips.shape == (n, 2)
    assert (direct.steps, interpolated.steps) == (100, 23)
    np.testing.assert_allclose(direct.tips[0], [L, 0.0], atol=1e-12)
    # released from straight, the tip first outruns free fall (g t^2 / 2 = 49 mm at 0.1 s):
    # the bending wave from the clamp whips it down; PyElastica shows the same 58 mm
    assert -0.062 < direct.tips[-1, 1] < -0.055
    assert direct.tips[-1, 1] < -0.5 * bench.GRAVITY * duration**2
    # the two step sizes agree to well under 1 % of the deflection
    assert bench.trajectory_error(interpolated.tips, direct.tips) < 1e-3


def test_an_unstable_step_is_reported_not_raised() -> None:
    run = bench.run_ours(3, 4e-3, "rk4", 5, duration=0.2)  # far beyond RK4's limit (1.8 ms)
    assert math.isinf(run.error) and "unstable" in run.note


def test_cheapest_picks_the_fastest_passing_run() -> None:
    tips = np.zeros((2, 2))
    runs = [bench.Run("a", "", "", 1.0, 1, wall, tips, error)
            for wall, error in ((0.5, 0.02), (0.9, 0.005), (0.7, 0.009), (0.1, math.inf))]
    best = bench.cheapest(runs)
    assert best is not None and best.wall == 0.7
    assert bench.cheapest(runs[:1]) is None
