"""drake-mm: model, simulate and benchmark wheeled mobile manipulators on Drake.

Examples:
  drake-mm model paper_5dof            # DH table, A(q), S(q), B(q), M(q) in closed form
  drake-mm model paper_5dof --json     # the same, for machines (--latex for papers)
  drake-mm sweep diagrams/sweep_gains.yaml --workers 2   # grid / Monte Carlo, see drake_mm/sweep/runner.py
  drake-mm teleop paper_5dof           # move the task-space target from Meshcat sliders
  drake-mm plot out/a out/b            # redraw a run's plots, or overlay runs (out/compare_a_b/)

Every command takes -q/--quiet (errors only) and -v/--verbose (every note and Drake message in
full); by default each note is one short line and `simulate` writes them in full to notes.txt.
"""

import argparse
import json
import sys

from drake_mm.cli.console import NORMAL, Console, add_verbosity_arguments
from drake_mm.io.errors import InputError, one_line


def _cmd_model(args) -> int:
    from drake_mm.symbolic.closed_form import ClosedFormModel, parse_entries
    from drake_mm.symbolic.printing import as_json, format_latex, format_report
    from drake_mm.model.robot import load_robot

    if args.max_terms is None:
        args.max_terms = 0 if args.latex else 8
    robot = load_robot(args.robot)
    entries = None
    if args.entries is not None:
        try:
            entries = parse_entries(args.entries)
        except ValueError as e:
            raise InputError("drake-mm model", "--entries", str(e)) from None
    # A long derivation says how far it got (stderr: stdout stays the model alone).
    model = ClosedFormModel(robot, entries, progress=lambda line: args.console.say(f"drake-mm model: {line}"))
    if args.json:
        print(json.dumps(as_json(robot, model), indent=2))
    elif args.latex:
        print(format_latex(robot, model, args.digits, args.max_terms, args.factored))
    else:
        print(format_report(robot, model, args.digits, args.max_terms, args.factored))
    return 0


BENCH_EXTRA = "drake-mm bench needs the bench extra: pip install 'drake_mm[bench]'"


def _cmd_bench(args) -> int:
    # Benchmarks live beside the product (benchmarks/, installed as drake_mm.benchmarks) and need
    # Pinocchio and SciPy: reached only here, when the command runs.
    import importlib.util
    if any(importlib.util.find_spec(name) is None for name in ("pinocchio", "scipy")):
        print(BENCH_EXTRA, file=sys.stderr)
        return 2
    try:
        from drake_mm.benchmarks import benchmark
    except ModuleNotFoundError as e:
        if e.name != "drake_mm.benchmarks":
            raise
        print("drake-mm bench: drake_mm.benchmarks is not installed beside drake_mm; in a checkout, "
              "install it editable (bash setup.sh)", file=sys.stderr)
        return 2
    return benchmark.run_from_args(args)


def _int_in(low: int, high: int | None = None):
    """An argparse type: an integer in [low, high] (exit 2 with the range otherwise)."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low or high is not None and value > high:
            raise argparse.ArgumentTypeError(f"expected {low}..{high if high is not None else ''}, got {value}")
        return value
    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="drake-mm", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("model", help="print the kinematic and dynamic model in closed form")
    add_verbosity_arguments(p)
    p.add_argument("robot", help="bundled robot name (paper_5dof) or path to a description .yaml")
    form = p.add_mutually_exclusive_group()
    form.add_argument("--json", action="store_true",
                      help="print JSON (every term, full precision, entries in SymPy/Python syntax)")
    form.add_argument("--latex", action="store_true", help="print LaTeX (amsmath align*) for papers")
    p.add_argument("--digits", type=_int_in(1, 17), default=6, help="significant digits of the coefficients (default 6)")
    p.add_argument("--max-terms", type=_int_in(0), default=None,
                   help="print at most this many terms per entry, the largest first, and say what was left "
                        "out (default 8 for text, 0 = all for --latex)")
    p.add_argument("--factored", action="store_true",
                   help="take sines and cosines of single angles out where that shortens an entry "
                        "(Craig's c23 s4 s5 style for a wrist); default: one trig function per term")
    p.add_argument("--entries", metavar="LIST",
                   help="derive and print only these entries, 1-based, e.g. D[1,1],M[2,3],g[3], for robots whose "
                        "whole D takes minutes (the output says when D and M were left out); entries of A, S, B and "
                        "g take seconds, one of an arm's D or M can take minutes")
    p.set_defaults(func=_cmd_model)
    from drake_mm.cli import simulate as cli_simulate   # noqa: E402 (keeps this module small)
    cli_simulate.add_commands(sub)
    from drake_mm.cli import sweep   # noqa: E402
    sweep.add_command(sub)
    from drake_mm.cli import teleop   # noqa: E402
    teleop.add_command(sub)
    p = sub.add_parser("bench", help="benchmark the closed loop against the plant and a Pinocchio peer",
                       description="Per-evaluation cost against the plant alone, the paper example at matched "
                                   "accuracy against a Pinocchio + solve_ivp peer, the accuracy-vs-cost table of "
                                   "the default integrator, scaling with arm length, memory "
                                   "(drake_mm.benchmarks.benchmark; needs the bench extra).")
    p.add_argument("--json", default="out/benchmark.json", help="where to write the results")
    p.add_argument("--quick", action="store_true", help="fewer calls and links (a smoke run)")
    add_verbosity_arguments(p)
    p.set_defaults(func=_cmd_bench)
    from drake_mm.cli import plot as cli_plot   # noqa: E402
    cli_plot.add_command(sub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    args.console = Console(getattr(args, "verbosity", NORMAL))
    with args.console.capture():   # warnings and Drake's log for this command only, restored after it
        code = _main(args)
    if args.console.shortened and args.console.notes_path is None:   # no notes.txt to point to
        args.console.say("drake-mm: some notes were shortened; -v prints them in full")
    return code


def _main(args) -> int:
    from drake_mm.io import interrupts
    from drake_mm.sim.outcome import traceback_path
    console = args.console
    interrupts.install()   # SIGTERM as Ctrl-C; never twice, never while results are written
    try:
        return args.func(args)
    except InputError as e:
        # One line, naming the file and field; no traceback for a user's mistake.
        console.error(f"drake-mm: error: {e}".replace("\n", " "))
        return 2
    except KeyboardInterrupt:   # before a run started (a started run writes its results and returns)
        console.error(f"drake-mm: {interrupts.reason()}; nothing was written")
        return 130
    except OSError as e:   # e.g. the disk filled up while summary.json itself was written
        console.error(f"drake-mm: error: {' '.join(str(e).split())}")
        return 1
    except Exception as e:
        path = traceback_path(e)
        if path is None:   # not a run's: the interpreter shows the traceback
            raise
        # A bug that ended a run (sim/outcome): the results are written, the traceback is beside them.
        console.error(f"drake-mm: error: {type(e).__name__} (a bug, not the physics): {one_line(e)}; the results so "
                      f"far and the full traceback are in {path.parent}/ (see {path.name})")
        return 1
    finally:
        interrupts.uninstall()
