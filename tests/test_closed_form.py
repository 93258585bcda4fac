"""Symbolic closed-form models against the numeric model, and the model CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import random_state

from drake_mm.cli import main
from drake_mm.closed_form import ClosedFormModel


@pytest.fixture(scope="module")
def closed_form(paper_robot):
    return ClosedFormModel(paper_robot)


def test_symbolic_models_equal_numeric_ones(paper_robot, closed_form, rng):
    for _ in range(20):
        q, _ = random_state(rng, paper_robot)
        np.testing.assert_allclose(closed_form.evaluate(closed_form.B, q), paper_robot.posture_kinematics(q),
                                   atol=1e-11)
        np.testing.assert_allclose(closed_form.evaluate(closed_form.M, q), paper_robot.reduced_mass_matrix(q),
                                   atol=1e-11)
        np.testing.assert_allclose(closed_form.evaluate(closed_form.A, q), paper_robot.constraint_matrix(q),
                                   atol=1e-15)
        np.testing.assert_allclose(closed_form.evaluate(closed_form.S, q), paper_robot.configuration_kinematics(q),
                                   atol=1e-15)


def test_closed_form_is_simplified(closed_form):
    # sin² + cos² reduced: the base's mass row is the total mass, M[4,4] a constant.
    assert str(closed_form.M[0, 0]) == "9.2"
    assert closed_form.M[3, 3].GetVariables().size() == 0
    # ψ_e = φ + θ4 + θ5, so the last row of B is (0, 1, 1, 1).
    assert [str(e) for e in closed_form.B[2]] == ["0", "1", "1", "1"]


def test_model_cli_text(capsys):
    assert main(["model", "paper_5dof"]) == 0
    out = capsys.readouterr().out
    assert "sin(theta3)" in out and "M[1,1] = 9.2" in out and "theta5" in out


def test_model_cli_json(capsys):
    assert main(["model", "paper_5dof", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["q"] == ["d1", "d2", "theta3", "theta4", "theta5"]
    assert np.array(data["B"]).shape == (3, 4) and np.array(data["M"]).shape == (4, 4)
    assert data["A"][0][0] == "sin(theta3)"


def test_model_cli_bad_file_is_one_line_and_nonzero(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((__import__("drake_mm").description.bundled_robot_path("paper_5dof").read_text()
                    .replace("mass: 9.0", "mass: -1")))
    result = subprocess.run([sys.executable, "-m", "drake_mm.cli", "model", str(bad)], capture_output=True,
                            text=True)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1
    assert "links[0].mass" in result.stderr and str(bad) in result.stderr
    assert "Traceback" not in result.stderr
