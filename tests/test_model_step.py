"""The model source's step against the paper's explicit Euler at 3.5e-4 s, over 20 s of the rig's
loop (the offline rig loop: the plant driven by the displacements through the servos, 20 ms
from measurement to actuation): the shipped linearly implicit step keeps the plant's midpoint
and the displacements sent within a stated bound of the reference's, and a step made too
coarse is caught by the same check."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller.params import LINEAR_IMPLICIT_DT
from ccr_controller.simulation import SimulationConfig, SimulationResult, simulate
from ccr_model.config import default_system_path, load_system
from ccr_model.rig import REGULATION_DT
from ccr_model.statics import solve_equilibrium

#: s, from measurement to actuation in these runs (the sim_rig graph's median)
DELAY = 0.02
#: s, the start left out of the comparison, as the tail metrics do (the transient from 20 mm,
#: where 1 ms of timing is 0.2 mm of midpoint)
SETTLED = 2.0
#: the bounds after SETTLED, per scheme: the midpoint [m] and the displacements [m] sent,
#: against the reference run's; and the tail's RMSE within 10 % of the reference's
BOUNDS = {"two_dof": (0.1e-3, 0.5e-6), "paper": (0.4e-3, 3.0e-6)}


def _run(rig, scheme: str, **controller) -> SimulationResult:
    chain, q0 = rig
    return simulate(chain, SimulationConfig(scenario="tracking", mode="nominal",
                                            state_source="model", command_delay=DELAY,
                                            record_every=25,
                                            controller={"scheme": scheme, **controller}), q0)


def _departures(run: SimulationResult, ref: SimulationResult) -> tuple[float, float, str]:
    """(max midpoint departure, max displacement departure) after SETTLED, and why the run
    cannot be compared ('' when it can)."""
    if run.failure is not None:
        return np.inf, np.inf, run.failure
    if run.t.shape != ref.t.shape:
        return np.inf, np.inf, f"{run.t.shape[0]} samples against {ref.t.shape[0]}"
    after = ref.t >= SETTLED
    dx = np.linalg.norm(run.x - ref.x, axis=1)[after].max()
    dS = np.linalg.norm(run.S - ref.S, axis=1)[after].max()
    return float(dx), float(dS), ""


@pytest.fixture(scope="module")
def rig():
    chain = load_system(default_system_path())
    return chain, solve_equilibrium(chain).q


@pytest.fixture(scope="module")
def references(rig):
    return {scheme: _run(rig, scheme, model_integrator="euler", model_dt=REGULATION_DT)
            for scheme in BOUNDS}


@pytest.mark.parametrize("scheme", sorted(BOUNDS))
def test_the_shipped_step_keeps_to_the_explicit_reference(rig, references, scheme) -> None:
    ref = references[scheme]
    assert ref.failure is None
    run = _run(rig, scheme)  # the shipped step: linear_implicit at LINEAR_IMPLICIT_DT
    dx, dS, why = _departures(run, ref)
    assert not why, why
    bound_x, bound_S = BOUNDS[scheme]
    assert dx <= bound_x, f"midpoint {1e3 * dx:.3f} mm from the reference's"
    assert dS <= bound_S, f"displacements {1e6 * dS:.3f} um from the reference's"
    tail, ref_tail = run.metrics["tail_rmse_mm"], ref.metrics["tail_rmse_mm"]
    assert abs(tail - ref_tail) <= 0.1 * ref_tail, (tail, ref_tail)


@pytest.mark.parametrize("scheme", sorted(BOUNDS))
def test_a_step_made_too_coarse_fails_the_check(rig, references, scheme) -> None:
    """Three times the shipped step is past the Baumgarte closure's limit (studies/
    gain_stability.py): the check above must refuse it."""
    run = _run(rig, scheme, model_dt=3 * LINEAR_IMPLICIT_DT)
    dx, dS, why = _departures(run, references[scheme])
    bound_x, bound_S = BOUNDS[scheme]
    assert why or dx > bound_x or dS > bound_S
