"""What a sampled controller sees (systems/sensor_model.py): seeded Gaussian noise on (q, η) and a delay of
whole periods, against independent references: the sample statistics, the same controller evaluated on the
state K periods earlier, a run without the sensor."""

import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_mm.scenario import ScenarioError, load_scenario
from drake_mm.sim.run import run_scenario
from drake_mm.station.closed_loop import build_closed_loop, make_controller
from drake_mm.station.station import make_station
from drake_mm.systems.sensor_model import GaussianTicks, SampledSensor

PERIOD = 0.002


def _measurements(sensor, x, ticks):
    """measured_state at the ticks k = 0..ticks−1 with the input held at x (no delay: direct feedthrough)."""
    context = sensor.CreateDefaultContext()
    sensor.GetInputPort("reduced_state").FixValue(context, x)
    out = []
    for k in range(ticks):
        context.SetTime(k * PERIOD)
        out.append(sensor.GetOutputPort("measured_state").Eval(context))
    return np.array(out)


def test_the_noise_has_the_asked_deviation_and_is_reproducible_per_seed():
    """4000 ticks (four noise blocks): the sample mean is x and the sample σ the asked one per component
    (to 5 %: the σ estimate's relative error is ~1/√(2N) = 1.1 %); the same seed gives the same numbers in a
    new sensor, another seed other numbers."""
    sigma = np.array([1e-3, 2e-3, 0.0, 5e-3, 1e-2, 0.05])
    x = np.linspace(-1.0, 1.0, sigma.size)
    make = lambda seed: SampledSensor(PERIOD, sigma, seed, 0, x)   # noqa: E731
    samples = _measurements(make(7), x, 4000)
    noise = samples - x
    np.testing.assert_array_equal(noise[:, 2], 0.0)   # σ = 0: that component untouched
    noisy = sigma > 0
    np.testing.assert_allclose(noise[:, noisy].std(axis=0), sigma[noisy], rtol=0.05)
    assert np.all(np.abs(noise[:, noisy].mean(axis=0)) < 4 * sigma[noisy] / np.sqrt(4000))
    np.testing.assert_array_equal(_measurements(make(7), x, 4000), samples)
    other = _measurements(make(8), x, 4000)
    assert not np.any(other[:, noisy] == samples[:, noisy])
    # Tick k's noise is a function of (seed, k) alone, whatever was drawn before.
    np.testing.assert_array_equal(GaussianTicks(7, sigma.size)(3001), GaussianTicks(7, sigma.size)(3001))


def test_without_noise_and_delay_the_sensor_passes_the_state_bit_for_bit():
    x = np.array([0.1, -2.0, 3.0, 1e-300, -0.0])
    sensor = SampledSensor(PERIOD, np.zeros(5), 3, 0, x)
    np.testing.assert_array_equal(_measurements(sensor, x, 3), np.tile(x, (3, 1)))


def test_in_a_run_the_controller_sees_the_noise_and_the_plant_does_not():
    """In the closed loop at a tick, the sensor's output minus the station's (true) state is σ ⊙ n_k of the
    seed, and two runs with one seed are identical, with two seeds not."""
    text = "{duration: 0.2, controller: {rate: 500, noise: {q: 0.001, eta: 0.01, seed: 11}}}"
    loop = build_closed_loop(load_scenario("paper_5dof", text))
    context = loop.diagram.CreateDefaultContext()
    loop.set_initial_state(context)
    context.SetTime(40 * PERIOD)
    sensor = loop.controller.GetSubsystemByName("sensor")
    seen = sensor.GetOutputPort("measured_state").Eval(sensor.GetMyContextFromRoot(context))
    true = loop.station.GetOutputPort("reduced_state").Eval(loop.station.GetMyContextFromRoot(context))
    sigma = np.concatenate([np.full(5, 0.001), np.full(4, 0.01)])
    np.testing.assert_allclose(seen - true, sigma * GaussianTicks(11, 9)(40), rtol=1e-12, atol=1e-15)
    runs = [run_scenario(load_scenario("paper_5dof", text.replace("seed: 11", f"seed: {seed}")), replay=False)
            for seed in (11, 11, 12)]
    np.testing.assert_array_equal(runs[0].log["tau"], runs[1].log["tau"])
    assert not np.allclose(runs[0].log["tau"], runs[2].log["tau"])
    s = runs[0].summary
    assert (s["control_rate_hz"], s["sensor_noise"], s["sensor_delay_periods"]) == (
        500.0, {"q": 0.001, "eta": 0.01, "seed": 11}, 0)


@pytest.mark.parametrize("kind", ["rac", "qp"])
def test_a_delay_of_k_periods_gives_the_controller_the_state_k_periods_old(kind):
    """Delay K = 3 at 500 Hz: the τ held over [t_k, t_k+1) is the undelayed controller's at the state of tick
    k − K (the initial state before tick K) and the reference of tick k. Without the delay (K = 0) the same
    check fails: the state moves by ~1e-3 per tick."""
    K, ticks = 3, 40
    scenario = load_scenario("paper_5dof", f"{{duration: 0.2, controller: {{kind: {kind}, rate: 500, "
                                           f"delay_periods: {K}}}}}")
    loop = build_closed_loop(scenario)
    simulator = Simulator(loop.diagram)
    loop.set_initial_state(simulator.get_mutable_context())
    simulator.Initialize()
    context = simulator.get_context()
    station_context = loop.station.GetMyContextFromRoot(context)
    controller_context = loop.controller.GetMyContextFromRoot(context)
    states, taus = [], []
    for k in range(ticks):
        simulator.AdvanceTo(k * PERIOD)
        states.append(loop.station.GetOutputPort("reduced_state").Eval(station_context).copy())
        simulator.AdvanceTo((k + 0.5) * PERIOD)   # inside the period: what the hold applies
        taus.append(loop.controller.GetOutputPort("actuation").Eval(controller_context).copy())
    # The oracle: the same controller, unsampled and undelayed, at fixed inputs.
    undelayed = make_station(load_scenario("paper_5dof", f"{{controller: {{kind: {kind}, rate: 500}}}}"))
    inner = make_controller(undelayed).GetSubsystemByName("task_space_qp" if kind == "qp" else "controller")
    oracle_context = inner.CreateDefaultContext()
    x0 = np.concatenate([loop.q0, loop.eta0])

    def oracle(x, t):
        inner.GetInputPort("reduced_state").FixValue(oracle_context, x)
        inner.GetInputPort("task_reference").FixValue(oracle_context, np.concatenate(loop.reference.evaluate(t)))
        return inner.GetOutputPort("actuation").Eval(oracle_context)

    for k in range(ticks):
        expected = oracle(states[k - K] if k >= K else x0, k * PERIOD)
        np.testing.assert_allclose(taus[k], expected, rtol=1e-9, atol=1e-9, err_msg=f"tick {k}")
    moved = max(np.abs(oracle(states[k], k * PERIOD) - taus[k]).max() for k in range(K, ticks))
    assert moved > 1e-3   # the check would see a missing delay


def test_zero_noise_and_no_delay_give_the_numbers_of_no_sensor_bit_for_bit():
    base = run_scenario(load_scenario("paper_5dof", "{duration: 1.0, controller: {rate: 500}}"), replay=False)
    zero = run_scenario(load_scenario("paper_5dof", "{duration: 1.0, controller: {rate: 500, noise: {q: 0, eta: 0, "
                                                    "seed: 5}, delay_periods: 0}}"), replay=False)
    for key in base.log:
        np.testing.assert_array_equal(zero.log[key], base.log[key], err_msg=key)
    different = {k for k in base.summary if base.summary[k] != zero.summary[k]}
    assert different <= {"sensor_noise", "wall_time_s", "realtime_factor"}


@pytest.mark.parametrize("text, words", [
    ("{controller: {kind: qp, noise: {q: -0.1}}}", "controller.noise.q: is -0.1; expected a non-negative number"),
    ("{controller: {kind: qp, noise: {eta: .nan}}}", "controller.noise.eta: is nan; expected a finite number"),
    ("{controller: {kind: qp, noise: {q: [0.1, 0.1]}}}", "controller.noise.q: has 2 values; expected 5 values"),
    ("{controller: {kind: qp, noise: {eta: [0.1, -0.1, 0, 0]}}}", "controller.noise.eta[1]: is -0.1"),
    ("{controller: {kind: qp, noise: {seed: -3}}}", "controller.noise.seed: is -3; expected a non-negative"),
    ("{controller: {kind: qp, delay_periods: 1.5}}", "controller.delay_periods: is 1.5; expected a whole number"),
    ("{controller: {kind: qp, delay_periods: -1}}", "controller.delay_periods: is -1.0; expected a non-negative"),
    ("{controller: {kind: qp, delay_periods: .inf}}", "controller.delay_periods: is inf; expected a finite number"),
    ("{controller: {noise: {q: 0.1}}}", "controller.noise: is given without controller.rate"),
    ("{controller: {delay_periods: 2}}", "controller.delay_periods: is given without controller.rate"),
])
def test_bad_noise_and_delay_are_one_line_naming_the_field(text, words):
    with pytest.raises(ScenarioError, match=re.escape(words)) as raised:
        load_scenario("paper_5dof", text)
    assert "\n" not in str(raised.value)


def test_the_command_line_exits_2_on_a_delay_without_a_rate(tmp_path, capsys):
    from drake_mm.cli.app import main
    code = main(["simulate", "paper_5dof", "--out", str(tmp_path), "--no-replay", "--scenario_text",
                 "{controller: {delay_periods: 2}}"])
    err = capsys.readouterr().err
    assert code == 2 and "controller.delay_periods" in err and err.strip().count("\n") == 0
