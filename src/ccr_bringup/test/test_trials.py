"""Repeated trials without ROS: mean and spread of the metrics, the table beside the paper's
experimental rows, the seeds, and the gray-trials figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ccr_bringup.figures import common_grid, plot_trials, trial_mean
from ccr_bringup.run_record import RunRecord
from ccr_bringup.trials import Spread, aggregate, trial_seeds, trials_table
from ccr_controller.metrics import PAPER_TABLE_III_EXPERIMENT


def test_aggregate_gives_mean_and_sample_std_per_metric() -> None:
    trials = [{"rmse_mm": 1.0, "tail_rmse_mm": None, "saturation_events": 2,
               "rhoA_ratio": [1.0, 2.0], "mode_ok": True},
              {"rmse_mm": 2.0, "tail_rmse_mm": 0.5, "saturation_events": 4,
               "rhoA_ratio": [3.0, 2.0], "mode_ok": True},
              {"rmse_mm": 6.0, "tail_rmse_mm": float("nan"), "saturation_events": 0,
               "rhoA_ratio": [5.0, 2.0], "mode_ok": False}]
    st = aggregate(trials)
    assert st["rmse_mm"].mean == pytest.approx(3.0)
    # sample std (ddof 1): sqrt(((1-3)^2 + (2-3)^2 + (6-3)^2) / 2) = sqrt(7)
    assert st["rmse_mm"].std == pytest.approx(np.sqrt(7.0)) and st["rmse_mm"].n == 3
    assert st["saturation_events"].mean == pytest.approx(2.0)
    assert st["saturation_events"].std == pytest.approx(2.0)
    # what a trial could not tell is left out; one value left has no spread
    assert st["tail_rmse_mm"] == Spread(0.5, None, 1)
    assert st["rhoA_ratio[0]"].mean == pytest.approx(3.0)
    assert st["rhoA_ratio[0]"].std == pytest.approx(2.0)
    assert st["rhoA_ratio[1]"].std == pytest.approx(0.0)
    assert "mode_ok" not in st  # flags are not numbers to average
    assert aggregate([{"rmse_mm": 1.5}])["rmse_mm"] == Spread(1.5, None, 1)
    assert aggregate([{"rhoA_error_pct": None}] * 2) == {}


def test_trials_table_prints_mean_pm_std_beside_the_paper_experiment() -> None:
    assert PAPER_TABLE_III_EXPERIMENT["regulation"]["adaptive"][0] == (1.98, 0.12)
    assert PAPER_TABLE_III_EXPERIMENT["tracking"]["nominal"][2] == (21.42, 1.82)
    stats = {"oracle": aggregate([{"rmse_mm": 1.0}, {"rmse_mm": 3.0}]),
             "adaptive": aggregate([{"rmse_mm": 2.0, "tv_e": 70.0},
                                    {"rmse_mm": 2.2, "tv_e": 74.0}])}
    text = trials_table("regulation", stats)
    lines = text.splitlines()
    adaptive = next(line for line in lines if line.startswith("adaptive"))
    oracle = next(line for line in lines if line.startswith("oracle"))
    assert lines.index(adaptive) < lines.index(oracle)  # the paper's order, the oracle last
    assert "2.100 ± 0.141" in adaptive and "72.00 ± 2.83" in adaptive
    assert "1.98 ± 0.12" in adaptive and "72.99 ± 8.15" in adaptive and "1.55 ± 0.02" in adaptive
    assert "2.000 ± 1.414" in oracle and oracle.rstrip().endswith("-")  # no paper row
    assert "1.98 ± 0.12" not in trials_table("tracking", stats)
    assert "2.50 ± 0.02" in trials_table("tracking", stats)


def test_trial_seeds_count_up_from_the_first() -> None:
    assert trial_seeds(7, 3) == [7, 8, 9]
    with pytest.raises(ValueError, match="at least 1"):
        trial_seeds(0, 0)


def _run(label: str, t0: float, n: int, period: float, offset: float, seed: int) -> RunRecord:
    rng = np.random.default_rng(seed)
    t = t0 + period * np.arange(n)
    x_d = np.tile([0.31, 0.02, 0.33], (n, 1))
    e = (np.outer(np.exp(-(t - t0)), [0.02, 0.0, 0.0]) + offset
         + rng.normal(scale=1e-4, size=(n, 3)))
    m = 3
    return RunRecord(label, t=t, x=x_d - e, x_d=x_d, e=e, u=np.zeros((n, m)),
                     S=np.zeros((n, m)), saturated=np.zeros((n, m), dtype=bool),
                     theta_hat=np.ones((n, 4)), V=np.full(n, np.nan), mode="adaptive", t0=t0)


def test_trial_mean_is_taken_on_the_common_span_from_each_origin() -> None:
    # two trials at different sim-time origins and lengths, the same 25 Hz updates
    a = _run("a", 0.36, 101, 0.04, 0.0, 1)
    b = _run("b", 12.0, 90, 0.04, 0.0, 2)
    grid = common_grid([a, b])
    assert grid[0] == pytest.approx(0.0) and grid[-1] <= 89 * 0.04 + 1e-12
    assert np.diff(grid) == pytest.approx(0.04)
    x, e = trial_mean([a, b], grid)
    np.testing.assert_allclose(x, 0.5 * (a.x[:90] + b.x[:90]), atol=1e-12)
    want = 0.5 * (np.linalg.norm(a.e[:90], axis=1) + np.linalg.norm(b.e[:90], axis=1))
    np.testing.assert_allclose(e, want, atol=1e-12)
    assert len(common_grid([a.window(0.36, 0.4), b.window(15.0, 15.5)])) == 0  # no overlap
    assert len(common_grid([a, b.window(20.0, 21.0)])) == 0  # a trial without samples


def test_trials_figure_is_written(tmp_path: Path) -> None:
    trials = {"adaptive": [_run(f"a{i}", 0.04 * i, 100, 0.04, 1e-3 * i, i) for i in range(3)],
              "nominal": [_run(f"n{i}", 0.0, 100, 0.04, 2e-3, 10 + i) for i in range(2)]}
    png = plot_trials(trials, tmp_path / "trials.png", title="regulation")
    assert png.stat().st_size > 20_000 and png.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ValueError, match="no runs"):
        plot_trials({"adaptive": []}, tmp_path / "none.png")
