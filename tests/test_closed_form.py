"""The closed-form model against the numeric one, its canonical trig form, and `drake-mm model`.

Oracles: the numeric Robot API (Drake's float plant) at random q, for the symbolic
entries themselves, for the JSON strings read back by SymPy and for the LaTeX read
back by SymPy's LaTeX parser; the trig identities themselves for `TrigSeries`.
"""

import json
import re

import numpy as np
import pytest
import sympy
from conftest import run_cli
from pydrake.symbolic import Expression, Variable, cos, sin
from sympy.parsing.latex import parse_latex

import drake_mm
from drake_mm.description.paths import bundled_robot_path
from drake_mm.cli.app import main
from drake_mm.symbolic.closed_form import MATRICES, ClosedFormModel
from drake_mm.symbolic.printing import latex_name
from drake_mm.description.paths import bundled_robot_names
from drake_mm.description.types import ArmFileNote
from drake_mm.symbolic.trig_series import TrigBasis, TrigSeries

# TIAGo (a robot_file robot: 11 coordinates, 79 bodies, 9 once lumped) has no whole D in minutes
# (test_tiago_has_a_closed_form_without_d_and_says_why); its numeric model is checked against
# Pinocchio (tests/test_robot_file.py).
# The PR2 (18 coordinates: a heading and two 7-DOF arms, 15 joint angles) is beyond the series
# encoding's 12 angles: a one-line refusal (test_pr2_closed_form_is_refused_in_one_line).
ROBOTS = [name for name in bundled_robot_names() if name not in ("tiago", "pr2", "pr2_two_hands")]


@pytest.fixture(scope="module")
def models():
    cache = {}

    def get(name):
        if name not in cache:
            robot = drake_mm.load_robot(name)
            cache[name] = (robot, ClosedFormModel(robot))
        return cache[name]
    return get


def numeric(robot, q) -> dict:
    return {"A": robot.constraint_matrix(q), "S": robot.configuration_kinematics(q),
            "B": robot.posture_kinematics(q), "D": robot.mass_matrix(q), "M": robot.reduced_mass_matrix(q),
            "g": robot.gravity(q).reshape(-1, 1)}


def random_q(rng, robot):
    q = rng.uniform(-np.pi, np.pi, robot.num_positions)
    if robot.description.base.kind == "car_like":
        q[3] = rng.uniform(-0.6, 0.6)   # the steering angle, away from tan's poles
    return q


def assert_close(actual, expected, rtol, what):
    scale = max(np.max(np.abs(expected), initial=0.0), 1.0)   # relative to the matrix, entries may be 0
    assert np.max(np.abs(actual - expected), initial=0.0) <= rtol * scale, what


def test_every_bundled_robot_is_covered():
    assert {"paper_5dof", "paper_5dof_urdf_arm", "puma560_diffdrive", "puma560_omni", "car_like_6dof"} <= set(ROBOTS)


@pytest.mark.parametrize("name", ROBOTS)
def test_closed_form_equals_numeric_model(models, name, rng):
    robot, model = models(name)
    for _ in range(5):
        q = random_q(rng, robot)
        for key, expected in numeric(robot, q).items():
            assert_close(model.evaluate(key, q), expected, 1e-12, f"{name} {key} at q = {q}")


@pytest.mark.parametrize("name", ROBOTS)
def test_model_cli_prints_every_bundled_robot(name, capsys):
    assert main(["model", name]) == 0
    out = capsys.readouterr().out
    for title in ("A(q)", "S(q)", "B(q)", "D(q)", "M(q)", "g(q)"):
        assert title in out
    # Each term is one trig function of a sum of angles: no product of two sines/cosines.
    assert not re.search(r"(sin|cos)\([^()]*\)\s*\*?\s*(sin|cos)\(", out), out
    assert "only the upper triangle is printed" in out
    assert not re.search(r"\bM\[2,1\]", out) and not re.search(r"\bD\[2,1\]", out)


def test_paper_robot_in_sums_of_angles(capsys):
    assert main(["model", "paper_5dof"]) == 0
    lines = dict(line.strip().split(" = ", 1) for line in capsys.readouterr().out.splitlines() if " = " in line
                 and line.startswith("  "))
    # x_e = d1 + 0.15 cos(θ3+θ4) + 0.168 cos(θ3+θ4+θ5) + ..., so ∂x_e/∂θ4 (B[1,3]) is:
    assert lines["B[1,3]"] == "-0.15 sin(theta3 + theta4) - 0.168 sin(theta3 + theta4 + theta5)"
    assert lines["M[1,1]"] == "9.2"   # sin² + cos² of the heading reduced: the total mass
    assert lines["M[2,2]"] == "0.268338 + 0.00252 cos(theta5)"
    assert lines["B[3,2]"] == lines["B[3,3]"] == lines["B[3,4]"] == "1"   # ψ_e = θ3 + θ4 + θ5


def test_puma_in_sums_of_angles(models):
    from drake_mm.symbolic.printing import format_series
    robot, model = models("puma560_omni")
    # The PUMA's parallel shoulder and elbow axes: the angles enter as j2 + j3.
    z_axis_row = [format_series(s)[0] for s in model.B[5]]
    assert z_axis_row[robot.position_names.index("j4")] == "cos(j2 + j3)"
    assert "cos(2 j2 + 2 j3)" in format_series(model.M[3, 3])[0]


def test_massless_body_is_the_limit_of_zero_mass(models):
    """Drake's symbolic plant throws on a massless body (its composite-inertia sum divides
    by the total mass without the 0/0 guard that double has). The URDF arm's massless root
    link is welded to the base, so lumping gives it the base's mass; the literal DH chain's
    massless virtual links d1, d2 move, and the closed form takes them as mass → 0. Both
    give the DH robot's model."""
    from drake_mm.symbolic.printing import format_series
    robot, model = models("paper_5dof_urdf_arm")
    plant = robot.plant.ToSymbolic()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, [Expression(Variable(n)) for n in robot.position_names])
    with pytest.raises(RuntimeError, match="Division by zero"):
        plant.CalcMassMatrix(context)
    assert model.massless_bodies == [] and model.lumped.groups["link_theta3"] == ["link_theta3", "shoulder_mount"]
    literal = ClosedFormModel(drake_mm.load_robot("paper_5dof", plant_kind="dh"))
    assert literal.massless_bodies == ["link_d1", "link_d2"]
    _, dh = models("paper_5dof")
    for other in (model, literal):
        for name in ("B", "M"):
            assert [format_series(s)[0] for s in getattr(other, name).flat] == \
                [format_series(s)[0] for s in getattr(dh, name).flat]


def test_size_cut_off_says_what_it_left_out(capsys):
    assert main(["model", "puma560_diffdrive", "--max-terms", "3"]) == 0
    out = capsys.readouterr().out
    shortened = re.findall(r"\((\d+) more of (\d+) terms left out\)", out)
    assert shortened and all(int(total) - int(left) == 3 for left, total in shortened)
    assert re.search(r"Left out: \d+ terms in \d+ entries", out)
    assert main(["model", "puma560_diffdrive", "--max-terms", "0"]) == 0
    assert "left out" not in capsys.readouterr().out.lower()


@pytest.mark.parametrize("name", ["puma560_diffdrive", "car_like_6dof"])
def test_json_reads_back_as_the_model(name, capsys, rng):
    assert main(["model", name, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    robot = drake_mm.load_robot(name)
    assert all(isinstance(row["theta"], float) and isinstance(row["d"], float) for row in data["dh_table"])
    assert [row["variable"] for row in data["dh_table"][:3]] == ["d", "d", "theta"]
    symbols = sympy.symbols(data["q"])
    q = random_q(rng, robot)
    for key, expected in numeric(robot, q).items():
        entries = np.array(data[key], dtype=object).reshape(expected.shape)
        f = sympy.lambdify(symbols, sympy.Matrix(entries.tolist()).applyfunc(sympy.sympify), "numpy")
        assert_close(np.array(f(*q), dtype=float), expected, 1e-12, key)


def _check_latex_entries(name, flags, max_terms, capsys, rng):
    """Print `name`'s model as LaTeX and parse back every entry of at most `max_terms` sin/cos
    (SymPy's LaTeX parser takes seconds on a 50-term line), each equal to the numeric model at a
    random q; returns the printed text and the right-hand sides checked."""
    assert main(["model", name, "--latex", *flags, "--digits", "17"]) == 0
    out = capsys.readouterr().out
    robot = drake_mm.load_robot(name)
    q = random_q(rng, robot)
    values = {sympy.Symbol(latex_name(n).replace("\\", "")): x for n, x in zip(robot.position_names, q)}
    expected = numeric(robot, q)
    checked = []
    for key, i, j, rhs in re.findall(r"^  ([A-Za-z])_\{(\d+),?(\d*)\} &= (.*?)(?: \\\\)?$", out, re.M):
        if max_terms and len(re.findall(r"\\(sin|cos)\{", rhs)) > max_terms:
            continue
        expr = parse_latex(rhs)
        value = float(expr.evalf(subs={s: values[sympy.Symbol(str(s))] for s in expr.free_symbols}))
        truth = expected[key][int(i) - 1, int(j or 1) - 1]
        assert abs(value - truth) <= 1e-12 * max(np.max(np.abs(expected[key])), 1.0), (key, i, j, rhs)
        checked.append(rhs)
    return out, checked


@pytest.mark.parametrize("name,max_terms", [("paper_5dof", None), ("car_like_6dof", None), ("puma560_omni", 6)])
def test_latex_parses_as_the_model(name, max_terms, capsys, rng):
    """Every entry (for the PUMA, those of at most 6 terms) parses back to the numeric model."""
    out, checked = _check_latex_entries(name, [], max_terms, capsys, rng)
    assert out.count("\\begin{align*}") == out.count("\\end{align*}") > 0
    assert len(checked) > 10


def test_trig_series_identities():
    x, y = Variable("x"), Variable("y")
    basis = TrigBasis([x, y])
    read = lambda e: TrigSeries.from_expression(basis, e)   # noqa: E731
    # 9.2 sin²x + 9.2 cos²x = 9.2; cos x cos y − sin x sin y = cos(x + y); 2 sin x cos x = sin 2x.
    s = read(9.2 * sin(x) ** 2 + 9.2 * cos(x) ** 2).pruned(1e-15)
    assert s.is_constant() and abs(s.constant_value() - 9.2) < 1e-15
    from drake_mm.symbolic.printing import format_series
    assert format_series(read(cos(x) * cos(y) - sin(x) * sin(y)))[0] == "cos(x + y)"
    assert format_series(read(sin(x) * cos(y) - cos(x) * sin(y)))[0] == "sin(x - y)"
    assert format_series(read(2 * sin(x) * cos(x)))[0] == "sin(2 x)"
    assert format_series(read(cos(x - 3.0 * y)))[0] == "cos(x - 3 y)"
    with pytest.raises(ValueError, match="frequency above 15"):
        read(cos(x) ** 16)


def test_model_cli_bad_file_is_one_line_and_nonzero(tmp_path, capsys):
    # In this process (a traceback would be the exception itself); the command runs in a fresh interpreter in
    # test_model_cli_runs_as_a_command_quickly.
    bad = tmp_path / "bad.yaml"
    bad.write_text(bundled_robot_path("paper_5dof").read_text().replace("mass: 9.0", "mass: -1"))
    assert main(["model", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "links[0].mass" in err and str(bad) in err
    assert "Traceback" not in err


def test_model_cli_runs_as_a_command_quickly():
    """The PUMA took 9.7 s and then failed; now the whole command is a few seconds."""
    result = run_cli("model", "puma560_diffdrive")
    assert result.returncode == 0, result.stderr
    assert all(f"{name}[" in result.stdout for name in MATRICES)
    seconds = ClosedFormModel(drake_mm.load_robot("puma560_diffdrive")).seconds
    assert seconds < 20.0, f"closed form of the PUMA took {seconds:.1f} s"   # 0.5 s on the 2-core machine


def _planar_arm_file(tmp_path, extra_joints: int):
    """The paper robot with `extra_joints` more vertical revolute links (100 mm, 0.1 kg)."""
    text = bundled_robot_path("paper_5dof").read_text()
    rows = "".join(f"  - {{name: t{i}, type: revolute, alpha: 0, a: 100, theta: 0, d: 0}}\n"
                   for i in range(6, 6 + extra_joints))
    links = "".join(f"  - {{joint: t{i}, mass: 0.1, box: [100, 50, 50]}}\n" for i in range(6, 6 + extra_joints))
    path = tmp_path / f"arm_{extra_joints}.yaml"
    path.write_text(text.replace("\nlinks:\n", "\n" + rows + "\nlinks:\n" + links, 1))
    return path


def test_too_many_angles_is_one_line(tmp_path, capsys):
    path = _planar_arm_file(tmp_path, 12)   # 15 joint angles: beyond the series encoding
    assert main(["model", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "joints" in err and "at most 12 joint angles, got 15" in err


def test_longer_arm_equals_numeric_model(tmp_path, rng):
    robot = drake_mm.load_robot(_planar_arm_file(tmp_path, 4))
    model = ClosedFormModel(robot)
    q = random_q(rng, robot)
    for key, expected in numeric(robot, q).items():
        assert_close(model.evaluate(key, q), expected, 1e-12, key)


def test_model_options_are_checked():
    with pytest.raises(SystemExit) as info:
        main(["model", "paper_5dof", "--digits", "0"])
    assert info.value.code == 2


def test_factored_form_is_craigs_for_the_wrist(models):
    from drake_mm.symbolic.printing import format_series
    robot, model = models("puma560_omni")
    j5 = robot.position_names.index("j5")
    # Gravity on the wrist pitch: -m6 g r (c23 s5 + s23 c4 c5), as Craig would write it.
    assert format_series(model.g[j5, 0], factored=True)[0] == \
        "-0.0282528 cos(j2 + j3) sin(j5) - 0.0282528 sin(j2 + j3) cos(j4) cos(j5)"
    # The joint-4 axis in world, x component: -c1 s23 with the heading in the waist angle.
    j4 = robot.position_names.index("j4")
    assert format_series(model.B[3, j4], factored=True)[0] == "-cos(theta3 + j1) sin(j2 + j3)"
    assert format_series(model.g[j5, 0])[0].count("sin(") + format_series(model.g[j5, 0])[0].count("cos(") == 6
    # Sums of parallel-axis angles stay sums; nothing is factored that would lengthen an entry.
    _, paper = models("paper_5dof")
    assert [format_series(s, factored=True)[0] for s in paper.B.flat] == [format_series(s)[0] for s in paper.B.flat]


def test_factored_latex_parses_as_the_model(capsys, rng):
    _, checked = _check_latex_entries("puma560_omni", ["--factored"], 5, capsys, rng)
    products = [rhs for rhs in checked if "right) \\" in rhs or "} \\cos" in rhs or "} \\sin" in rhs]
    assert len(products) > 3   # products were parsed, not only sums


@pytest.mark.parametrize("name", ["car_like_6dof", "puma560_diffdrive"])
def test_factored_trees_equal_the_series(models, name, rng):
    """Every entry's factored form (the tree the printer walks) evaluates to the series."""
    from drake_mm.symbolic.trig_factoring import factor

    def value(tree, theta):
        rows, factors = tree
        total = sum(c * (np.sin if s else np.cos)(np.dot(k, theta)) for c, s, k in rows)
        return total + sum((np.sin if fn else np.cos)(np.dot(u, theta)) * value(sub, theta) for fn, u, sub in factors)

    robot, model = models(name)
    theta = rng.uniform(-np.pi, np.pi, len(model.basis.angles))
    for key in ("B", "D", "M", "g"):
        for series in getattr(model, key).flat:
            rows = [(c, s, k) for c, s, k, m in series.decoded() if not any(m)]   # the atom-free group
            flat = sum(c * (np.sin if s else np.cos)(np.dot(k, theta)) for c, s, k in rows)
            assert abs(value(factor(rows), theta) - flat) <= 1e-12 * max(1.0, abs(flat))


def _tiago_or_skip():
    import site
    from pathlib import Path
    if not any((Path(p) / "cmeel.prefix/share/example-robot-data/robots/tiago_description").is_dir()
               for p in site.getsitepackages()):
        pytest.skip("example-robot-data (the stock_arms extra) is not installed")
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmFileNote)   # what mounting changed: tests/test_robot_file.py
        return drake_mm.load_robot("tiago")


def test_lumping_welded_bodies_keeps_the_dynamics(rng):
    """TIAGo's 79 bodies (casters, held wheels, head and hand, sensors) as the 9 its joints move:
    the lumped plant's D(q) and g(q) are the robot's to round-off."""
    from drake_mm.symbolic.lumped_plant import lump_welded_bodies
    robot = _tiago_or_skip()
    lumped = lump_welded_bodies(robot.plant, robot.handles)
    assert lumped.bodies == robot.plant.num_bodies() - 1 == 79 and lumped.plant.num_bodies() - 1 == 9
    ctx = lumped.plant.CreateDefaultContext()
    for _ in range(3):
        q = random_q(rng, robot)
        lumped.plant.SetPositions(ctx, q)
        assert_close(lumped.plant.CalcMassMatrix(ctx), robot.mass_matrix(q), 1e-12, "D")
        assert_close(lumped.plant.CalcGravityGeneralizedForces(ctx), -robot.gravity(q), 1e-12, "g")
        X = lumped.plant.GetFrameByName("end_effector", lumped.handles.model_instance).CalcPoseInWorld(ctx)
        np.testing.assert_allclose(X.GetAsMatrix4(), robot.end_effector_pose(q).GetAsMatrix4(), atol=1e-12)


def test_tiago_has_a_closed_form_without_d_and_says_why(capsys, monkeypatch):
    """TIAGo (11 coordinates) was refused for its 79 bodies; now A, S, B and g come out in
    seconds, and D and M, whose entries run to 10^5 terms, are left out with the reason."""
    import time
    from drake_mm.symbolic import closed_form
    _tiago_or_skip()
    # Progress starts after QUIET_SECONDS (5 s): at once here, so that its lines are seen however fast.
    monkeypatch.setattr(closed_form, "QUIET_SECONDS", 0.0)
    start = time.perf_counter()
    assert main(["model", "tiago", "--max-terms", "2"]) == 0
    seconds = time.perf_counter() - start
    captured = capsys.readouterr()
    assert seconds < 60.0, f"drake-mm model tiago took {seconds:.0f} s"   # 17 s on the busy 2-core machine
    assert "79 bodies, 9 once the welded ones are lumped" in captured.out
    assert "\n  B[1,1] = cos(base_heading)\n" in captured.out   # x_e moves with v along the heading
    assert re.search(r"^  B\[4,10\] = ", captured.out, re.M) and re.search(r"^  g\[6\] = ", captured.out, re.M)
    assert "D(q), mass matrix (eq. 7): not derived; J has entries of up to" in captured.out
    assert "--entries D[i,j]" in captured.out
    # Progress on stderr: one line per stage, not one per entry.
    progress = [line for line in captured.err.splitlines() if line.startswith("drake-mm model: ")]
    assert progress and "11 coordinates, 9 bodies once welds are lumped (79 in the plant)" in progress[0]
    assert len(progress) < 20, progress


def test_entries_derive_only_those_and_equal_the_whole_model(models, rng, capsys):
    from drake_mm.symbolic.closed_form import parse_entries
    from drake_mm.symbolic.printing import format_series
    robot, whole = models("puma560_diffdrive")
    asked = "D[4,5],M[2,3],B[1,3],g[5]"
    part = ClosedFormModel(robot, parse_entries(asked))
    assert part.D[3, 4] is not None and part.D[0, 0] is None and part.g[4, 0] is not None and part.g[3, 0] is None
    for name, i, j in parse_entries(asked):
        assert format_series(getattr(part, name)[i, j], "json")[0] == \
            format_series(getattr(whole, name)[i, j], "json")[0], (name, i, j)
    assert main(["model", "puma560_diffdrive", "--entries", asked]) == 0
    out = capsys.readouterr().out
    printed = re.findall(r"^  ([ASBDMg]\[[\d,]+\]) = ", out, re.M)
    assert printed == ["B[1,3]", "D[4,5]", "M[2,3]", "g[5]"], printed
    assert "A(q)" not in out and "only the entries asked for (--entries)" in out
    assert main(["model", "puma560_diffdrive", "--entries", asked, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["entries"] == ["D[4,5]", "M[2,3]", "B[1,3]", "g[5]"] and data["D"][0][0] is None and data["A"] is not None
    assert sympy.sympify(data["D"][3][4]) is not None
    assert main(["model", "puma560_diffdrive", "--entries", asked, "--latex"]) == 0
    assert re.findall(r"^  ([ASBDMg])_\{", capsys.readouterr().out, re.M) == ["B", "D", "M", "g"]


@pytest.mark.parametrize("text, words", [("D[0,1]", "'D[0,1]' is not an entry"), ("X[1,1]", "'X[1,1]' is not"),
                                         ("D[1]", "'D[1]' is not an entry"),
                                         ("D[99,1]", "D[99,1] is outside D, which is 9x9")])
def test_bad_entries_are_one_line_errors(text, words, capsys):
    assert main(["model", "puma560_diffdrive", "--entries", text]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--entries" in err and words in err, err


def test_pr2_closed_form_is_refused_in_one_line(capsys):
    _tiago_or_skip()   # the same package holds the PR2
    assert main(["model", "pr2"]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("drake-mm: error:")]
    assert len(err) == 1 and "at most 12 joint angles, got 15" in err[0] and "numeric model" in err[0]
