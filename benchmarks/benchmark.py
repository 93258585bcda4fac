"""`drake-mm bench`: what the closed loop costs, measured in one run so ratios hold.

Prints a table and writes JSON:
  - the plant alone: MultibodyPlant.EvalTimeDerivatives (the floor);
  - the closed-loop diagram's derivative evaluation, per formulation, and its ratio to the floor;
  - the paper example end to end at matched accuracy (final-state error vs a tight reference);
  - a peer: the same reduced dynamics and control law with Pinocchio + scipy's solve_ivp
    (peer_pinocchio.py; the `bench` extra installs `pin` and scipy), at the tolerance giving
    the same error;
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

from drake_mm.io import atomic_io
from drake_mm.benchmarks.peer_pinocchio import PinocchioClosedLoop
from drake_mm.benchmarks.qp_tick import format_qp_tick, run_qp_tick
from drake_mm.benchmarks.step_cost import step_cost
from drake_mm.model.loader import load_description
from drake_mm.model.plant_builder import add_robot
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario
from drake_mm.sim.simulator import FIRST_SAME_AS_LAST
from drake_mm.station.closed_loop import build_closed_loop

TOLERANCES = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]

# What a formulation's default integrator (scenario/config.FORMULATION_INTEGRATORS) must meet on
# the paper example; the drift targets hold the projection only (the reduced plant keeps
# Aᵀq̇ = 0 by construction): accuracy_table picks each formulation's cheapest setting that does.
DEFAULT_TARGETS = {"final_task_error_norm": 1e-6, "peak_error_vs_analytic": 2e-6,
                   "max_constraint_residual": 1e-7, "constraint_drift_distance": 1e-6}
PROJECTION_ONLY = ("max_constraint_residual", "constraint_drift_distance")
MARGIN = 1.5   # a default meets each target with this factor to spare on the paper example
# The projection's step-end drift target holds on these too (6-7-DOF arms on a differential drive).
ARM_CHECKS = ("puma560_diffdrive", "planar_arm_4")
DEFAULT_CANDIDATES = [(scheme, accuracy) for scheme in ("runge_kutta3", "bogacki_shampine3", "runge_kutta5")
                      for accuracy in (1e-4, 1e-5, 2e-6, 1e-6, 1e-7)]
# The targets of issue 23 (`drake-mm bench` prints each figure beside its target).
TARGETS = {"per_evaluation_us": 30.0, "monitor_us_per_step": 15.0, "gather_ms": 5.0,
           "wall_over_peer": {"projection": 0.9, "reduced": 0.5}}


def analytic_peak_error(scenario) -> float:
    """Peak |r̃| of the paper example: on the line r̃ = ė0 t e^{−4t} (K0 = 16, K1 = 8, η0 = 0), peak |ė0|/(4e)."""
    from drake_mm.model.robot import Robot
    from drake_mm.model.description_cache import cached_description
    ref = scenario.reference
    r0 = Robot(cached_description(scenario.robot)).task_pose(np.asarray(scenario.initial_positions, float))
    return float(np.linalg.norm((np.asarray(ref.goal) - r0) / ref.duration) / (4 * np.e))


def accuracy_table(formulations=("projection", "reduced"), candidates=None) -> dict:
    """Cost and accuracy of each (scheme, accuracy) on the paper example (evaluations, wall, final
    task error, peak error vs the analytic peak, step-end drift and drift distance), and per
    formulation the cheapest that meets DEFAULT_TARGETS with MARGIN to spare (and, for the
    projection, the step-end drift target on ARM_CHECKS). Cost: the evaluations, plus one per step
    for a scheme whose log is evaluated after the run (not first-same-as-last)."""
    rows = []
    analytic = analytic_peak_error(load_scenario("paper_5dof"))
    for scheme, accuracy in candidates or DEFAULT_CANDIDATES:
        for formulation in formulations:
            s = run_scenario(load_scenario("paper_5dof", f"{{formulation: {formulation}, simulator_config: "
                                                         f"{{integration_scheme: {scheme}, accuracy: {accuracy}}}}}")).summary
            measured = {"final_task_error_norm": s["final_task_error_norm"],
                        "peak_error_vs_analytic": abs(s["peak_task_error_norm"] - analytic),
                        "max_constraint_residual": s["max_constraint_residual"],
                        "constraint_drift_distance": s["constraint_drift_distance"]}
            held = {k: v for k, v in DEFAULT_TARGETS.items() if formulation == "projection" or k not in PROJECTION_ONLY}
            rows.append({"scheme": scheme, "accuracy": accuracy, "formulation": formulation, **measured,
                         "derivative_evaluations": s["derivative_evaluations"], "steps": s["steps"],
                         "wall_time_s": s["wall_time_s"],
                         "meets": s["status"] == "ok" and all(measured[k] <= v / MARGIN for k, v in held.items())})
    for row in rows:
        # A scheme that is not first-same-as-last has each step's log evaluated after the run (sim/log.py).
        row["cost"] = row["derivative_evaluations"] + (0 if row["scheme"] in FIRST_SAME_AS_LAST else row["steps"])
    cheapest, arm_checks = {}, []
    for formulation in formulations:
        meeting = sorted((r for r in rows if r["formulation"] == formulation and r["meets"]), key=lambda r: r["cost"])
        best = None
        for row in meeting:
            if formulation == "projection":   # the drift target on 6-7-DOF arms too
                checks = [dict(_arm_drift(name, row["scheme"], row["accuracy"]), scheme=row["scheme"],
                               accuracy=row["accuracy"]) for name in ARM_CHECKS]
                arm_checks += checks
                if not all(c["max_constraint_residual"] <= DEFAULT_TARGETS["max_constraint_residual"] for c in checks):
                    continue
            best = row
            break
        cheapest[formulation] = None if best is None else {
            "integration_scheme": best["scheme"], "accuracy": best["accuracy"], "evaluations": best["derivative_evaluations"],
            "cost": best["cost"]}
    return {"rows": rows, "analytic_peak_error": analytic, "targets": DEFAULT_TARGETS, "margin": MARGIN,
            "arm_checks": arm_checks, "cheapest_meeting_targets": cheapest}


def _arm_drift(name: str, scheme: str, accuracy: float) -> dict:
    """The projection's step-end drift of a 6-7-DOF arm on a differential drive at (scheme, accuracy)."""
    if name == "planar_arm_4":   # 7 DOF: the generated planar arm of 4 links on the paper's base
        path = Path(tempfile.gettempdir()) / "drake_mm_bench_arm4.yaml"
        path.write_text(generated_arm_description(4))
        text = (f"robot: {path}, initial_positions: [0, 0, 0, 0.3, 0.2, 0.2, 0.2], initial_velocities: "
                f"[0.1, 0.1, 0.1, 0.1, 0.1, 0.1], reference: {{goal: [0.6, 0.3, 0.8]}}, ")
        scenario = load_scenario("paper_5dof", f"{{{text}simulator_config: {{integration_scheme: {scheme}, "
                                               f"accuracy: {accuracy}}}}}")
    else:
        scenario = load_scenario(name, f"{{simulator_config: {{integration_scheme: {scheme}, accuracy: {accuracy}}}}}")
    s = run_scenario(scenario).summary
    return {"robot": name, "max_constraint_residual": s["max_constraint_residual"],
            "constraint_drift_distance": s["constraint_drift_distance"], "status": s["status"]}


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
    station = build_closed_loop(scenario)
    context = station.diagram.CreateDefaultContext()
    station.set_initial_state(context)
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


def _loosest(run_at, error_of, target):
    """(tolerance, run, error): the loosest of TOLERANCES whose run's error is ≤ target (else the tightest),
    so that drake_mm and the peer are compared at the same accuracy."""
    for tolerance in TOLERANCES:
        run = run_at(tolerance)
        error = error_of(run)
        if error <= target:
            break
    return tolerance, run, error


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
    accuracy, run, err = _loosest(lambda a: run_scenario(drake_scenario(a)),
                                  lambda result: _final_state_error(result, reference), target)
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

    # 4. The peer at the loosest tolerance that meets the same target.
    peer = PinocchioClosedLoop(description, load_scenario("paper_5dof"))
    final_ref = reference.log["q"][-1]
    tol, out, err_peer = _loosest(lambda t: peer.run(rtol=t, atol=t),
                                  lambda o: float(np.max(np.abs(o["x"][-1][:5] - final_ref))), target)
    x = np.concatenate([reference.log["q"][len(reference.log["q"]) // 3], reference.log["eta"][len(reference.log["q"]) // 3]])
    rhs_us = per_call_us({"peer": lambda i: peer.rhs(1.0, x + 1e-12 * i), "plant": _plant_floor(description)},
                         calls)
    results["peer"] = {"tolerance": tol, "final_state_error": err_peer, "wall_time_s": out["wall_time_s"],
                       "rhs_evaluations": out["nfev"], "rhs_us": rhs_us["peer"],
                       "rhs_ratio_to_plant": rhs_us["peer"] / rhs_us["plant"],
                       "final_task_error_norm": out["final_task_error_norm"],
                       "wall_time_ratio_drake_mm_over_peer": s["wall_time_s"] / out["wall_time_s"]}

    # 4b. The paper example at the scenario's defaults, both formulations, against the peer at rtol 1e-6,
    # interleaved round by round: the ratio of each round, then the median (a shared machine).
    defaults, rounds = {f: {"walls": [], "run_scenario_s": [], "ratios": []} for f in ("projection", "reduced")}, 5
    peer_walls = []
    for _ in range(rounds):
        peer_walls.append(peer.run(rtol=1e-6, atol=1e-6)["wall_time_s"])
        for formulation, d in defaults.items():
            start = time.perf_counter()
            summary = run_scenario(load_scenario("paper_5dof", f"{{formulation: {formulation}}}")).summary
            d["run_scenario_s"].append(time.perf_counter() - start)
            d["walls"].append(summary["wall_time_s"])
            d["ratios"].append(summary["wall_time_s"] / peer_walls[-1])
            d["summary"] = summary
    peer_wall = statistics.median(peer_walls)
    results["peer"]["rtol_1e-6_wall_time_s"] = peer_wall
    for formulation, d in defaults.items():
        summary = d.pop("summary")
        defaults[formulation] = {
            "wall_time_s": statistics.median(d["walls"]), "run_scenario_s": statistics.median(d["run_scenario_s"]),
            "wall_time_ratio_over_peer_rtol_1e-6": statistics.median(d["ratios"]),
            "runs_per_second_one_worker": 1.0 / statistics.median(d["run_scenario_s"]),   # build + simulate + summarize
            **{k: summary[k] for k in ("integration_scheme", "accuracy", "steps", "derivative_evaluations",
                                       "final_task_error_norm", "peak_task_error_norm", "max_constraint_residual",
                                       "constraint_drift_distance")}}
    results["scenario_defaults"] = defaults
    # 4c. What a step costs beyond its evaluations: the monitor and the gather (step_cost.py).
    results["step_cost"] = {f: step_cost(f, rounds=3 if quick else 7) for f in ("projection", "reduced")}
    results["targets"] = TARGETS
    if not quick:
        results["accuracy_table"] = accuracy_table()

    # 5. Scaling with the number of arm links.
    results["scaling"] = _scaling([2, 4, 8] if quick else [2, 4, 8, 16], max(calls // 2, 50))
    two, last = results["scaling"][0], results["scaling"][-1]
    results["scaling_ratio_last_over_2_links"] = last["diagram_us"] / two["diagram_us"]
    results["qp_tick"] = run_qp_tick(quick)   # benchmarks/qp_tick.py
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
    lines.append(f"    peer Pinocchio + solve_ivp RK45 tol {peer['tolerance']:g}: wall {peer['wall_time_s']:.3f} s, "
                 f"{peer['rhs_evaluations']} rhs, {peer['rhs_us']:.1f} us/rhs ({peer['rhs_ratio_to_plant']:.1f} x floor), "
                 f"state error {peer['final_state_error']:.1e}")
    lines.append(f"    wall time drake_mm / peer = {peer['wall_time_ratio_drake_mm_over_peer']:.2f}")
    lines += ["", "  paper example at the scenario defaults (median of 5 interleaved rounds; peer RK45 at rtol = atol = 1e-6):"]
    for formulation, d in r["scenario_defaults"].items():
        lines.append(f"    {formulation:10s} {d['integration_scheme']} @ {d['accuracy']:g}: wall {d['wall_time_s']:.3f} s, "
                     f"{d['derivative_evaluations']} evaluations, final task error {d['final_task_error_norm']:.1e}, "
                     f"max |A^T qdot| {d['max_constraint_residual']:.1e}, drift {d['constraint_drift_distance']:.1e} m, "
                     f"{d['wall_time_ratio_over_peer_rtol_1e-6']:.2f} x the peer's wall; "
                     f"{d['runs_per_second_one_worker']:.2f} runs/s per worker")
    lines += _target_lines(r)
    if "accuracy_table" in r:
        a = r["accuracy_table"]
        targets = a["targets"]
        lines += ["", f"  accuracy vs cost on the paper example (targets: final error <= {targets['final_task_error_norm']:g}, "
                      f"|peak - analytic {a['analytic_peak_error']:.6f}| <= {targets['peak_error_vs_analytic']:g}; projection: "
                      f"max |A^T qdot| <= {targets['max_constraint_residual']:g} m/s, "
                      f"drift <= {targets['constraint_drift_distance']:g} m):",
                  "    scheme             accuracy  formulation  evals   cost   wall s   final err  peak diff  max res   drift m   meets"]
        for row in a["rows"]:
            lines.append(f"    {row['scheme']:18s} {row['accuracy']:8.0e}  {row['formulation']:11s} "
                         f"{row['derivative_evaluations']:6d} {row['cost']:6d} {row['wall_time_s']:8.3f}   {row['final_task_error_norm']:.1e}"
                         f"    {row['peak_error_vs_analytic']:.1e}   {row['max_constraint_residual']:.1e}   "
                         f"{row['constraint_drift_distance']:.1e}   {'yes' if row['meets'] else 'no'}")
        for c in a["arm_checks"]:
            lines.append(f"    projection {c['scheme']} @ {c['accuracy']:g} on {c['robot']}: max |A^T qdot| "
                         f"{c['max_constraint_residual']:.1e} m/s, drift {c['constraint_drift_distance']:.1e} m")
        for formulation, best in a["cheapest_meeting_targets"].items():
            chosen = "none" if best is None else (f"{best['integration_scheme']} @ {best['accuracy']:g} "
                                                  f"({best['evaluations']} evaluations, cost {best['cost']})")
            lines.append(f"    cheapest meeting the targets x {a['margin']:g}, {formulation}: {chosen}")
    lines += ["", "  scaling (differential drive + planar arm):", "    links  dof   plant us   diagram us   ratio"]
    for row in r["scaling"]:
        lines.append(f"    {row['links']:5d} {row['dof']:4d} {row['plant_us']:10.1f} {row['diagram_us']:12.1f} {row['ratio']:7.1f}")
    lines.append(f"    {r['scaling'][-1]['links']}-link / 2-link per evaluation: {r['scaling_ratio_last_over_2_links']:.2f}")
    lines += [""] + format_qp_tick(r["qp_tick"])
    m = r["memory"]
    lines += ["", f"  memory: peak Python allocations {m['peak_python_alloc_mb']:.1f} MB during the paper run, "
                  f"max RSS {m['max_rss_mb']:.0f} MB"]
    return "\n".join(lines)


def _target_lines(r: dict) -> list[str]:
    """Each timed figure of issue 23 beside its target and the peer, measured in this run."""
    t, peer, cost, defaults = r["targets"], r["peer"], r["step_cost"], r["scenario_defaults"]
    lines = ["", "  targets (measured in this run | target | peer | ratio):"]
    for formulation in ("projection", "reduced"):
        us = r["per_evaluation_us"][formulation]
        lines.append(f"    per evaluation, {formulation:10s}  {us:8.1f} us   <= {t['per_evaluation_us']:g} us   "
                     f"peer rhs {peer['rhs_us']:.1f} us   {us / peer['rhs_us']:.2f} x the peer  "
                     f"{'met' if us <= t['per_evaluation_us'] else 'not met'}")
    for formulation, c in cost.items():
        lines.append(f"    monitor per step, {formulation:10s} {c['monitor_us_per_step']:6.1f} us  <= "
                     f"{t['monitor_us_per_step']:g} us  (in its calls {c['monitor_call_us_per_step']:.1f} us; "
                     f"{c['integration_scheme']}, {c['steps']} steps, loop without it {c['loop_without_monitor_ms']:.1f} ms)"
                     f"  {'met' if c['monitor_us_per_step'] <= t['monitor_us_per_step'] else 'not met'}")
        lines.append(f"    gather after the run, {formulation:10s} {c['gather_ms']:5.1f} ms  <= {t['gather_ms']:g} ms  "
                     f"{'met' if c['gather_ms'] <= t['gather_ms'] else 'not met'}")
    for formulation, d in defaults.items():
        ratio, target = d["wall_time_ratio_over_peer_rtol_1e-6"], t["wall_over_peer"][formulation]
        lines.append(f"    paper run at the defaults, {formulation:10s} {d['wall_time_s'] * 1e3:6.1f} ms  "
                     f"<= {target:g} x the peer   peer {peer['rtol_1e-6_wall_time_s'] * 1e3:.1f} ms   "
                     f"{ratio:.2f} x the peer  {'met' if ratio <= target else 'not met'}")
    return lines


def run_from_args(args) -> int:
    """`drake-mm bench --json PATH [--quick]`: measure, print the table, write the JSON."""
    path = Path(args.json)
    if path.is_dir():   # checked before minutes of measuring, not after
        raise atomic_io.OutputError("--json", str(path), "is a directory; expected a file name such as "
                                    "out/benchmark.json")
    atomic_io.check_output_dir(path.parent, "--json")
    results = run_benchmark(quick=args.quick)
    print(format_table(results))
    atomic_io.write_text(path, json.dumps(results, indent=2, default=float) + "\n")
    print(f"\nwrote {path}")
    return 0
