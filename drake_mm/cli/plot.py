"""`drake-mm plot OUT_DIR [OUT_DIR ...]`: redraw a run's plots in place, or overlay several runs."""

from pathlib import Path

from drake_mm.viz import plots
from drake_mm.viz.plot_data import load_run


def _cmd_plot(args) -> int:
    from drake_mm.io.atomic_io import OutputDir

    names = [Path(d).resolve().name for d in args.out_dirs]   # each run's label (RunData.label)
    if args.out:
        target = Path(args.out)
    elif len(args.out_dirs) == 1:
        target = Path(args.out_dirs[0])
    else:
        target = Path(args.out_dirs[0]).resolve().parent / ("compare_" + "_".join(names)[:80])
    # A writer of run files like simulate: its lock is held before a log is read, so a plot never draws
    # a log that a run into the same directory is replacing (the run's summary would list the old plots).
    new = not target.exists()
    with OutputDir(target, "--out") as out:
        try:
            runs = [load_run(d) for d in args.out_dirs]
        except BaseException:   # a compare directory made for runs that cannot be read: not left behind
            if new:
                out.discard()
            raise
        labels = [r.label for r in runs]
        if len(set(labels)) < len(labels):   # same directory names: tell them apart by their paths
            for run, d in zip(runs, args.out_dirs):
                run.label = str(Path(d))
        written = plots.write_plots(target, runs)
        if len(runs) == 1:
            log = runs[0].log
            if "task_error_names" in log and "task_units" in log:
                written.append(plots.plot_posture_error(
                    target, log["t"], log["task_error"], [str(n) for n in log["task_error_names"]],
                    [str(u) for u in log["task_units"]], f"Posture error, {runs[0].label}"))
    args.console.say(f"drake-mm: {len(written)} plots in {target}/ ({', '.join(p.name for p in written)})")
    return 0


def add_command(sub) -> None:
    from drake_mm.cli.simulate import add_subcommand
    p = add_subcommand(sub, "plot", _cmd_plot, "redraw a run's plots, or overlay several runs",
                       "Redraw the plots of a run directory (log.npz) in place, or overlay several runs (labelled "
                       "by their directory names) to compare formulations, gains or robots: "
                       + ", ".join(plots.PLOT_FILES) + ".")
    p.add_argument("out_dirs", nargs="+", metavar="OUT_DIR", help="output directories of `drake-mm simulate`")
    p.add_argument("--out", help="where the plots go (default: the run's directory; for several runs "
                                 "compare_<names>/ beside the first)")
