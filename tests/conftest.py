import numpy as np
import pytest

import drake_mm


@pytest.fixture(scope="session")
def paper_robot():
    return drake_mm.load_robot("paper_5dof")


@pytest.fixture(scope="session")
def paper_robot_dh():
    return drake_mm.load_robot("paper_5dof", plant="dh")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def random_state(rng, robot):
    q = rng.uniform(-np.pi, np.pi, robot.num_positions)
    q[:2] = rng.uniform(-2, 2, 2)
    eta = rng.uniform(-1, 1, robot.num_actuators)
    return q, eta
