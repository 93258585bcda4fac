"""Property-based tests: mutated descriptions and scenarios either work or fail with one clear error.

Starting from the bundled YAML, hypothesis deletes keys, replaces values (wrong
types, NaN, inf, negative, huge, tiny, strings, lists of the wrong length, Drake
tags), adds unknown keys, changes list lengths, duplicates keys, truncates the
text and inserts random characters. The only acceptable outcomes are:
- a valid model: load_description + Robot (resp. load_scenario + build_closed_loop) succeed;
- exactly one InputError of the loader's type (DescriptionError / ScenarioError)
  whose message starts with the file path (or "--scenario_text") and is one line.
Any other exception (RuntimeError from Drake, ValueError from numpy, ...) fails.
And edits that change nothing or stay in range (keys reordered, comments added, a link
mass, the duration or the gains changed within range) must load, to the same model or
with exactly the value given.
"""

import copy
import warnings

import pytest
import yaml
from conftest import written
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.common.yaml import yaml_dump_typed

from drake_mm.description.types import DescriptionError
from drake_mm.description.paths import bundled_robot_path
from drake_mm.model.loader import load_description
from drake_mm.model.robot import Robot
from drake_mm.io.resources import diagrams_dir
from drake_mm.scenario.loading import load_scenario
from drake_mm.scenario.config import ScenarioError, ScenarioWarning
from drake_mm.station.closed_loop import build_closed_loop

PAPER_ROBOT = bundled_robot_path("paper_5dof").read_text()
PAPER_SCENARIO = (diagrams_dir() / "paper_5dof.yaml").read_text()
# Every field set, so that mutations reach the ones the bundled files leave at their defaults.
FULL_ROBOT = (PAPER_ROBOT.replace("    box: [168, 50, 50]\n", "    inertia: [2.1e-5, 2.4e-4, 2.4e-4, 0, 0, 0]\n")
              + "actuators:\n  torque_limits: [50, 10, 5, 5]\n  velocity_limits: [1.2, 3.0, 3.0, 3.0]\n")
FULL_SCENARIO = """
robot: paper_5dof
initial_positions: [0.0, 0.0, 0.0, 0.3, 0.6]
initial_velocities: [0.0, 0.0, 0.0, 0.0]
duration: 10.0
reference:
  kind: waypoints
  start: [0.1, 0.0, 0.9]
  goal: [1.2, 0.6, 1.2]
  duration: 5.0
  start_time: 0.5
  points: [[0.5, 0.2, 1.0], [1.2, 0.6, 1.2]]
  durations: [2.0, 3.0]
  interpolation: quintic
controller:
  K0: [16.0, 16.0, 16.0]
  K1: [8.0, 8.0, 8.0]
  damped_least_squares: {threshold: 0.02, max_damping: 0.05}
  null_space: {objective: manipulability, gain: 25.0, damping: 10.0, preferred_arm_positions: [0.3, 0.6]}
formulation: reduced
constraint_stabilization: 20.0
simulator_config: {integration_scheme: runge_kutta3, max_step_size: 0.1, accuracy: 1.0e-6,
                   use_error_control: true, start_time: 0.0, target_realtime_rate: 0.0}
log_period: 0.01
min_step_size: 1.0e-8
"""
SETTINGS = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# --- a YAML round trip that keeps Drake's tags (!Rpy ...) ---------------------------------
class Tagged:
    def __init__(self, tag, value):
        self.tag, self.value = tag, value


class _Loader(yaml.SafeLoader):
    pass


def _construct(loader, suffix, node):
    if isinstance(node, yaml.MappingNode):
        return Tagged(suffix, loader.construct_mapping(node, deep=True))
    if isinstance(node, yaml.SequenceNode):
        return Tagged(suffix, loader.construct_sequence(node, deep=True))
    return Tagged(suffix, loader.construct_scalar(node))


_Loader.add_multi_constructor("!", _construct)


class _Dumper(yaml.SafeDumper):
    pass


def _represent(dumper, data):
    tag = "!" + data.tag
    if isinstance(data.value, dict):
        return dumper.represent_mapping(tag, data.value)
    if isinstance(data.value, list):
        return dumper.represent_sequence(tag, data.value)
    return dumper.represent_scalar(tag, str(data.value))


_Dumper.add_representer(Tagged, _represent)


def _dump(tree) -> str:
    return yaml.dump(tree, Dumper=_Dumper, sort_keys=False, allow_unicode=True)


# --- mutations ------------------------------------------------------------------------------
def _children(node):
    if isinstance(node, Tagged):
        return _children(node.value)
    if isinstance(node, dict):
        return list(node.items())
    if isinstance(node, list):
        return list(enumerate(node))
    return []


def _container(node):
    return node.value if isinstance(node, Tagged) else node


def _paths(tree, prefix=()):
    """Every (path to a node) in the tree, the root included."""
    out = [prefix]
    for key, child in _children(tree):
        out.extend(_paths(child, prefix + (key,)))
    return out


def _get(tree, path):
    for key in path:
        tree = _container(tree)[key]
    return tree


floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -1.0, 1e-300, -1e-300, 1e300, -1e300, 1e-12, 1e12, 1e6, 5e-324]),
)
scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), floats,
                    st.text(max_size=12), st.sampled_from(["pi/2", "-pi", "1/0", "pi**1000", "((((1))))" * 3,
                                                           "base", "x_parent", "runge_kutta5", "cenic",
                                                           "waypoints", "quintic", "manipulability", "none",
                                                           "omnidirectional", "position", "deg", "modified"]))
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=7),
        st.dictionaries(st.text(max_size=6), inner, max_size=3),
        st.builds(Tagged, st.sampled_from(["Rpy", "AngleAxis", "Uniform", "Identity", "UniformVector",
                                           "GaussianVector", "DeterministicVector", "Bogus"]),
                  st.one_of(st.dictionaries(st.sampled_from(["deg", "angle_deg", "axis", "value", "min",
                                                             "max", "mean", "stddev"]), inner, max_size=2),
                            st.lists(inner, max_size=3)))),
    max_leaves=6)


def _is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _mutate_tree(data, tree):
    """One structural mutation of the parsed YAML, in place."""
    kind = data.draw(st.sampled_from(["delete", "replace", "scalar", "number", "number", "unknown_key",
                                      "list_length"]), label="mutation")
    wanted = {"number": lambda n: _is_number(n), "unknown_key": lambda n: isinstance(_container(n), dict),
              "list_length": lambda n: isinstance(_container(n), list)}.get(kind, lambda n: True)
    paths = [p for p in _paths(tree) if wanted(_get(tree, p)) and (p or kind in ("unknown_key", "list_length"))]
    if not paths:
        return
    path = data.draw(st.sampled_from(paths), label="path")
    node = _get(tree, path)
    parent = _container(_get(tree, path[:-1])) if path else None
    if kind == "delete":
        del parent[path[-1]]
    elif kind == "replace":
        parent[path[-1]] = data.draw(values, label="value")
    elif kind == "scalar":
        parent[path[-1]] = data.draw(scalars, label="scalar")
    elif kind == "number":
        parent[path[-1]] = data.draw(st.one_of(
            st.sampled_from([-node, 0, node * 1e300, node * 1e-300, node + 1e-9, node * 1e3, node * 1e-3,
                             float("nan"), float("inf"), -float("inf"), str(node), [node], None, True]),
            floats), label="number")
    elif kind == "unknown_key":
        _container(node)[data.draw(st.text(min_size=1, max_size=8), label="key")] = data.draw(values)
    else:
        items = _container(node)
        if items and data.draw(st.booleans(), label="shorten"):
            items.pop(data.draw(st.integers(0, len(items) - 1)))
        else:
            items.append(copy.deepcopy(items[-1]) if items else data.draw(values))


def _mutate_text(data, text):
    """One textual mutation: truncate, insert characters, or duplicate a line (a key given twice)."""
    kind = data.draw(st.sampled_from(["truncate", "insert", "duplicate_line"]), label="text mutation")
    if kind == "truncate":
        return text[:data.draw(st.integers(0, len(text)), label="cut")]
    if kind == "insert":
        at = data.draw(st.integers(0, len(text)), label="at")
        chars = data.draw(st.one_of(st.text(min_size=1, max_size=5),
                                    st.sampled_from([":", "- ", "\t", "{", "]", "&a", "*a", "!Rpy ", "\x00",
                                                     "\n  ", "\r\n", "\u2028", "#", "'", '"', "%", "@"])),
                          label="chars")
        return text[:at] + chars + text[at:]
    lines = text.splitlines(keepends=True)
    i = data.draw(st.integers(0, len(lines) - 1), label="line")
    return "".join(lines[:i + 1] + [lines[i]] + lines[i + 1:])


def _mutated(data, originals) -> str:
    original = data.draw(st.sampled_from(originals), label="starting file")
    tree = yaml.load(original, Loader=_Loader)
    structural = data.draw(st.integers(0, 3), label="structural mutations")
    for _ in range(structural):
        _mutate_tree(data, tree)
    text = _dump(tree) if structural else original
    if not structural or data.draw(st.booleans(), label="also mutate the text"):
        text = _mutate_text(data, text)
    return text


def _assert_one_clear_error(error, error_type, source: str):
    message = str(error)
    assert type(error) is error_type, (type(error), message)
    assert message.startswith(f"{source}: "), message
    assert len(message.splitlines()) == 1 and "\n" not in message and "\r" not in message, message


# --- the properties -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("mutated")


@pytest.mark.parametrize("robot", [PAPER_ROBOT, FULL_ROBOT], ids=["bundled", "full"])
@pytest.mark.parametrize("scenario", [PAPER_SCENARIO, FULL_SCENARIO], ids=["bundled", "full"])
def test_the_starting_files_are_valid_and_survive_the_round_trip(workdir, robot, scenario):
    for text in (robot, _dump(yaml.load(robot, Loader=_Loader))):
        Robot(load_description(written(workdir / "robot.yaml", text)))
    for text in (scenario, _dump(yaml.load(scenario, Loader=_Loader))):
        build_closed_loop(load_scenario(written(workdir / "scenario.yaml", text)))


@SETTINGS
@given(data=st.data())
def test_mutated_descriptions_load_or_fail_with_one_clear_error(workdir, data):
    path = written(workdir / "robot.yaml", _mutated(data, [PAPER_ROBOT, FULL_ROBOT]))
    try:
        Robot(load_description(path))
    except DescriptionError as e:
        _assert_one_clear_error(e, DescriptionError, str(path))


@SETTINGS
@given(data=st.data())
def test_mutated_scenarios_load_or_fail_with_one_clear_error(workdir, data):
    text = _mutated(data, [PAPER_SCENARIO, FULL_SCENARIO])
    as_file = data.draw(st.booleans(), label="as a file (else as --scenario_text)")
    path = written(workdir / "scenario.yaml", text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScenarioWarning)
        try:
            scenario = load_scenario(path) if as_file else load_scenario("paper_5dof", text)
            build_closed_loop(scenario)
        except ScenarioError as e:
            _assert_one_clear_error(e, ScenarioError, str(path) if as_file else "--scenario_text")


# --- and harmless edits still load, to the same thing -----------------------------------------
# A validator that rejected every file would pass the properties above; these fail it.
HARMLESS = settings(max_examples=50, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _shuffled_keys(data, node):
    """The same tree with every mapping's keys in a drawn order (lists keep theirs)."""
    if isinstance(node, Tagged):
        return Tagged(node.tag, _shuffled_keys(data, node.value))
    if isinstance(node, list):
        return [_shuffled_keys(data, x) for x in node]
    if isinstance(node, dict):
        keys = data.draw(st.permutations(list(node)), label="key order")
        return {k: _shuffled_keys(data, node[k]) for k in keys}
    return node


def _commented(data, text):
    """The same text with comment lines and end-of-line comments added at drawn places."""
    lines = text.splitlines()
    for _ in range(data.draw(st.integers(1, 5), label="comments")):
        i = data.draw(st.integers(0, len(lines) - 1), label="line")
        note = data.draw(st.text(st.characters(categories=["L", "N", "P", "S", "Zs"]), max_size=10),
                         label="note")   # printable: YAML allows no control characters, even in comments
        if data.draw(st.booleans(), label="own line"):
            lines.insert(i, data.draw(st.sampled_from(["", "  ", "    "])) + "#" + note)
        elif lines[i].strip():
            lines[i] += " #" + note
    return "\n".join(lines) + "\n"


def _harmless(data, original):
    kind = data.draw(st.sampled_from(["reorder", "comment", "both"]), label="edit")
    text = original
    if kind != "comment":
        text = _dump(_shuffled_keys(data, yaml.load(text, Loader=_Loader)))
    if kind != "reorder":
        text = _commented(data, text)
    return text


def _load(workdir, kind, text):
    """(what `text` loads to, a value to compare: its repr or YAML dump); its robot or station builds."""
    path = written(workdir / f"harmless_{kind}.yaml", text)
    if kind == "description":
        description = load_description(path)
        Robot(description)
        return description, repr(description)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScenarioWarning)
        scenario = load_scenario(path)
    build_closed_loop(scenario)
    return scenario, yaml_dump_typed(scenario)


def _mass_in_range(data, tree):
    """A link mass scaled within [0.5, 2]: (the edited tree, a check of the loaded description)."""
    i = data.draw(st.integers(0, len(tree["links"]) - 1), label="link")
    mass = tree["links"][i]["mass"] = tree["links"][i]["mass"] * data.draw(st.floats(0.5, 2.0), label="scale")
    return tree, lambda description: description.links[i].mass == mass


def _duration_and_gains_in_range(data, tree):
    """A duration past FULL_SCENARIO's start_time 0.5 and positive gains (any positive K0, K1 is Hurwitz)."""
    duration = tree["duration"] = data.draw(st.floats(1.0, 600.0), label="duration")
    K0, K1 = (data.draw(st.lists(st.floats(0.5, top), min_size=3, max_size=3), label=name)
              for name, top in (("K0", 400.0), ("K1", 40.0)))
    tree["controller"].update(K0=K0, K1=K1)
    return tree, lambda s: (s.duration, s.controller.K0, s.controller.K1) == (duration, K0, K1)


HARMLESS_CASES = {   # the starting files and a change within range
    "description": ([PAPER_ROBOT, FULL_ROBOT], _mass_in_range),
    "scenario": ([PAPER_SCENARIO, FULL_SCENARIO], _duration_and_gains_in_range),
}


@pytest.mark.parametrize("kind", sorted(HARMLESS_CASES))
@HARMLESS
@given(data=st.data())
def test_harmless_edits_load_the_same_or_the_value_given(workdir, data, kind):
    originals, in_range = HARMLESS_CASES[kind]
    original = data.draw(st.sampled_from(originals), label="starting file")
    if data.draw(st.booleans(), label="a value within range (else keys reordered, comments added)"):
        tree, holds_the_value = in_range(data, yaml.load(original, Loader=_Loader))
        assert holds_the_value(_load(workdir, kind, _dump(tree))[0])
    else:
        assert _load(workdir, kind, _harmless(data, original))[1] == _load(workdir, kind, original)[1]
