"""What a step costs beyond its evaluations: the monitor per step and the gather after the run.

For each formulation, the paper example at the scenario defaults is advanced to its duration
with the run's RunMonitor and with no monitor at all, interleaved round by round in one
process (a busy machine shifts both alike); the monitor's cost per step is the median of
(wall with − wall without) / steps, and beside it the time spent inside its calls. The gather (per-step log, resampled log, summary facts)
is timed on the monitored run.

    python -m drake_mm.benchmarks.step_cost [--rounds 7]
"""

import argparse
import statistics
import time

from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.outcome import RunOutcome
from drake_mm.sim.simulator import gather, prepare_simulator
from drake_mm.station.closed_loop import build_closed_loop


def _advance(station, monitored: bool):
    """(wall of AdvanceTo in s, s spent inside the monitor's calls, simulator, monitor) for one run
    from the initial state."""
    simulator, monitor = prepare_simulator(station)
    spent = [0.0]
    if monitored:
        def timed(context):   # the monitor's own time: robust to a busy machine, unlike a difference of walls
            start = time.perf_counter()
            status = monitor(context)
            spent[0] += time.perf_counter() - start
            return status
        simulator.set_monitor(timed)
    else:
        simulator.clear_monitor()
    simulator.Initialize()
    spent[0] = 0.0
    start = time.perf_counter()
    simulator.AdvanceTo(station.scenario.duration)
    return time.perf_counter() - start, spent[0], simulator, monitor


def step_cost(formulation: str, rounds: int = 7, scenario_text: str = "") -> dict:
    """The monitor's and the gather's cost on the paper example (scenario defaults).

    Returns:
        {monitor_us_per_step, gather_ms, loop_without_monitor_ms, steps, derivative_evaluations, ...}
    """
    overrides = f"{{formulation: {formulation}{', ' + scenario_text if scenario_text else ''}}}"
    station = build_closed_loop(load_scenario("paper_5dof", overrides))
    with_monitor, without, gathers, inside = [], [], [], []
    steps = evaluations = None
    for _ in range(rounds):
        wall_off, _, _, _ = _advance(station, monitored=False)
        wall_on, spent, simulator, monitor = _advance(station, monitored=True)
        integrator = simulator.get_integrator()
        steps, evaluations = integrator.get_num_steps_taken(), integrator.get_num_derivative_evaluations()
        with_monitor.append(wall_on)
        without.append(wall_off)
        inside.append(spent / steps * 1e6)
        start = time.perf_counter()
        gather(station, simulator, monitor, RunOutcome(), wall_on)
        gathers.append(time.perf_counter() - start)
    per_step = [(a - b) / steps * 1e6 for a, b in zip(with_monitor, without)]
    return {"formulation": formulation, "steps": steps, "derivative_evaluations": evaluations,
            "loop_with_monitor_ms": statistics.median(with_monitor) * 1e3,
            "loop_without_monitor_ms": statistics.median(without) * 1e3,
            "monitor_us_per_step": statistics.median(per_step), "monitor_call_us_per_step": statistics.median(inside),
            "gather_ms": statistics.median(gathers) * 1e3,
            "integration_scheme": station.scenario.simulator_config.integration_scheme,
            "accuracy": station.scenario.simulator_config.accuracy}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds; medians are reported")
    args = parser.parse_args(argv)
    print("formulation  integrator                 steps  evals  loop w/o monitor  monitor/step (in its calls)  gather")
    for formulation in ("projection", "reduced"):
        r = step_cost(formulation, args.rounds)
        print(f"{formulation:11s} {r['integration_scheme'] + ' @ ' + format(r['accuracy'], 'g'):26s} {r['steps']:5d} "
              f"{r['derivative_evaluations']:6d} {r['loop_without_monitor_ms']:13.1f} ms {r['monitor_us_per_step']:9.1f} us "
              f"({r['monitor_call_us_per_step']:5.1f} us) {r['gather_ms']:10.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
