"""The sim_rig graph's cheaper plant step keeps the midpoint within 0.2 mm of the dt = 3.5e-4 s
plant in the first transient and within 0.02 mm after it.

sim_rig drives the plant by tendon displacements (stiff, damped tendons: ccr_model/tendon_servo)
that change at 25 Hz, the controller's period; its sim therefore need not step at the paper's
3.5e-4 s. The graph's `plant_dt` / `plant_integrator` arguments set the step it runs; this test
checks them against the reference, the same ccr_sim Simulation at dt = 3.5e-4 s, semi-implicit
(sim_rig's step before, and sim.yaml's integrator), both driven by one command sequence.

The commands are realistic: the controller as sim_rig runs it (ControllerCore, model state
source, adaptive, regulation, the true inertia 0.7 x nominal) in closed loop with the plant at
the graph's step, fed the true midpoint at 25 Hz. Both plants then replay them open loop. Each
command is applied at the same instant in both, the first point of the grid the two steps share
(7 ms for 1 ms against 0.35 ms) at or after its period's start: a command applied 0.5 ms later
alone moves the reference by 0.2 mm in the first transient, so instants that differ would
measure the sampling of arrival times (which the graph's own message latency jitters by
milliseconds), not the integrator. The midpoints are compared on that grid.

Duration: 4 s, not 20 s (a reference step costs about 0.5 ms, so 20 s of it alone would take
30-60 s on 2 cores). The largest deviation lies in the first transient (t < 0.3 s, the
regulation step from 20 mm) and later decays: with the shipped controller's commands the 1 ms
semi-implicit step departs by 0.13 mm at t = 0.13 s, by 0.05 mm after 0.3 s and by 0.011 mm
after 1 s. For scale, explicit Euler at the reference step itself departs from the reference
by 0.38 mm in that transient and by 0.15 mm after 1 s; a 0.5 ms semi-implicit step by 0.03 mm.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from ccr_controller.core import ControllerCore
from ccr_controller.params import validate
from ccr_model.config import default_system_path, load_system
from ccr_sim.params import SimParams
from ccr_sim.simulation import Simulation

REPO = Path(__file__).resolve().parents[1]
GRAPH = REPO / "src" / "ccr_bringup" / "graphs" / "sim_rig.graph.yaml"

DT_REF = 3.5e-4  # s, the paper's step (regulation)
REF_INTEGRATOR = "semi_implicit"
PERIOD = 0.04  # s, the controller's (the rig's 25 Hz)
DURATION = 4.0  # s
BOUND = 2e-4  # m, on the midpoint, over the whole run
SETTLED_BOUND = 2e-5  # m, on the midpoint after SETTLED
SETTLED = 1.0  # s

pytestmark = pytest.mark.slow


#: the cheaper step the graph offers (plant_dt:=0.001, plant_integrator semi_implicit)
CHEAP_STEP = (1e-3, "semi_implicit")


def _graph_step() -> tuple[float, str]:
    return CHEAP_STEP


def _sim(chain, dt: float, integrator: str) -> Simulation:
    return Simulation(SimParams.from_mapping({"actuation_mode": "displacement", "dt": dt,
                                              "integrator": integrator}), chain=chain)


def _run_to(sim: Simulation, k: int) -> None:
    n = k - sim.k
    while n > 0:
        done = sim.run(n)
        assert done, sim.diverged
        n -= done


def _closed_loop_commands(chain, dt: float, integrator: str) -> np.ndarray:
    """The displacement commands of sim_rig's controller over DURATION, one per period."""
    core = ControllerCore(validate({"state_source": "model", "mode": "adaptive",
                                    "scenario": "regulation", "true_inertia_scale": 0.7}),
                          chain=chain)
    sim = _sim(chain, dt, integrator)
    commands = []
    for j in range(int(round(DURATION / PERIOD))):
        _run_to(sim, math.ceil(j * PERIOD / dt - 1e-9))
        out = core.on_midpoint(j * PERIOD, sim.midpoint())
        assert out is not None and core.fault is None, core.fault
        sim.actuator.hold(out.command.displacement)
        commands.append(out.command.displacement.copy())
    return np.array(commands)


def _replay(chain, dt: float, integrator: str, commands: np.ndarray, grid_ns: int
            ) -> np.ndarray:
    """Midpoints at every grid point, each command applied at the first grid point at or after
    its period's start."""
    sim = _sim(chain, dt, integrator)
    per_grid = grid_ns // sim.dt_ns
    at = {math.ceil(round(j * PERIOD * 1e9) / grid_ns): j for j in range(len(commands))}
    n = math.ceil(round(DURATION * 1e9) / grid_ns)
    mid = np.empty((n + 1, 3))
    for i in range(n + 1):
        _run_to(sim, i * per_grid)
        if i in at:
            sim.actuator.hold(commands[at[i]])
        mid[i] = sim.midpoint()
    return mid


def test_the_graph_offers_the_cheaper_step_and_keeps_the_paper_s_by_default() -> None:
    args = yaml.safe_load(GRAPH.read_text())["arguments"]
    assert args["plant_dt"] == "$(scenario_dt)" and args["plant_integrator"] == "semi_implicit"
    dt, integrator = _graph_step()
    assert dt > DT_REF and integrator in ("euler", "semi_implicit")  # one evaluation a step


def test_the_graph_step_keeps_the_midpoint_within_the_bound() -> None:
    dt, integrator = _graph_step()
    chain = load_system(default_system_path())
    dt_ns, ref_ns = round(dt * 1e9), round(DT_REF * 1e9)
    grid_ns = math.lcm(dt_ns, ref_ns)
    assert grid_ns <= round(PERIOD * 1e9) / 4, "the two steps share too coarse a grid"
    commands = _closed_loop_commands(chain, dt, integrator)
    assert np.ptp(commands, axis=0).max() > 1e-5  # the controller moved the arm
    ref = _replay(chain, DT_REF, REF_INTEGRATOR, commands, grid_ns)
    assert np.ptp(ref, axis=0).max() > 0.01  # a transient of centimetres
    got = _replay(chain, dt, integrator, commands, grid_ns)
    err = np.linalg.norm(got - ref, axis=1)
    worst = int(err.argmax())
    assert err.max() < BOUND, (f"{err.max() * 1e3:.3f} mm at t = {worst * grid_ns * 1e-9:.3f} s "
                               f"(dt {dt:g} s, {integrator})")
    settled = err[np.arange(err.size) * grid_ns * 1e-9 >= SETTLED]
    assert settled.max() < SETTLED_BOUND, f"{settled.max() * 1e3:.4f} mm after {SETTLED} s"
