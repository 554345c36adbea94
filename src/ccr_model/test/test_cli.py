"""`ccr-model` CLI: equilibrium, modes, bench, simulate; bad input exits 2 with one line."""

from __future__ import annotations

import csv
import importlib.metadata as md
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ccr_model.cli import main
from ccr_model.modes import natural_frequencies
from ccr_model.plant import Plant
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.task import task


def _run(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    code = main(argv, out=out)
    return code, out.getvalue()


def _cantilever_yaml(tmp_path: Path, make_beam) -> Path:
    data = {"gravity": [0.0, 0.0, -9.81],
            "bodies": [make_beam(length=0.5, radius=0.002, order=2, modes=("ky", "kz"))],
            "tendons": [{"name": "t1", "body": "beam", "offset": [0.0, 0.0015]}],
            "task_point": {"body": "beam", "X": 0.5}}
    path = tmp_path / "cantilever.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_equilibrium_json(rig_path: Path, rig, rig_eq) -> None:
    code, text = _run(["equilibrium", str(rig_path), "--json"])
    assert code == 0
    data = json.loads(text)
    assert set(data) == {"q", "tips", "task_point", "multipliers", "residual"}
    np.testing.assert_allclose(data["q"], rig_eq.q, atol=1e-9)
    assert len(data["multipliers"]) == 12 and data["residual"] < 1e-8
    assert set(data["tips"]) == {"arm1", "arm2", "rod"}
    kin = ChainState(rig, rig_eq.q)
    np.testing.assert_allclose(data["task_point"], task(rig, kin).x, atol=1e-9)
    np.testing.assert_allclose(data["tips"]["arm2"], kin.bodies[1].tip.g[:3, 3], atol=1e-9)
    assert data["task_point"][2] == pytest.approx(0.3509, abs=1e-3)


def test_equilibrium_with_tensions(rig_path: Path, rig) -> None:
    code, text = _run(["equilibrium", str(rig_path), "--tension", "u1=2.0",
                       "--tension", "u3=-1.5", "--json"])
    assert code == 0
    data = json.loads(text)
    eq = solve_equilibrium(rig, np.array([2.0, 0.0, -1.5]))
    np.testing.assert_allclose(data["q"], eq.q, atol=1e-9)
    _, plain = _run(["equilibrium", str(rig_path), "--tension", "u2=0.5"])
    assert "u1 = 0 N, u2 = 0.5 N, u3 = 0 N" in plain
    assert "task point (rod, X = 0.11 m)" in plain and "tip of arm1" in plain


def test_equilibrium_text(rig_path: Path) -> None:
    code, text = _run(["equilibrium", str(rig_path)])
    assert code == 0
    line = next(ln for ln in text.splitlines() if ln.startswith("task point"))
    x, y, z = (float(v) for v in line.split("[")[1].split("]")[0].split(","))
    assert (x, y, z) == pytest.approx((0.3145, 0.0, 0.3509), abs=1e-3)
    assert "joint 0 (arm1:tip - rod:base)" in text


def test_modes_json(rig_path: Path, rig, rig_eq) -> None:
    code, text = _run(["modes", str(rig_path), "--count", "3", "--json"])
    assert code == 0
    f = json.loads(text)["frequencies_hz"]
    assert len(f) == 3
    np.testing.assert_allclose(f, natural_frequencies(rig, rig_eq.q, rig_eq.multipliers)[:3],
                               rtol=1e-6)
    code, text = _run(["modes", str(rig_path)])  # default: all there are (4 < 6)
    assert code == 0 and text.count(" Hz") == 4


def test_bench_json(rig_path: Path) -> None:
    code, text = _run(["bench", str(rig_path), "--calls", "20", "--json"])
    assert code == 0
    data = json.loads(text)
    for key in ("dynamics_us", "plant_step_us"):
        assert data[key]["calls"] == 20
        assert 0.0 < data[key]["median"] <= data[key]["p90"]
    assert data["integrator"] == "semi_implicit" and (data["n"], data["n_c"]) == (16, 12)
    code, text = _run(["bench", str(rig_path), "--calls", "3", "--integrator", "euler"])
    assert code == 0 and "plant step (euler" in text and "median" in text


def test_simulate_cantilever_from_straight(tmp_path: Path, make_beam) -> None:
    path = _cantilever_yaml(tmp_path, make_beam)
    out = tmp_path / "run.csv"
    code, _ = _run(["simulate", str(path), "--duration", "0.05", "--dt", "0.001",
                    "--sample", "0.01", "--start", "straight", "--tension", "t1=0.2",
                    "--csv", str(out)])
    assert code == 0
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["t", "x", "y", "z"]
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(data[:, 0], np.arange(6) * 0.01, atol=1e-12)
    np.testing.assert_allclose(data[0, 1:], [0.5, 0.0, 0.0], atol=1e-12)
    # the same run by hand: rk4 (the CLI's default), q = 0 at rest, t1 = 0.2 N held
    from ccr_model.config import load_system

    chain = load_system(path)
    plant = Plant(chain, integrator="rk4")
    q, qd = np.zeros(chain.n), np.zeros(chain.n)
    for _ in range(50):
        q, qd = plant.step(q, qd, np.array([0.2]), 0.001)
    np.testing.assert_allclose(data[-1, 1:], task(chain, ChainState(chain, q)).x, atol=1e-8)
    assert data[-1, 3] != 0.0 and abs(data[-1, 2]) < 1e-12


def test_simulate_rig_from_equilibrium(rig_path: Path, rig, rig_eq) -> None:
    out = io.StringIO()
    code = main(["simulate", str(rig_path), "--duration", "0.02", "--sample", "0.01",
                 "--tension", "u1=1.0", "--csv", "-"], out=out)
    assert code == 0
    rows = list(csv.reader(io.StringIO(out.getvalue())))
    assert rows[0] == ["t", "x", "y", "z"] and len(rows) == 4
    start = np.array(rows[1][1:], dtype=float)
    np.testing.assert_allclose(start, task(rig, ChainState(rig, rig_eq.q)).x, atol=1e-8)
    assert np.linalg.norm(np.array(rows[-1][1:], dtype=float) - start) > 1e-7  # u1 acts


@pytest.mark.parametrize(("args", "words"), [
    (["equilibrium", "{rig}", "--tension", "u9=1"], "tendon 'u9' is not a tendon of this system"),
    (["equilibrium", "{rig}", "--tension", "u4=1"], "tendon 'u4' is not actuated"),
    (["equilibrium", "{rig}", "--tension", "u1"], "expected NAME=NEWTONS"),
    (["equilibrium", "{rig}", "--tension", "u1=strong"], "not a number of newtons"),
    (["equilibrium", "{rig}", "--tension", "u1=1", "--tension", "u1=2"], "more than once"),
    (["equilibrium", "{tmp}/missing.yaml"], "missing.yaml: cannot read"),
    (["modes", "{tmp}/bad.yaml"], "bad.yaml: key 'bodies[0].lenght'"),
    (["simulate", "{rig}", "--duration", "0.1", "--sample", "0.0015", "--csv", "-"],
     "whole multiple of --dt"),
    (["simulate", "{rig}", "--duration", "0.1", "--start", "straight", "--csv", "-"],
     "--start straight"),
    (["simulate", "{rig}", "--duration", "0.01", "--csv", "{tmp}/no/such/dir/x.csv"],
     "cannot write"),
])
def test_bad_input_exits_2_with_a_message(args, words, rig_path, rig_dict, tmp_path,
                                          capsys) -> None:
    bad = {**rig_dict, "bodies": [dict(rig_dict["bodies"][0]), *rig_dict["bodies"][1:]]}
    bad["bodies"][0]["lenght"] = bad["bodies"][0].pop("length")
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(bad))
    argv = [a.format(rig=rig_path, tmp=tmp_path) for a in args]
    out = io.StringIO()
    assert main(argv, out=out) == 2
    err = capsys.readouterr().err
    assert err.startswith("ccr-model: error: ") and words in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert out.getvalue() == ""


def test_argparse_errors_exit_2(rig_path: Path, capsys) -> None:
    for argv in (["simulate", str(rig_path), "--duration", "1", "--integrator", "leapfrog",
                  "--csv", "-"],
                 ["simulate", str(rig_path), "--csv", "-"],
                 ["modes", str(rig_path), "--count", "0"],
                 ["bench", str(rig_path), "--calls", "many"],
                 []):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
    assert "Traceback" not in capsys.readouterr().err


def test_console_script(rig_path: Path, tmp_path: Path) -> None:
    """The installed entry point: a real process, exit codes, no traceback on bad input."""
    (ep,) = [e for e in md.distribution("ccr_model").entry_points
             if e.group == "console_scripts" and e.name == "ccr-model"]
    assert ep.value == "ccr_model.cli:main"
    exe = Path(sys.executable).with_name("ccr-model")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "ccr_model.cli"]
    ok = subprocess.run([*cmd, "modes", str(rig_path), "--json", "--count", "1"],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["frequencies_hz"][0] == pytest.approx(2.83, abs=0.05)
    bad_file = tmp_path / "typo.yaml"
    bad_file.write_text("bodies: []\ngravity: [0, 0, -9.81]\n")
    bad = subprocess.run([*cmd, "equilibrium", str(bad_file)], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2
    assert "typo.yaml: key 'bodies'" in bad.stderr and "Traceback" not in bad.stderr
