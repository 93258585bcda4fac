"""Each formulation gets its own integrator unless the scenario sets one (scenario/config.py
FORMULATION_INTEGRATORS, chosen from `drake-mm bench`'s accuracy-vs-cost table)."""

import pytest

from drake_mm.scenario.config import FORMULATION_INTEGRATORS
from drake_mm.scenario.loading import load_scenario, merge_scenario_text


def _integrator(scenario):
    return scenario.simulator_config.integration_scheme, scenario.simulator_config.accuracy


@pytest.mark.parametrize("formulation", ["projection", "reduced", "contact"])
def test_a_scenario_that_sets_no_integrator_gets_its_formulations(formulation):
    assert _integrator(load_scenario("paper_5dof", f"{{formulation: {formulation}}}")) == \
        FORMULATION_INTEGRATORS[formulation]
    # A later pass that changes the formulation changes the integrator with it, both ways.
    reduced = merge_scenario_text(load_scenario("paper_5dof"), "{formulation: reduced}")
    assert _integrator(reduced) == FORMULATION_INTEGRATORS["reduced"]
    assert _integrator(merge_scenario_text(reduced, f"{{formulation: {formulation}}}")) == \
        FORMULATION_INTEGRATORS[formulation]


def test_a_scenario_that_sets_the_scheme_or_the_accuracy_keeps_both():
    assert _integrator(load_scenario("paper_5dof", "{formulation: reduced, simulator_config: {accuracy: 1e-7}}")) \
        == ("runge_kutta3", 1e-7)
    assert _integrator(load_scenario("paper_5dof", "{formulation: reduced, simulator_config: "
                                                   "{integration_scheme: runge_kutta5}}")) == ("runge_kutta5", 1e-6)
    # diagrams/puma560_diffdrive.yaml sets its accuracy: another formulation keeps it.
    assert _integrator(load_scenario("puma560_diffdrive", "{formulation: reduced}")) == ("runge_kutta3", 2e-7)
    assert FORMULATION_INTEGRATORS["reduced"] != FORMULATION_INTEGRATORS["projection"]
