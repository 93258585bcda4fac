"""`drake-mm bench` runs end to end and reports every section (numbers are not asserted: timing
targets live in the benchmark's output, not in tests)."""

import json

import pytest

from drake_mm.cli.app import main
from drake_mm.model.loader import load_description

pytest.importorskip("pinocchio")   # the `bench` extra: drake-mm bench needs its peer
pytest.importorskip("scipy")
from drake_mm.benchmarks.benchmark import generated_arm_description  # noqa: E402 (after the skips)


def test_bench_quick_writes_every_section(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--json", str(path)]) == 0
    r = json.loads(path.read_text())
    for key in ("per_evaluation_us", "ratio_to_plant", "paper_example", "peer", "scaling", "memory"):
        assert key in r, key
    assert set(r["per_evaluation_us"]) == {"plant", "projection", "reduced"}
    assert r["paper_example"]["final_state_error"] <= r["paper_example"]["target_final_state_error"]
    assert r["peer"]["final_state_error"] <= 1e-6 and r["peer"]["rhs_evaluations"] > 0
    assert [row["links"] for row in r["scaling"]] == [2, 4, 8]
    assert "closed loop, projection formulation" in capsys.readouterr().out


def test_generated_arms_are_valid_descriptions(tmp_path):
    for links in (2, 16):
        path = tmp_path / f"arm{links}.yaml"
        path.write_text(generated_arm_description(links))
        d = load_description(path)
        assert d.num_positions == 3 + links
        assert abs(sum(j.a for j in d.joints[3:]) - 0.318) < 1e-12
