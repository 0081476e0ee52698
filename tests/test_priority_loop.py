"""The closed loop flies a degraded allocation (this sample's closest wrench), never the
stale forces of an older sample, while ``allocation.priority = "exact"`` holds them."""

from __future__ import annotations

import numpy as np
import pytest

from studies.errors import ScenarioError
from studies.loop.closed_loop import simulate
from studies.scenario import Scenario

# rope 1 cut at 0.2 s and a 12 N bound: the survivors cannot give the nominal attitude;
# allocation.priority decides (the default failure response would choose force-first)
CUT = Scenario.paper().with_values({
    "simulation.duration": 0.6, "allocation.max_force": 12.0,
    "failure_response.prioritised": False,
    "failures": [{"agent": 0, "time": 0.2, "kind": "rope_cut", "detection_delay": 0.0}]})
FORCES = [f"F{i}_{c}" for i in range(1, 5) for c in "xyz"]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_the_loop_flies_degraded_forces_and_holds_only_without_priority():
    exact = simulate(CUT, "sqp").timeseries
    graceful = simulate(CUT.with_values({"allocation.priority": "force-first"}),
                        "sqp").timeseries
    held = exact.alloc_status.to_numpy() == "infeasible"
    degraded = graceful.alloc_status.to_numpy() == "degraded"
    assert held.sum() >= 3 and degraded.sum() >= 3
    assert not (graceful.alloc_status == "infeasible").any()
    f_exact, f_graceful = exact[FORCES].to_numpy(), graceful[FORCES].to_numpy()
    # without priority an infeasible sample repeats the previous sample's forces (the cut
    # rope zeroed)
    rows = np.flatnonzero(held)
    np.testing.assert_array_equal(f_exact[rows, 3:], f_exact[rows - 1, 3:])
    # with it, each degraded sample flies its own answer
    rows = np.flatnonzero(degraded)
    assert np.all(np.abs(f_graceful[rows] - f_graceful[rows - 1]).max(axis=1) > 1e-9)
    assert np.all(graceful.loc[degraded, ["F1_x", "F1_y", "F1_z"]].to_numpy() == 0.0)


def test_a_bad_priority_in_the_scenario_raises_the_scenario_error_naming_the_field():
    with pytest.raises(ScenarioError, match="allocation.priority"):
        Scenario.paper().with_values({"allocation.priority": "torque-first"})
