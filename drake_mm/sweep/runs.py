"""A sweep's runs, one at a time, each keyed by a hash of what decides its row.

Runs are grid combinations x samples; random values are drawn from (seed, sample),
so every grid point sees the same draws and a rerun the same values. A run id
hashes the base's content (the scenario file, the scenario text, the robot and arm
files), the varied values, seed and sample: a rerun skips rows already there, and
an edited base gives new ids instead of mixing old rows with new ones.
"""

import dataclasses
import hashlib
import itertools
import json

import numpy as np

from drake_mm.sweep.overrides import BaseScenarios, file_digest, override_scenario
from drake_mm.sweep.spec import SweepSpec


@dataclasses.dataclass
class RunSpec:
    """One run, complete: it gives the same row wherever it executes."""
    run_id: str
    index: int
    sample: int
    seed: int
    values: dict          # path -> value (plain Python)
    scenario: str
    scenario_text: str


def iter_runs(spec: SweepSpec, fingerprint: str | None = None, bases: BaseScenarios | None = None):
    """Every run, one at a time: grid combinations x samples, random values drawn from (seed, sample).

    Args:
        fingerprint: base_fingerprint(spec), the content the run ids are keyed on (computed if None).
        bases: the sweep's loaded bases, for computing the fingerprint (a fresh BaseScenarios if None).
    """
    fingerprint = base_fingerprint(spec, bases) if fingerprint is None else fingerprint
    grid_paths = list(spec.grid)
    samples = spec.samples if spec.random else 1
    combos = itertools.product(*(spec.grid[p] for p in grid_paths))
    for index, (combo, s) in enumerate(((c, s) for c in combos for s in range(samples))):
        values = {**dict(zip(grid_paths, combo)), **_draw(spec, s)}
        key = json.dumps({"base": fingerprint, "values": values, "seed": spec.seed, "sample": s}, sort_keys=True)
        yield RunSpec(run_id=hashlib.sha256(key.encode()).hexdigest()[:16], index=index, sample=s,
                      seed=spec.seed, values=values, scenario=spec.scenario, scenario_text=spec.scenario_text)


def _draw(spec: SweepSpec, sample: int) -> dict:
    rng = np.random.default_rng([spec.seed, sample])   # the same draws at every grid point
    row = {}
    for path, dist in spec.random.items():
        a, b = dist.args
        row[path] = float(rng.uniform(a, b) if dist.kind == "uniform" else rng.normal(a, b))
    return row


def expand(spec: SweepSpec) -> list[RunSpec]:
    """Every run as a list (for small sweeps and tests; run_sweep streams iter_runs)."""
    return list(iter_runs(spec))


def scenario_for(run: RunSpec, bases: BaseScenarios | None = None):
    """The validated Scenario of one run (raises ScenarioError/SweepError).

    Args:
        bases: the sweep's loaded bases, so its runs load the base once (a fresh BaseScenarios if None).
    """
    base = (bases or BaseScenarios()).get(run.scenario, run.scenario_text)
    return override_scenario(base, run.values, f"sweep run {run.run_id} {json.dumps(run.values)}")


def base_fingerprint(spec: SweepSpec, bases: BaseScenarios | None = None) -> str:
    """A hash of everything besides the varied values that decides a row: the base scenario
    file, the scenario text, the robot description(s) and an arm file, by content."""
    from drake_mm.description.paths import resolve_robot_path
    from drake_mm.model.description_cache import cached_description
    from drake_mm.scenario.loading import resolve_scenario_path
    base = (bases or BaseScenarios()).get(spec.scenario, spec.scenario_text)
    parts = {"scenario_file": file_digest(resolve_scenario_path(spec.scenario)), "text": spec.scenario_text}
    for key, robot in (("robot", base.robot), ("mismatch_robot", base.model_mismatch.robot)):
        if robot is not None:
            parts[key] = file_digest(resolve_robot_path(robot))
            arm = cached_description(robot).arm_model
            if arm is not None and arm.path:
                parts[f"{key}_arm"] = file_digest(arm.path)
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def spec_fingerprint(spec: SweepSpec, base: str | None = None) -> str:
    """The whole sweep's identity: its base content and what it varies, how and how often."""
    data = {"base": base_fingerprint(spec) if base is None else base, "grid": spec.grid,
            "random": {p: dist.as_yaml() for p, dist in spec.random.items()},
            "seed": spec.seed, "samples": spec.samples}
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()
