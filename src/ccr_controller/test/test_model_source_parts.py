"""The model source's parts without a model: the delay estimate, the shaper, the aim."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller.model_source import DelayEstimate, Shaper


def test_the_delay_estimate_holds_its_prior_until_reports_fill_the_window() -> None:
    d = DelayEstimate(initial=0.02, window=5)
    assert d.value == 0.02
    d.add(0.150)  # a graph's first, late message
    d.add(0.060)
    assert d.value == 0.02  # two of five: the prior still the majority
    d.add(0.030)
    assert d.value == pytest.approx(0.030)  # median of 0.02, 0.02, 0.03, 0.06, 0.15
    for _ in range(5):
        d.add(0.012)
    assert d.value == pytest.approx(0.012) and d.samples == 5
    d.add(float("nan"))
    d.add(-0.5)  # clocks out of step: left out
    assert d.samples == 5 and d.value == pytest.approx(0.012)
    d.reset()
    assert d.value == 0.02 and d.samples == 0


def test_delay_estimate_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="initial"):
        DelayEstimate(initial=-0.01)
    with pytest.raises(ValueError, match="window"):
        DelayEstimate(window=0)


@pytest.mark.parametrize("make", [Shaper.zvd, Shaper.zv])
@pytest.mark.parametrize("zeta", [0.0, 0.035])
def test_a_shaper_leaves_no_vibration_of_its_mode(make, zeta) -> None:
    """The impulses' response of a mode of the design frequency and damping sums to nothing:
    sum_i w_i exp(zeta w t_i) exp(i w_d t_i) = 0 (the residual vibration), weights summing
    to one."""
    f = 4.76
    s = make(f, zeta)
    assert sum(s.weights) == pytest.approx(1.0)
    w = 2 * np.pi * f
    wd = w * np.sqrt(1 - zeta ** 2)
    t = np.array(s.delays)
    residual = np.sum(np.array(s.weights) * np.exp(zeta * w * t) * np.exp(1j * wd * t))
    assert abs(residual) < 1e-12
    assert 0.0 < s.mean_delay < s.delays[-1]


def test_zvd_is_robust_to_a_fifth_off_its_frequency_and_zv_less() -> None:
    """Undamped: the vibration left of a mode at r times the design frequency is
    cos^2(pi r / 2) for ZVD and |cos(pi r / 2)| for ZV (under 10 % / about 30 % at r = 0.8)."""
    f = 4.76
    for make, bound in ((Shaper.zvd, 0.10), (Shaper.zv, 0.32)):
        s = make(f)
        for r in (0.8, 1.2):
            w = 2 * np.pi * f * r
            left = abs(np.sum(np.array(s.weights) * np.exp(1j * w * np.array(s.delays))))
            assert left < bound, (make.__name__, r, left)


def test_shaper_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="frequency"):
        Shaper.zvd(0.0)
    with pytest.raises(ValueError, match="damping"):
        Shaper.zv(4.0, 1.0)
    assert Shaper().mean_delay == 0.0  # no shaping


def _core(**params):
    from ccr_controller.core import ControllerCore
    from ccr_controller.params import validate
    from ccr_model.config import default_system_path, load_system
    from ccr_model.statics import solve_equilibrium

    chain = load_system(default_system_path())
    return ControllerCore(validate({"state_source": "model", "scenario": "tracking",
                                    "mode": "nominal", **params}), chain=chain,
                          q_rest=solve_equilibrium(chain).q)


def test_the_horizon_and_the_plant_lead() -> None:
    core = _core(**{"delay.initial": 0.03, "delay.servo_lag": 0.02})
    ms = core.model
    assert ms.horizon == pytest.approx(0.04 + 0.03 + 0.02)  # T + delay + servo lag
    assert ms.plant_lead == pytest.approx(0.02)  # T / 2 with the compensation
    off = _core(**{"delay.compensate": False, "delay.initial": 0.03,
                   "delay.servo_lag": 0.02}).model
    assert off.horizon == pytest.approx(0.04)  # the paper's: the period's end
    assert off.plant_lead == pytest.approx(0.04 - 0.03 - 0.02 - 0.02)


def test_the_first_command_from_rest_is_shaped_and_the_aim_never_goes_back() -> None:
    core = _core(tendon_stiffness=0.0, **{"delay.initial": 0.12})
    ms = core.model
    assert len(ms.shaper.weights) == 3  # ZVD by default
    assert len(ms.start_shaper.weights) == 2  # the first step by a ZV
    w0 = ms.start_shaper.weights[0]
    x = core.rest_midpoint
    out = core.on_midpoint(1.0, x)
    preview = ms._previews[-1][1]  # the model's displacement at the aim + mean delay
    np.testing.assert_allclose(out.command.displacement, w0 * preview, rtol=0, atol=1e-15)
    same = _core(tendon_stiffness=0.0, **{"shaper.start": "same"})
    assert same.model.start_shaper is None
    out = same.on_midpoint(1.0, x)
    np.testing.assert_allclose(out.command.displacement,
                               same.model.shaper.weights[0] * same.model._previews[-1][1],
                               rtol=0, atol=1e-15)
    aims = [ms.t_aim]
    for k in range(1, 12):
        if k == 6:  # the delay estimate falls by 120 ms at once (reports fill the window):
            # three periods, so an aim of t + horizon would go back by two
            for _ in range(ms.delay.window):
                core.on_command_applied(0.0)
        core.on_midpoint(1.0 + 0.04 * k, x)
        aims.append(ms.t_aim)
    assert all(b >= a for a, b in zip(aims, aims[1:], strict=False)), np.diff(aims)
    assert ms.horizon == pytest.approx(0.04 + 0.0 + 0.03)  # the estimate now 0


@pytest.mark.parametrize("start", ["zv", "same"])
def test_the_start_shaper_takes_the_first_step_and_the_shaper_the_motion_after(start) -> None:
    """Previews that step to S0 at t0 and then ramp: the commands are the start shaper's
    staircase of S0 plus the ZVD-shaped ramp (r (t - t0 - mean delay) once the ZVD has
    reached it), whatever the start shaper."""
    ms = _core(tendon_stiffness=0.0, **{"shaper.start": start}).model
    zvd = ms.shaper
    first = ms.start_shaper if start == "zv" else zvd
    t0, T = 1.0, 0.04
    S0, r = np.array([-1.4e-4, 2e-5, -3e-5]), np.array([1e-4, -2e-5, 0.0])
    ms._previews = [(t0 + T * k, S0 + r * T * k) for k in range(20)]
    ms._first = ms._previews[0]
    for t in t0 + np.linspace(0.0, 0.7, 71):
        ramp = sum(w * r * max(0.0, t - d - t0) for w, d in
                   zip(zvd.weights, zvd.delays, strict=True))
        expected = S0 * first.share(t, t0) + ramp
        np.testing.assert_allclose(ms._shaped(t), expected, rtol=0, atol=1e-15)
        if t - t0 >= zvd.delays[-1]:
            np.testing.assert_allclose(ms._shaped(t), S0 + r * (t - t0 - zvd.mean_delay),
                                       rtol=0, atol=1e-15)
    assert first.share(t0 + 0.5 * (zvd.delays[1]), t0) == pytest.approx(first.weights[0])
