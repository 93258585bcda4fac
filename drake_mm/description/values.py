"""A description's numbers as the file writes them: angle expressions, lengths, fixed poses, SI units.

A file gives lengths in its `length_unit` and angles in its `angle_unit`, angles
possibly as expressions ('-pi/2'). The checks here read them in those units and
name the field when one is wrong; `to_si` then makes the metre-and-radian copy
every other layer uses.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import math
import operator

import numpy as np
from pydrake.common.schema import Gaussian, GaussianVector

from drake_mm.description.types import ANGLE_UNITS, LENGTH_UNITS, MAX_LENGTH_M, Angle, DescriptionError, RobotDescription
from drake_mm.io.typed_yaml import require_finite

_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.Div: operator.truediv, ast.Pow: operator.pow, ast.USub: operator.neg,
        ast.UAdd: operator.pos}


def parse_angle_expression(text: str) -> float:
    """Evaluates '-pi/2', '2*pi/3', '90' ... (numbers, pi, + - * / ** only)."""
    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.operand))
        raise ValueError(text)
    try:
        return ev(ast.parse(text.strip(), mode="eval"))
    except (SyntaxError, ValueError, ArithmeticError, TypeError, RecursionError, MemoryError):
        # ArithmeticError: 1/0, pi**1000 (overflow); RecursionError: '((((...))))'.
        raise ValueError(text) from None


def err(d: RobotDescription, field: str, problem: str) -> DescriptionError:
    """The error for `field` of description `d` (its source names the file)."""
    return DescriptionError(d.source, field, problem)


def angle(d: RobotDescription, value: Angle, field: str) -> float:
    """`value` (a number or an expression, in angle_unit) in radians."""
    if isinstance(value, str):
        try:
            value = parse_angle_expression(value)
        except ValueError:
            raise err(d, field, f"cannot read angle {value!r}; expected a number or an "
                      "expression of numbers and pi such as -pi/2") from None
    require_finite(value, d.source, field)
    return float(value) * ANGLE_UNITS[d.angle_unit]


def lengths(d: RobotDescription, values, field: str, size: int | None = None, positive=False) -> None:
    """Finite lengths in the file's length_unit, at most MAX_LENGTH_M in magnitude."""
    require_finite(values, d.source, field, size=size, positive=positive)
    require_finite(values, d.source, field, max_abs=MAX_LENGTH_M * LENGTH_UNITS[d.length_unit],
                   unit=f" {d.length_unit}", hint=f" ({MAX_LENGTH_M:g} m; is length_unit: {d.length_unit} right?)")


def one_of(d: RobotDescription, value, choices, field: str, what: str) -> None:
    if value not in choices:
        raise err(d, field, f"unknown {what} {value!r}; expected one of {list(choices)}")


def check_fixed_pose(d: RobotDescription, X, field: str, base_frames=(None, ""), example: str = "[0, 0, 90]",
                     where: str = "") -> None:
    """A schema.Transform that is fixed (not !Uniform ...), finite, with a proper rotation.

    Args:
        base_frames: the base_frame values accepted (Drake's schema allows any frame name).
        example: the Rpy degrees the messages suggest.
        where: why no base_frame, appended to that message.
    """
    if X.base_frame not in base_frames:
        raise err(d, f"{field}.base_frame", f"is {X.base_frame!r}; expected no base_frame{where}")
    if not X.IsDeterministic():
        raise err(d, field, "is random (!Uniform, !Gaussian, ...); expected a fixed pose "
                  f"such as {{translation: [0, 0, 0], rotation: !Rpy {{deg: {example}}}}}")
    angles = X.rotation.value
    angles = getattr(angles, "deg", getattr(angles, "angle_deg", None))
    if isinstance(angles, (Gaussian, GaussianVector[3])):
        # Drake counts a Gaussian of zero stddev as fixed, but its deg2rad aborts the process on one.
        raise err(d, f"{field}.rotation", "has a !Gaussian angle (of zero stddev: fixed, but Drake cannot turn it "
                  f"into radians); expected plain angles such as !Rpy {{deg: {example}}}")
    try:
        pose = X.GetDeterministicValue()
    except RuntimeError as e:   # e.g. NaN angles ("NaN is detected during Symbolic computation")
        raise err(d, f"{field}.rotation", f"cannot be evaluated ({e}); expected finite angles "
                  f"such as !Rpy {{deg: {example}}}") from None
    lengths(d, list(pose.translation()), f"{field}.translation", size=3)
    R = pose.rotation().matrix()
    if not (np.all(np.isfinite(R)) and np.allclose(R.T @ R, np.eye(3), atol=1e-9)
            and abs(np.linalg.det(R) - 1.0) < 1e-9):
        raise err(d, f"{field}.rotation", "is not a rotation (an !AngleAxis axis of zero length?); "
                  f"expected e.g. !Rpy {{deg: {example}}} or !AngleAxis {{angle_deg: 90, axis: [0, 1, 0]}}")


def _pose_in_metres(X, s: float):
    """A copy of the schema.Transform `X` with its translation divided by `s`."""
    X_si = copy.deepcopy(X)   # a Drake config struct, not a dataclass
    # (via the value: the translation may be written as a tagged !DeterministicVector)
    X_si.translation = [float(x) / s for x in X.GetDeterministicValue().translation()]
    return X_si


def to_si(d: RobotDescription) -> RobotDescription:
    """Returns a copy in metres and radians (angles as floats)."""
    s = LENGTH_UNITS[d.length_unit]

    def scale(v):
        return None if v is None else [float(x) / s for x in v]

    def scale_one(x):
        return None if x is None else x / s

    def joint_limits(j):
        if j.limits is None:
            return None
        unit = 1.0 / s if j.type == "prismatic" else ANGLE_UNITS[d.angle_unit]
        return [float(x) * unit for x in j.limits]

    joints = [dataclasses.replace(j, alpha=angle(d, j.alpha, ""), theta=angle(d, j.theta, ""),
                                  a=j.a / s, d=j.d / s, limits=joint_limits(j)) for j in d.joints]
    links = []
    for link in d.links:
        # Radius and length scale alike; only sizes and positions carry units.
        visuals = [dataclasses.replace(v, size=scale(v.size), position=scale(v.position)) for v in link.visuals]
        links.append(dataclasses.replace(link, box=scale(link.box), center_of_mass=scale(link.center_of_mass),
                                         visuals=visuals))
    base = dataclasses.replace(d.base, wheel_radius=scale_one(d.base.wheel_radius),
                               axle_track=scale_one(d.base.axle_track), wheelbase=scale_one(d.base.wheelbase))
    def tool_offset(offset):
        return scale(offset[:3]) + [angle(d, a, "") for a in offset[3:]]

    task = dataclasses.replace(d.task, end_effector_offset=tool_offset(d.task.end_effector_offset), frames=[
        dataclasses.replace(f, end_effector_offset=tool_offset(f.end_effector_offset)) for f in d.task.frames])
    arm = d.arm_model
    if arm is not None:
        # locked_joints in m and rad too, so that checking the SI copy again (validate) reads the same positions.
        locked = [dataclasses.replace(lock, position=value) for lock, (_, value) in zip(arm.locked_joints,
                                                                                        arm.resolved_locked)]
        arm = dataclasses.replace(arm, mount_pose=_pose_in_metres(arm.mount_pose, s), locked_joints=locked,
                                  joints=list(arm.joints), position_limits=list(arm.position_limits),
                                  notes=list(arm.notes), resolved_packages=list(arm.resolved_packages),
                                  resolved_locked=list(arm.resolved_locked))
    return dataclasses.replace(d, length_unit="m", angle_unit="rad", joints=joints, links=links, base=base,
                               world_from_frame0=_pose_in_metres(d.world_from_frame0, s), task=task, arm_model=arm)
