"""Standard (Spong) and modified (Craig) DH tables of the same robot give the same robot.

Conversion, standard -> modified: with Z_i = Rz(θ_i + q) Tz(d_i + q) and X_i = Tx(a_i) Rx(α_i),
the standard chain Z_1 X_1 Z_2 X_2 ... Z_n X_n regroups as Z_1 (X_1 Z_2) ... (X_{n-1} Z_n) X_n:
modified row i has (α_{i-1}, a_{i-1}, θ_i, d_i) with α_0 = a_0 = 0, and the trailing X_n moves
into the end-effector offset (a point: X_n p). Modified frame {i} = standard frame {i} · X_i⁻¹ is
on the same body (both move with q_i), so each link's centre of mass becomes X_i c and its
inertia R_x(α_i) I R_x(α_i)ᵀ: the same bodies, hence the same mass matrix.
"""

import dataclasses

import numpy as np
import pytest
from conftest import random_q

from drake_mm.description.paths import bundled_robot_path
from drake_mm.model.loader import load_description
from drake_mm.description.checks import validate
from drake_mm.model.dh import rot_x
from drake_mm.model.robot import Robot
from drake_mm.model.plant_builder import literal_chain_pose, planar_base_frames

# The paper robot in the modified convention, written out by hand (mm, rad).
PAPER_MODIFIED_ROWS = """joints:
  - {name: d1,     type: prismatic, alpha: 0,     a: 0,   theta: 0,     d: 0}
  - {name: d2,     type: prismatic, alpha: -pi/2, a: 0,   theta: -pi/2, d: 0}
  - {name: theta3, type: revolute,  alpha: pi/2,  a: 0,   theta: 0,     d: 237}
  - {name: theta4, type: revolute,  alpha: 0,     a: 0,   theta: 0,     d: 0}
  - {name: theta5, type: revolute,  alpha: 0,     a: 150, theta: 0,     d: 0}
"""

# PUMA 560, standard DH (Corke, Robotics Toolbox `mdl_puma560`; lengths in m), with its
# link masses, centres of mass and principal inertias; link 1 gets a nominal 1 kg (the
# toolbox gives it 0: a mobile base needs every body from the heading on to have mass)
# and link 3's Izz is raised from 0.0125 to 0.0205 (the published moments violate the
# triangle inequality Ixx + Izz >= Iyy, which Drake's physical-validity check enforces).
PUMA = [  # alpha, a, d, mass, com, (Ixx, Iyy, Izz)
    (np.pi / 2, 0.0, 0.0, 1.0, [0, 0, 0], (0.05, 0.35, 0.35)),
    (0.0, 0.4318, 0.0, 17.4, [-0.3638, 0.006, 0.2275], (0.13, 0.524, 0.539)),
    (-np.pi / 2, 0.0203, 0.15005, 4.8, [-0.0203, -0.0141, 0.070], (0.066, 0.086, 0.0205)),
    (np.pi / 2, 0.0, 0.4318, 0.82, [0, 0.019, 0], (1.8e-3, 1.3e-3, 1.8e-3)),
    (-np.pi / 2, 0.0, 0.0, 0.34, [0, 0, 0], (0.3e-3, 0.4e-3, 0.3e-3)),
    (0.0, 0.0, 0.0, 0.09, [0, 0, 0.032], (0.15e-3, 0.15e-3, 0.04e-3)),
]


def to_modified(d):
    """The same robot (SI description) in the modified convention; see the module docstring."""
    rows = d.joints
    joints = [dataclasses.replace(rows[0], alpha=0.0, a=0.0)]
    joints += [dataclasses.replace(row, alpha=prev.alpha, a=prev.a) for prev, row in zip(rows, rows[1:])]
    links = []
    for link in d.links:
        row = next(r for r in rows if r.name == link.joint)
        R = rot_x(row.alpha).matrix()
        com = np.array([row.a, 0, 0]) + R @ np.asarray(link.center_of_mass)
        if link.box is not None:
            Ixx, Iyy, Izz = (link.mass / 12 * (b * b + c * c) for b, c in
                             ((link.box[1], link.box[2]), (link.box[0], link.box[2]), (link.box[0], link.box[1])))
            I = np.diag([Ixx, Iyy, Izz])
        else:
            Ixx, Iyy, Izz, Ixy, Ixz, Iyz = link.inertia
            I = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
        I = R @ I @ R.T
        links.append(dataclasses.replace(link, box=None, center_of_mass=com.tolist(), visuals=[],
                                         inertia=[I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]))
    last = rows[-1]
    ee = np.array([last.a, 0, 0]) + rot_x(last.alpha).matrix() @ np.asarray(d.task.end_effector_offset)
    task = dataclasses.replace(d.task, end_effector_offset=ee.tolist())
    return dataclasses.replace(d, dh_convention="modified", joints=joints, links=links, task=task)


def _puma_on_paper_base():
    d = load_description("paper_5dof")
    base = d.joints[:3]
    arm = [dataclasses.replace(base[2], name=f"j{i + 1}", type="revolute", alpha=al, a=a, theta=0.0, d=dd)
           for i, (al, a, dd, *_) in enumerate(PUMA)]
    links = [d.links[0]] + [dataclasses.replace(d.links[0], joint=f"j{i + 1}", mass=m, box=None,
                                                inertia=[*I, 0.0, 0.0, 0.0], center_of_mass=c, visuals=[])
                            for i, (_, _, _, m, c, I) in enumerate(PUMA)]
    return dataclasses.replace(d, name="puma_mobile", joints=base + arm, links=links,
                               task=dataclasses.replace(d.task, kind="position", end_effector_offset=[0, 0, 0.05]))


def _same_robot(standard, modified, rng, X_tool=None):
    validate(modified)   # an SI description validates as it stands
    planar_base_frames(standard), planar_base_frames(modified)   # both bases are planar
    pairs = [(Robot(standard, kind), Robot(modified, kind)) for kind in ("planar", "dh")]
    for _ in range(20):
        q = random_q(rng, standard.num_positions)
        for a, b in pairs:
            X_a, X_b = a.end_effector_pose(q), b.end_effector_pose(q)
            np.testing.assert_allclose(X_a.translation(), X_b.translation(), atol=1e-12)
            # Frame orientations differ by the last row's twist Rx(α_n).
            R_n = rot_x(standard.joints[-1].alpha)
            np.testing.assert_allclose(X_a.rotation().matrix(), (X_b.rotation() @ R_n).matrix(), atol=1e-12)
            np.testing.assert_allclose(a.task_pose(q), b.task_pose(q), atol=1e-12)
            np.testing.assert_allclose(a.task_jacobian(q), b.task_jacobian(q), atol=1e-12)
            np.testing.assert_allclose(a.mass_matrix(q), b.mass_matrix(q), atol=1e-12)
            np.testing.assert_allclose(a.gravity(q), b.gravity(q), atol=1e-10)
            qdot = rng.uniform(-1, 1, standard.num_positions)
            np.testing.assert_allclose(a.coriolis(q, qdot), b.coriolis(q, qdot), atol=1e-11)
        # Every frame: modified {i} = standard {i} · X_i⁻¹.
        Xs, Xm = literal_chain_pose(standard, q), literal_chain_pose(modified, q)
        for row, A, B in zip(standard.joints, Xs[1:], Xm[1:]):
            from pydrake.math import RigidTransform
            X_i = RigidTransform(rot_x(row.alpha), [row.a, 0, 0])
            assert A.IsNearlyEqualTo(B @ X_i, 1e-12)


def test_paper_robot_in_both_conventions(rng):
    standard = load_description("paper_5dof")
    modified = to_modified(standard)
    # The hand-written modified table is the one the conversion produces.
    text = bundled_robot_path("paper_5dof").read_text()
    start, end = text.index("joints:\n"), text.index("\n# Table 2")
    by_hand = load_description(text=(text[:start] + PAPER_MODIFIED_ROWS + text[end:])
                               .replace("dh_convention: standard", "dh_convention: modified"))
    assert by_hand.dh_convention == "modified"
    for a, b in zip(by_hand.joints, modified.joints):
        assert (a.name, a.type, a.theta, a.d) == (b.name, b.type, b.theta, b.d)
        assert a.alpha == pytest.approx(b.alpha, abs=1e-15) and a.a == pytest.approx(b.a, abs=1e-15)
    assert modified.task.end_effector_offset == pytest.approx([0.168, 0, 0])
    assert modified.link_for("theta4").center_of_mass == pytest.approx([0.075, 0, 0])
    _same_robot(standard, modified, rng)


def test_puma_560_on_the_mobile_base_in_both_conventions(rng):
    """A 3-D arm with nonzero twists: kinematics, mass matrix, gravity and Coriolis agree."""
    standard = _puma_on_paper_base()
    validate(standard)
    _same_robot(standard, to_modified(standard), rng)
