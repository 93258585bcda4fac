"""The README's promises: its Python example runs, its commands name real things."""

import re
from pathlib import Path

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


def test_python_example_runs(tmp_path, monkeypatch):
    """Every Python block but "Build on the station"'s, which tests/test_station.py runs and checks what it
    computes; in a directory of its own, as the examples write out/."""
    from test_station import _station_section_code
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    station = _station_section_code()
    assert station in blocks
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        if block != station:
            exec(compile(block, "README.md", "exec"), {})


def test_first_two_commands_are_setup_and_tests():
    commands = re.findall(r"```bash\n(.*?)```", README, flags=re.S)[:2]
    assert commands[0].strip() == "bash setup.sh && .venv/bin/drake-mm simulate paper_5dof"
    assert commands[1].strip() == ".venv/bin/python -m pytest -q"
    ci = (Path(__file__).resolve().parent.parent / ".ci" / "run").read_text()
    assert "bash setup.sh" in ci and ".venv/bin/python -m pytest -q" in ci


ROOT = Path(__file__).resolve().parent.parent
# README commands that take minutes or need a server the test does not have: checked to parse
# (their files exist, their options are real), not run; so is a teleop without --duration (it
# runs until Ctrl-C).
NOT_RUN = {
    "sweep diagrams/sweep_mismatch.yaml --dask tcp://127.0.0.1:8786": "needs an existing Dask scheduler",
    "sweep diagrams/sweep_gains.yaml --bench": "a benchmark (minutes)",
    "sweep diagrams/sweep_bench.yaml --bench": "a benchmark (minutes)",
    "sweep diagrams/sweep_contact.yaml --workers 2": "15 contact runs (minutes; tests/test_contact.py runs its cases)",
    "bench": "a benchmark (minutes)",
    # The same scenario is run by a test that checks more of it than the exit status.
    "simulate paper_5dof --no-replay --scenario_text {formulation: contact}":
        "tests/test_contact.py (paper_runs: contact at the default time step 0.001, status ok and the ideal's path)",
    "simulate tiago": "tests/test_robot_file.py (test_tiago_pose_scenario_converges[projection]: the goal reached)",
    # The limit scenarios: tests/test_limit_scenarios.py runs each under both controllers in-process.
    "simulate paper_5dof_joint_limit --out out/limit_rac": "tests/test_limit_scenarios.py runs it",
    "simulate paper_5dof_joint_limit --scenario_text {controller: {kind: qp}} --out out/limit_qp":
        "tests/test_limit_scenarios.py runs it",
    "plot out/limit_rac out/limit_qp": "overlays the two runs above (tests/test_plots.py overlays runs)",
    "simulate tiago_low_reach --out out/low_rac": "tests/test_limit_scenarios.py runs it",
    "simulate tiago_low_reach --scenario_text {controller: {kind: qp}} --out out/low_qp":
        "tests/test_limit_scenarios.py runs it",
    "sweep sweep_joint_limit": "8 runs (minutes; tests/test_limit_scenarios.py and test_sweep_plots.py run its parts)",
}


def _why_not_run(argv) -> str | None:
    if argv[0] == "teleop" and "--duration" not in argv:
        return "runs until Ctrl-C"
    if "--wait" in argv:
        return "serves until Ctrl-C (tests/test_live_viewer.py runs it)"
    return NOT_RUN.get(" ".join(argv))


def _readme_commands():
    """Every `.venv/bin/drake-mm ...` in the README (code blocks and inline), as argument lists."""
    import shlex
    text = re.sub(r"```bash\n(.*?)```", lambda m: m.group(1), README, flags=re.S)
    found = []
    for line in re.findall(r"\.venv/bin/drake-mm ([^`\n#]*)", text):
        line = line.split("&&")[0].strip()
        if line:
            found.append(shlex.split(line))
    return found


def test_every_command_is_prefixed_the_same_way():
    blocks = re.findall(r"```bash\n(.*?)```", README, flags=re.S)
    for block in blocks:
        for line in block.strip().splitlines():
            assert line.startswith((".venv/bin/", "bash setup.sh")), line


def test_readme_commands_work_as_written(tmp_path, monkeypatch, capsys):
    """Runs each command from a directory where `diagrams/` and `models/` are the checkout's
    (as in the checkout, without writing out/ into it), with the tree's drake_mm. In this process:
    `drake-mm` is `drake_mm.cli.app:main`, and starting an interpreter per command cost more than most of
    them; the console script itself runs in tests/test_wheel.py, `python -m drake_mm.cli` in
    tests/test_cli_simulate.py and tests/test_console.py."""
    from drake_mm.cli.app import build_parser, main
    commands = _readme_commands()
    assert any(c[:2] == ["simulate", "paper_5dof"] for c in commands)
    for folder in ("diagrams", "models"):
        (tmp_path / folder).symlink_to(ROOT / folder)
    monkeypatch.chdir(tmp_path)
    ran = 0
    for argv in commands:
        key = " ".join(argv)
        build_parser().parse_args(argv)   # exits (SystemExit) on an option that does not exist
        for arg in argv:
            if arg.endswith((".yaml", ".yml")):
                assert (tmp_path / arg).is_file(), f"{key}: {arg} does not exist"
        if _why_not_run(argv):
            continue
        # A live viewer on any free port (teleop always; simulate with --live).
        live = argv[0] == "teleop" or (argv[0] == "simulate" and "--live" in argv)
        extra = ["--meshcat-port", "0"] if live and "--no-meshcat" not in argv else []
        code = main([*argv, *extra])
        assert code == 0, f"{key}: exit {code}: {capsys.readouterr().err[-2000:]}"
        ran += 1
    assert ran >= 5
    assert (tmp_path / "out" / "paper_5dof" / "summary.json").is_file()
    assert (tmp_path / "out" / "run" / "replay.html").is_file()
