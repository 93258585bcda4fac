"""drake-mm: model, simulate and benchmark wheeled mobile manipulators on Drake.

Examples:
  drake-mm model paper_5dof            # DH table, A(q), S(q), B(q), M(q) in closed form
  drake-mm model paper_5dof --json     # the same, for machines
  drake-mm sweep diagrams/sweep_gains.yaml --workers 2   # grid / Monte Carlo, see drake_mm/sweep.py
  drake-mm teleop paper_5dof           # move the task-space target from Meshcat sliders
"""

import argparse
import json
import sys

from drake_mm.schema_check import InputError


def _cmd_model(args) -> int:
    from drake_mm.closed_form import ClosedFormModel, dh_table_rows, format_report
    from drake_mm.model import load_robot

    robot = load_robot(args.robot)
    model = ClosedFormModel(robot)
    if args.json:
        print(json.dumps({"robot": robot.name, "dh_convention": robot.description.dh_convention,
                          "base_kind": robot.description.base.kind, "dh_table": dh_table_rows(robot),
                          **model.as_dict()}, indent=2))
    else:
        print(format_report(robot, model))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="drake-mm", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("model", help="print the kinematic and dynamic model in closed form")
    p.add_argument("robot", help="bundled robot name (paper_5dof) or path to a description .yaml")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=_cmd_model)
    from drake_mm import cli_simulate   # noqa: E402 (keeps this module small)
    cli_simulate.add_commands(sub)
    from drake_mm import sweep   # noqa: E402
    sweep.add_command(sub)
    from drake_mm import teleop   # noqa: E402
    teleop.add_command(sub)
    from drake_mm import benchmark   # noqa: E402
    benchmark.add_command(sub)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    # Our warnings (a far goal, ...) name their field already; the source line adds nothing.
    print(f"drake-mm: warning: {message}".replace("\n", " "), file=sys.stderr if file is None else file)


def main(argv=None) -> int:
    import warnings
    warnings.showwarning = _one_line_warning
    from drake_mm import interrupts
    args = build_parser().parse_args(argv)
    interrupts.install()   # SIGTERM as Ctrl-C; never twice, never while results are written
    try:
        return args.func(args)
    except InputError as e:
        # One line, naming the file and field; no traceback for a user's mistake.
        print(f"drake-mm: error: {e}".replace("\n", " "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:   # before a run started (a started run writes its results and returns)
        print(f"drake-mm: {interrupts.reason()}; nothing was written", file=sys.stderr)
        return 130
    except OSError as e:   # e.g. the disk filled up while summary.json itself was written
        print(f"drake-mm: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 1
    finally:
        interrupts.uninstall()


if __name__ == "__main__":
    sys.exit(main())
