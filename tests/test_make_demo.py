"""`make demo` is the study over the ROS graph: both scenarios, every controller, one folder;
`make demo-offline` the ccr-simulate study. Read from `make -n` (nothing runs)."""

from __future__ import annotations

import shlex
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commands(target: str, *extra: str) -> list[list[str]]:
    done = subprocess.run(["make", "-n", "--no-print-directory", target, *extra], cwd=ROOT,
                          capture_output=True, text=True, timeout=60, check=True)
    words = shlex.split(done.stdout.replace("\\\n", " "), posix=True)
    out, cur = [], None
    for w in words:
        if w.endswith(("/ccr-experiment", "/ccr-simulate")):
            cur = [Path(w).name]
            out.append(cur)
        elif w in ("&&", ";"):
            cur = None
        elif cur is not None:
            if w.endswith(";"):  # the shell's separator glued to the last argument
                cur.append(w[:-1])
                cur = None
            else:
                cur.append(w)
    return out


def test_make_demo_runs_the_graph_study_of_both_scenarios_into_one_folder() -> None:
    from ccr_bringup.experiment_cli import build_parser

    runs = _commands("demo")
    assert [r[0] for r in runs] == ["ccr-experiment", "ccr-experiment"], runs
    parsed = [build_parser().parse_args(r[1:]) for r in runs]
    assert sorted(a.scenario for a in parsed) == ["regulation", "tracking"]
    for a in parsed:
        assert a.controller == "all" and a.graph == "sim_rig" and a.duration == 20.0
        assert a.out == Path("runs/demo") and a.trials == 1
    other = [build_parser().parse_args(r[1:]) for r in _commands("demo", "DEMO_OUT=/tmp/x")]
    assert {a.out for a in other} == {Path("/tmp/x")}


def test_make_demo_offline_keeps_the_offline_study() -> None:
    from ccr_controller.simulate_cli import build_parser

    runs = _commands("demo-offline")
    assert [r[0] for r in runs] == ["ccr-simulate", "ccr-simulate"], runs
    parsed = [build_parser().parse_args(r[1:]) for r in runs]
    assert sorted(a.scenario for a in parsed) == ["regulation", "tracking"]
    assert all(a.controller == "all" for a in parsed)


def test_make_demo_shows_progress_on_a_terminal_only() -> None:
    """`make demo` leaves the progress at auto: bars on a terminal, none in a CI log."""
    from ccr_bringup.experiment_cli import build_parser

    assert {build_parser().parse_args(r[1:]).progress for r in _commands("demo")} == {"auto"}
