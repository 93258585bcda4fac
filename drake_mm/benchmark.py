"""`drake-mm bench`: what the closed loop costs, measured in one run so ratios hold.

Prints a table and writes JSON:
  - the plant alone: MultibodyPlant.EvalTimeDerivatives (the floor);
  - the closed-loop diagram's derivative evaluation, per formulation, and its ratio to the floor;
  - the paper example end to end at matched accuracy (final-state error vs a tight reference);
  - a peer: the same reduced dynamics and control law with Pinocchio + scipy's solve_ivp
    (the `bench` extra installs `pin` and scipy), at the tolerance giving the same error;
  - scaling with arm length (generated planar arms of 2..16 links);
  - peak memory of the run.
Timings interleave the measured thing with the floor, round by round, and report
medians of per-round values, so a busy machine shifts both alike.
"""

import json
import resource
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drake_mm.description import load_description
from drake_mm.plant_builder import add_robot
from drake_mm.scenario import load_scenario
from drake_mm.simulate import run_scenario
from drake_mm.station import build_station, set_initial_state

TOLERANCES = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]


def _plant_floor(description):
    """A callable evaluating the plant's own time derivatives at a fresh state each call."""
    plant = MultibodyPlant(time_step=0.0)
    add_robot(plant, description)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    plant.get_applied_generalized_force_input_port().FixValue(context, np.zeros(plant.num_velocities()))
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, plant.num_multibody_states())

    def evaluate(i):
        x[0] = 1e-9 * i   # a new state every call (set through the context, so caches invalidate)
        context.SetContinuousState(x)
        plant.EvalTimeDerivatives(context)
    return evaluate


def _diagram_eval(scenario):
    station = build_station(scenario)
    context = station.diagram.CreateDefaultContext()
    set_initial_state(station, context)
    context.SetTime(1.0)
    x = context.get_continuous_state_vector().CopyToVector()

    def evaluate(i):
        x[0] = 1e-9 * i
        context.SetContinuousState(x)
        station.diagram.EvalTimeDerivatives(context)
    return evaluate


def per_call_us(functions: dict, calls: int = 400, rounds: int = 7) -> dict:
    """Median over rounds of µs per call, the functions interleaved within each round."""
    samples = {name: [] for name in functions}
    for f in functions.values():
        f(0)
    for r in range(rounds):
        for name, f in functions.items():
            start = time.perf_counter()
            for i in range(calls):
                f(r * calls + i)
            samples[name].append((time.perf_counter() - start) / calls * 1e6)
    return {name: statistics.median(v) for name, v in samples.items()}


def _final_state_error(result, reference) -> float:
    return float(np.max(np.abs(result.log["q"][-1] - reference.log["q"][-1])))


def _matched_run(make_scenario, reference, target):
    """The loosest accuracy whose final-state error vs `reference` is ≤ target."""
    chosen = None
    for accuracy in TOLERANCES:
        result = run_scenario(make_scenario(accuracy))
        err = _final_state_error(result, reference)
        chosen = (accuracy, result, err)
        if err <= target:
            break
    return chosen


def generated_arm_description(links: int) -> str:
    """A differential-drive base (the paper's Pioneer box) with a planar arm of `links`
    revolute joints, 318 mm and 0.2 kg in all, as description YAML."""
    length, mass = 318.0 / links, 0.2 / links
    rows = "\n".join(f"  - {{name: theta{4 + i}, type: revolute, alpha: 0, a: {length:.6g}, theta: 0, d: 0}}"
                     for i in range(links))
    arm = "\n".join(f"  - {{joint: theta{4 + i}, mass: {mass:.6g}, box: [{length:.6g}, 50, 50], "
                    f"center_of_mass: [{-length / 2:.6g}, 0, 0]}}" for i in range(links))
    return f"""name: planar_arm_{links}
length_unit: mm
joints:
  - {{name: d1, type: prismatic, alpha: -pi/2, a: 0, theta: 0, d: 0}}
  - {{name: d2, type: prismatic, alpha: pi/2, a: 0, theta: -pi/2, d: 0}}
  - {{name: theta3, type: revolute, alpha: 0, a: 0, theta: 0, d: 237}}
{rows}
links:
  - {{joint: theta3, mass: 9.0, box: [445, 393, 237], center_of_mass: [0, 0, -118.5]}}
{arm}
base: {{joints: [d1, d2, theta3], kind: differential_drive}}
world_from_frame0: {{rotation: !Rpy {{deg: [0, 90, 0]}}}}
task: {{kind: planar_posture}}
"""


def _scaling(links_list, calls):
    out = []
    for links in links_list:
        path = Path(tempfile.gettempdir()) / f"drake_mm_bench_arm{links}.yaml"
        path.write_text(generated_arm_description(links))
        description = load_description(path)
        n = description.num_positions
        q0 = [0.0, 0.0, 0.0] + [0.3] + [0.2] * (links - 1)
        eta0 = [0.1] * (n - 1)
        scenario = load_scenario("paper_5dof", f"{{robot: {path}, initial_positions: {q0}, "
                                               f"initial_velocities: {eta0}, reference: {{goal: [0.6, 0.3, 0.8]}}}}")
        times = per_call_us({"plant": _plant_floor(description), "diagram": _diagram_eval(scenario)}, calls)
        out.append({"links": links, "dof": n, "plant_us": times["plant"], "diagram_us": times["diagram"],
                    "ratio": times["diagram"] / times["plant"]})
    return out


def run_benchmark(quick: bool = False) -> dict:
    calls = 150 if quick else 400
    description = load_description("paper_5dof")
    results = {"machine": {"python": sys.version.split()[0]}}

    # 1-2. Per-evaluation cost against the plant alone.
    functions = {"plant": _plant_floor(description)}
    for formulation in ("projection", "reduced"):
        functions[formulation] = _diagram_eval(load_scenario("paper_5dof", f"{{formulation: {formulation}}}"))
    times = per_call_us(functions, calls)
    results["per_evaluation_us"] = times
    results["ratio_to_plant"] = {k: times[k] / times["plant"] for k in ("projection", "reduced")}

    # 3. The paper example end to end at matched accuracy (log every step: no forced steps).
    def drake_scenario(accuracy, formulation="projection"):
        return load_scenario("paper_5dof", f"{{formulation: {formulation}, log_period: 0.0, "
                                           f"simulator_config: {{integration_scheme: runge_kutta5, accuracy: {accuracy}}}}}")
    reference = run_scenario(drake_scenario(1e-12, "reduced"))
    target = 1e-6
    accuracy, run, err = _matched_run(drake_scenario, reference, target)
    tracemalloc.start()   # a separate run: tracing slows Python down several times
    run_scenario(drake_scenario(accuracy))
    _, peak_python = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    default = run_scenario(load_scenario("paper_5dof"))
    s = run.summary
    results["paper_example"] = {
        "target_final_state_error": target, "accuracy": accuracy, "final_state_error": err,
        "wall_time_s": s["wall_time_s"], "steps": s["steps"], "derivative_evaluations": s["derivative_evaluations"],
        "realtime_factor": s["realtime_factor"], "final_task_error_norm": s["final_task_error_norm"],
        "peak_task_error_norm": s["peak_task_error_norm"],
        "max_constraint_residual": s["max_constraint_residual"],
        "scenario_default": {k: default.summary[k] for k in ("integration_scheme", "accuracy", "wall_time_s",
                                                             "derivative_evaluations", "final_task_error_norm",
                                                             "max_constraint_residual")}
        | {"final_state_error": _final_state_error(default, reference)},
    }
    results["memory"] = {"peak_python_alloc_mb": peak_python / 1e6,
                         "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}

    # 4. The peer, if installed.
    try:
        from drake_mm.peer_pinocchio import PinocchioClosedLoop
    except ImportError as e:
        results["peer"] = {"skipped": f"{e}; install with pip install -e '.[bench]'"}
    else:
        peer = PinocchioClosedLoop(description, load_scenario("paper_5dof"))
        final_ref = reference.log["q"][-1]
        chosen = None
        for tol in TOLERANCES:
            out = peer.run(rtol=tol, atol=tol)
            err_peer = float(np.max(np.abs(out["x"][-1][:5] - final_ref)))
            chosen = (tol, out, err_peer)
            if err_peer <= target:
                break
        tol, out, err_peer = chosen
        x = np.concatenate([reference.log["q"][len(reference.log["q"]) // 3], reference.log["eta"][len(reference.log["q"]) // 3]])
        rhs_us = per_call_us({"peer": lambda i: peer.rhs(1.0, x + 1e-12 * i), "plant": _plant_floor(description)},
                             calls)
        results["peer"] = {"tolerance": tol, "final_state_error": err_peer, "wall_time_s": out["wall_time_s"],
                           "rhs_evaluations": out["nfev"], "rhs_us": rhs_us["peer"],
                           "rhs_ratio_to_plant": rhs_us["peer"] / rhs_us["plant"],
                           "final_task_error_norm": out["final_task_error_norm"],
                           "wall_time_ratio_drake_mm_over_peer": s["wall_time_s"] / out["wall_time_s"]}

    # 5. Scaling with the number of arm links.
    results["scaling"] = _scaling([2, 4, 8] if quick else [2, 4, 8, 16], max(calls // 2, 50))
    two, last = results["scaling"][0], results["scaling"][-1]
    results["scaling_ratio_last_over_2_links"] = last["diagram_us"] / two["diagram_us"]
    return results


def format_table(r: dict) -> str:
    t = r["per_evaluation_us"]
    lines = ["drake_mm benchmark (medians over interleaved rounds)", "",
             f"  plant alone EvalTimeDerivatives      {t['plant']:8.1f} us   (floor)",
             f"  closed loop, projection formulation  {t['projection']:8.1f} us   {r['ratio_to_plant']['projection']:5.1f} x floor",
             f"  closed loop, reduced formulation     {t['reduced']:8.1f} us   {r['ratio_to_plant']['reduced']:5.1f} x floor",
             ""]
    p = r["paper_example"]
    lines += [f"  paper example, final-state error <= {p['target_final_state_error']:g} vs runge_kutta5 @ 1e-12:",
              f"    drake_mm runge_kutta5 accuracy {p['accuracy']:g}: wall {p['wall_time_s']:.3f} s, {p['steps']} steps, "
              f"{p['derivative_evaluations']} evaluations, realtime x{p['realtime_factor']:.1f}, "
              f"state error {p['final_state_error']:.1e}, final task error {p['final_task_error_norm']:.1e}, "
              f"peak {p['peak_task_error_norm']:.3g}, max |A^T qdot| {p['max_constraint_residual']:.1e}"]
    d = p["scenario_default"]
    lines.append(f"    scenario default ({d['integration_scheme']} @ {d['accuracy']:g}): wall {d['wall_time_s']:.3f} s, "
                 f"{d['derivative_evaluations']} evaluations, state error {d['final_state_error']:.1e}, "
                 f"final task error {d['final_task_error_norm']:.1e}, max |A^T qdot| {d['max_constraint_residual']:.1e}")
    peer = r["peer"]
    if "skipped" in peer:
        lines.append(f"    peer: skipped ({peer['skipped']})")
    else:
        lines.append(f"    peer Pinocchio + solve_ivp RK45 tol {peer['tolerance']:g}: wall {peer['wall_time_s']:.3f} s, "
                     f"{peer['rhs_evaluations']} rhs, {peer['rhs_us']:.1f} us/rhs ({peer['rhs_ratio_to_plant']:.1f} x floor), "
                     f"state error {peer['final_state_error']:.1e}")
        lines.append(f"    wall time drake_mm / peer = {peer['wall_time_ratio_drake_mm_over_peer']:.2f}")
    lines += ["", "  scaling (differential drive + planar arm):", "    links  dof   plant us   diagram us   ratio"]
    for row in r["scaling"]:
        lines.append(f"    {row['links']:5d} {row['dof']:4d} {row['plant_us']:10.1f} {row['diagram_us']:12.1f} {row['ratio']:7.1f}")
    lines.append(f"    {r['scaling'][-1]['links']}-link / 2-link per evaluation: {r['scaling_ratio_last_over_2_links']:.2f}")
    m = r["memory"]
    lines += ["", f"  memory: peak Python allocations {m['peak_python_alloc_mb']:.1f} MB during the paper run, "
                  f"max RSS {m['max_rss_mb']:.0f} MB"]
    return "\n".join(lines)


def add_arguments(parser) -> None:
    parser.add_argument("--json", default="out/benchmark.json", help="where to write the results")
    parser.add_argument("--quick", action="store_true", help="fewer calls and links (a smoke run)")


def run_from_args(args) -> int:
    results = run_benchmark(quick=args.quick)
    print(format_table(results))
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=2, default=float) + "\n")
    print(f"\nwrote {path}")
    return 0


def add_command(sub) -> None:
    """Registers `drake-mm bench`."""
    import argparse
    p = sub.add_parser("bench", help="benchmark the closed loop against the plant and a Pinocchio peer",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(p)
    p.set_defaults(func=run_from_args)


def main(argv=None) -> int:
    import argparse
    parser = argparse.ArgumentParser(prog="drake-mm bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return run_from_args(parser.parse_args(argv))
