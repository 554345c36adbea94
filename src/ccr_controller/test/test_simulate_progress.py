"""ccr-simulate's per-run progress: silent off a terminal (pytest's capture is none), drawn
when forced, off with --quiet; simulate() reports the sim time done on both loops."""

from __future__ import annotations

import json

import pytest

from ccr_controller import simulate_cli
from ccr_controller.simulation import SimulationConfig, simulate
from ccr_model import config, statics


def test_silent_when_stderr_is_not_a_terminal(capsys) -> None:
    assert simulate_cli.main(["--duration", "0.01", "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["failure"] is None
    assert out.err == ""


def test_forced_progress_reports_each_run(capsys) -> None:
    assert simulate_cli.main(["--controller", "all", "--duration", "0.01", "--json",
                              "--progress", "always"]) == 0
    out = capsys.readouterr()
    assert sorted(json.loads(out.out)) == ["adaptive", "baseline", "nominal", "oracle"]
    for mode in ("adaptive", "baseline", "nominal", "oracle"):  # one line per run, finished
        assert f"{mode}: 100%" in out.err
    assert "s sim" in out.err


def test_quiet_wins(capsys) -> None:
    assert simulate_cli.main(["--duration", "0.01", "--json", "--progress", "always",
                              "--quiet"]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("control_period", [None, 7e-4])  # the compiled loop, the Python one
def test_simulate_reports_the_sim_time_done(control_period) -> None:
    chain = config.load_system(config.default_system_path())
    q0 = statics.solve_equilibrium(chain).q
    seen: list[float] = []
    cfg = SimulationConfig(mode="nominal", duration=0.007, control_period=control_period)
    r = simulate(chain, cfg, q0, progress=seen.append)
    assert r.failure is None
    assert seen == sorted(seen) and seen[-1] == pytest.approx(r.steps * r.dt)
    if control_period is not None:  # every step of the Python loop
        assert len(seen) == r.steps + 1
