"""Node parameter validation (no ROS) and the ccr-simulate command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ccr_controller import simulate_cli
from ccr_controller.gains import MODEL_SOURCE_DEFAULTS, SCENARIO_DEFAULTS, TWO_DOF_DEFAULTS
from ccr_controller.params import DEFAULTS, LINEAR_IMPLICIT_DT, ParameterError, validate
from ccr_model.tendon_servo import DEFAULT_STIFFNESS


def test_defaults_and_gain_defaults_per_state_source() -> None:
    p = validate({})
    assert p.mode == DEFAULTS["mode"] and p.state_source == "model"
    # the model source: the two-degree-of-freedom scheme on the linearly implicit step, with the
    # constrained task inverse and its own gains; the paper's scheme at its own (0.03 x Table
    # II), the projected inverse and no compensation
    assert p.scheme == "two_dof" and p.values["model_integrator"] == "linear_implicit"
    assert p.model_dt == LINEAR_IMPLICIT_DT
    assert p.observer.time_constant == 0.5 and p.compensate_delay
    assert p.values["task_inverse"] == "constrained"
    assert p.values["tendon_stiffness"] == DEFAULT_STIFFNESS
    g = p.gains(16, 12)
    assert np.diag(g.Lambda) == pytest.approx(TWO_DOF_DEFAULTS["regulation"].Lambda)
    paper = validate({"scheme": "paper"})
    assert paper.observer.time_constant == 0.0 and not paper.compensate_delay
    assert paper.values["task_inverse"] == "projected"
    assert paper.values["tendon_stiffness"] == 0.0
    assert validate({"state_source": "plant"}).values["task_inverse"] == "projected"
    assert np.diag(paper.gains(16, 12).Lambda) == pytest.approx(
        MODEL_SOURCE_DEFAULTS["regulation"].Lambda)
    assert validate({"model_integrator": "euler"}).model_dt == SCENARIO_DEFAULTS[
        "regulation"].dt
    # a setting given wins over the scheme's
    given = validate({"scheme": "paper", "observer.time_constant": 0.25,
                      "delay.compensate": True})
    assert given.observer.time_constant == 0.25 and given.compensate_delay
    g = validate({"state_source": "plant", "scenario": "tracking"}).gains(16, 12)
    assert np.diag(g.Lambda) == pytest.approx(SCENARIO_DEFAULTS["tracking"].Lambda)
    assert g.Ks == pytest.approx(1e-3 * np.eye(16))
    g = validate({"gains.ks": [0.5], "gains.lambda": [1.0, 2.0, 3.0],
                  "gains.gamma": list(range(1, 13)), "use_sim_time": True}).gains(16, 12)
    assert g.Ks[3, 3] == 0.5 and g.Lambda[2, 2] == 3.0 and g.Gamma[11, 11] == 12.0
    assert validate({"tension_bound": 15}).tension_bound == 15.0  # an integer is a number


@pytest.mark.parametrize(("given", "name", "text"), [
    ({"mod": "adaptive"}, "mod", "unknown parameter"),
    ({"mode": "robust"}, "mode", "one of"),
    ({"state_source": 3}, "state_source", "one of"),
    ({"tension_bound": 0.0}, "tension_bound", "positive"),
    ({"tension_bound": "20"}, "tension_bound", "a number"),
    ({"midpoint_timeout": float("inf")}, "midpoint_timeout", "finite"),
    ({"sync_midpoint": 1}, "sync_midpoint", "true or false"),
    ({"scenario": "trajectory"}, "trajectory_file", "required"),
    ({"scenario": "trajectory", "trajectory_file": "/no/such.yaml"}, "trajectory_file",
     "no such file"),
    ({"system_file": "/no/such.yaml"}, "system_file", "no such file"),
    ({"max_period": 0.01}, "max_period", "at least measurement_period"),
    ({"model_dt": 0.5}, "model_dt", "must not exceed"),
    ({"scheme": "held"}, "scheme", "one of"),
    ({"model_integrator": "rk4"}, "model_integrator", "one of"),
    ({"delay.servo_lag": -0.01}, "delay.servo_lag", ">="),
    ({"delay.window": 0}, "delay.window", ">="),
    ({"gains.ks": "big"}, "gains.ks", "a number or a list"),
])
def test_bad_parameters_are_named(given: dict, name: str, text: str) -> None:
    with pytest.raises(ParameterError) as info:
        validate(given)
    assert str(info.value).startswith(f"parameter '{name}'"), str(info.value)
    assert text in str(info.value)


@pytest.mark.parametrize(("given", "name", "text"), [
    ({"gains.ks": [0.1, 0.2]}, "gains.ks", "got shape (2,)"),
    ({"gains.lambda": [1.0, -1.0, 1.0]}, "gains.lambda", "positive definite"),
    ({"gains.gamma": [0.0]}, "gains.gamma", "positive definite"),
])
def test_bad_gains_are_named(given: dict, name: str, text: str) -> None:
    p = validate(given)
    with pytest.raises(ParameterError) as info:
        p.gains(16, 12)
    assert str(info.value).startswith(f"parameter '{name}'") and text in str(info.value)


def test_simulate_json_single_and_all(capsys, tmp_path: Path) -> None:
    assert simulate_cli.main(["--duration", "0.01", "--json"]) == 0
    one = json.loads(capsys.readouterr().out)
    for key in simulate_cli.PRINTED:
        assert key in one
    assert one["steps"] == round(0.01 / 3.5e-4) and one["failure"] is None
    assert 15.0 < one["rmse_mm"] < 18.3  # starts at the 18.2 mm step and falls
    out = tmp_path / "run.npz"
    assert simulate_cli.main(["--scenario", "tracking", "--controller", "all", "--duration",
                              "0.008", "--json", "--output", str(out)]) == 0
    many = json.loads(capsys.readouterr().out)
    assert sorted(many) == ["adaptive", "baseline", "nominal", "oracle"]
    assert many["adaptive"]["steps"] == 20  # dt 4e-4 for tracking
    for mode in many:
        data = np.load(tmp_path / f"run_{mode}.npz")
        for key in ("t", "x", "x_d", "e", "u", "S", "theta_hat", "V"):
            assert key in data.files
        assert data["theta_hat"].shape == (21, 12) and data["u"].shape == (21, 3)


def test_simulate_text_table_and_errors(capsys, tmp_path: Path) -> None:
    assert simulate_cli.main(["--controller", "all", "--duration", "0.005"]) == 0
    text = capsys.readouterr().out
    assert "paper RMSE" in text and "125.60" in text and "[baseline]" in text
    assert "real_time_factor" in text
    bad = tmp_path / "bad.yaml"
    bad.write_text("trajectory: {type: constant}\n")
    assert simulate_cli.main(["--trajectory", str(bad), "--duration", "0.005"]) == 2
    assert "trajectory.position" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        simulate_cli.main(["--duration", "-1"])


def test_every_schema_parameter_reaches_the_parameters(monkeypatch) -> None:
    """A parameter is one schema entry: without a field of its own it is in ``values``."""
    from ccr_common.params import Param, Schema
    from ccr_controller import params

    schema = Schema(params.NODE_NAME, [*params.SCHEMA, Param("leak", "double", 0.5, "1/s",
                                                              minimum=0.0)])
    monkeypatch.setattr(params, "SCHEMA", schema)
    p = validate({"leak": 2})
    assert p.values["leak"] == 2.0 and p.values["tension_bound"] == p.tension_bound == 20.0
    assert validate({}).values["leak"] == 0.5
    with pytest.raises(ParameterError, match="'leak'"):
        validate({"leak": -1.0})
