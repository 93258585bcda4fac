"""`drake-mm simulate`: run a scenario and write its results."""

import json
import re
from pathlib import Path


def start_viewer(args, live: bool):
    """The Meshcat of a command: live as --meshcat-host/--meshcat-port/--meshcat-open say (its URL
    on stderr), or (not `live`) a recording-only one for replay.html."""
    from drake_mm.viz.meshcat import start_live_meshcat, start_recording_meshcat
    if not live:
        return start_recording_meshcat()
    return start_live_meshcat(host=args.meshcat_host, port=args.meshcat_port, open_to_network=args.meshcat_open)


def _load_target(target: str, scenario_text: str):
    """A scenario (bundled name or file) as given, or a robot description file run under the
    default scenario (`robot: FILE`), --scenario_text supplying at least its goal."""
    import json as json_module

    from drake_mm.scenario.config import ScenarioError
    from drake_mm.scenario.loading import load_scenario, target_kind
    from drake_mm.io.yaml_input import read_untyped
    if not (Path(target).suffix in (".yaml", ".yml") and target_kind(target) == "robot"):
        return load_scenario(target, scenario_text)
    extra = read_untyped(scenario_text, "--scenario_text") if scenario_text.strip() else {}
    if not isinstance(extra, dict):
        raise ScenarioError("--scenario_text", "", "expected a YAML mapping, e.g. '{reference: {goal: [1, 0, 0]}}'")
    if not isinstance(extra.get("reference"), dict) or "goal" not in extra["reference"]:
        raise ScenarioError(target, "reference.goal",
                            "a robot description runs under the default scenario, which needs a goal; give one "
                            "(--scenario_text '{reference: {goal: [...]}}', one number per task row) or write a "
                            f"scenario file with robot: {target}")
    return load_scenario(None, json_module.dumps({**extra, "robot": str(Path(target).resolve())}))


def cmd_simulate(args) -> int:
    from drake_mm.cli.console import NOTES_FILE, QUIET
    from drake_mm.io import atomic_io
    from drake_mm.io.atomic_io import OutputDir
    from drake_mm.sim.run import run_scenario
    console = args.console
    scenario = _load_target(args.scenario, args.scenario_text or "")   # validated: fail before Meshcat starts
    out_dir = Path(args.out) if args.out else Path("out") / Path(str(args.scenario)).stem
    # Asking for a Meshcat port or host is asking for the live viewer.
    wants_live = args.live or args.meshcat_port is not None or args.meshcat_host != "localhost" or args.meshcat_open
    live = wants_live and not args.no_meshcat
    # A live viewer is paced at real time unless told otherwise; pacing never changes the numbers.
    rate = args.realtime_rate if args.realtime_rate is not None else (1.0 if live else None)
    with OutputDir(out_dir) as out:   # writable and ours alone, checked before anything is computed
        # The loading's notes now, so that a run killed mid-way leaves them; all of them after it.
        console.write_notes(out_dir)
        try:
            meshcat = None if args.no_replay and not live else start_viewer(args, live)
        except BaseException:   # e.g. every Meshcat port busy: leave no empty --out behind
            atomic_io.remove(out_dir / NOTES_FILE)
            out.discard()
            raise
        try:
            result = run_scenario(scenario, out_dir, meshcat=meshcat, progress=console.verbosity > QUIET, live=live,
                                  realtime_rate=rate, replay=not args.no_replay)
        except OSError as e:   # summary.json itself (atomic_io names it): no summary lists what was kept
            raise OSError(e.errno, f"{e.filename or 'a result'} could not be written ({e.strerror}); the run's other "
                          f"files may be in {out_dir}/, but no summary lists them") from None
        finally:   # also for a run that ended in a bug: its notes may say why
            try:
                notes = console.write_notes(out_dir)
            except OSError as e:   # a full disk: the summary, written before, says how the run went
                notes, notes_error = None, f"{NOTES_FILE} could not be written ({e.strerror})"
            else:
                notes_error = None
    s = result.summary
    keys = ("status", "reason", "final_task_error_norm", "max_constraint_residual", "sim_time_s", "wall_time_s",
            "realtime_factor", "steps", "derivative_evaluations")
    slip = [k for k in ("max_lateral_slip_speed", "max_longitudinal_slip_speed", "slip_distance")
            if s.get(k) is not None]   # formulation contact
    print(json.dumps({k: s[k] for k in keys + tuple(slip)}, indent=2))
    written = s.get("files", [])
    replay = meshcat is not None and not args.no_replay and "replay.html" in written
    # One line: where everything is (summary.json, log.npz, the plots: see README), what to open; on a
    # full disk what could not be written and what was kept (summary.json always: else OSError above).
    said = [f"drake-mm: results in {out_dir}/"]
    if s.get("output_errors"):
        failed = [e.split(": ", 1) for e in s["output_errors"]]
        why = sorted({re.sub(r"^\[Errno \d+\] ([^:]+).*", r"\1", reason) for _, reason in failed})
        said = [f"drake-mm: could not write {', '.join(name for name, _ in failed)} in {out_dir}/ ({'; '.join(why)}); "
                f"kept {', '.join(written)}"]
    if notes is not None:
        said.append(f"the notes in full in {NOTES_FILE}")
    if notes_error is not None:
        said.append(notes_error)
    if replay:
        said.append(f"play the run: open {(out_dir / 'replay.html').resolve().as_uri()}")
    console.say("; ".join(said))
    if live and args.wait:
        console.say(f"drake-mm: serving {meshcat.web_url()} (the run's animation is loaded) until Ctrl-C")
        try:
            import time
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0 if s["status"] == "ok" else 1


def add_subcommand(sub, name: str, func, summary: str, description: str | None = None):
    """The parser of `drake-mm NAME`, which runs `func(args)`: `summary` in drake-mm's command list,
    `description` (default: the summary) atop its own --help. Every subcommand is made this way."""
    from drake_mm.cli.console import add_verbosity_arguments
    p = sub.add_parser(name, help=summary, description=description or summary)
    add_verbosity_arguments(p)
    p.set_defaults(func=func)
    return p


def add_commands(sub) -> None:
    p = add_subcommand(sub, "simulate", cmd_simulate, "run a scenario (closed loop) and write its results",
                       "Run a scenario and write summary.json, log.npz, the plots, replay.html (Meshcat's "
                       "self-contained playback) and notes.txt (every note in full; the terminal shows one short "
                       "line each) to --out.")
    p.add_argument("scenario", help="bundled scenario name (paper_5dof) or path to a scenario .yaml")
    p.add_argument("--scenario_text", default="",
                   help="YAML merged over the scenario, e.g. '{duration: 2.0, formulation: reduced}'")
    p.add_argument("--out", help="output directory (default: out/<scenario>)")
    p.add_argument("--live", action="store_true",
                   help="watch the run in a live Meshcat viewer (prints its URL), paced at real time unless "
                        "--realtime-rate says otherwise; the numbers are the same as without it")
    p.add_argument("--realtime-rate", type=float, default=None, metavar="R",
                   help="pace the run at R × real time (Drake's target_realtime_rate; 0: as fast as possible; "
                        "default: 1 with --live, else the scenario's simulator_config)")
    p.add_argument("--wait", action="store_true", help="with --live: keep the viewer (its player replays the run) "
                                                       "serving after the run, until Ctrl-C")
    p.add_argument("--no-meshcat", action="store_true",
                   help="no live viewer (the default; overrides --live); replay.html is still written")
    p.add_argument("--no-replay", action="store_true", help="skip replay.html (no Meshcat at all without --live)")
    add_meshcat_arguments(p.add_argument_group("live Meshcat (any of these implies --live)"))


def add_meshcat_arguments(group) -> None:
    """--meshcat-port, --meshcat-host and --meshcat-open (start_viewer reads them), for every
    command with a live viewer."""
    group.add_argument("--meshcat-port", type=int, metavar="N", help=(
        "http port; if N is busy the next free one (up to N+99) is used and named on stderr; 0: any free port "
        "(default: the first free port from 7000)"))
    group.add_argument("--meshcat-host", default="localhost", metavar="HOST", help=(
        "interface to listen on (default: localhost, reachable from this machine only); 0.0.0.0 or '*' opens it "
        "to the network, with a warning"))
    everyone = "anyone who can reach this machine can connect to the viewer; prints a warning"
    group.add_argument("--meshcat-open", action="store_true",
                       help=f"listen on all interfaces (same as --meshcat-host '*'): {everyone}")
