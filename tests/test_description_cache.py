"""Robot descriptions parsed once per file content and shared (drake_mm/model/description_cache.py)."""

from conftest import written

from drake_mm.description.paths import bundled_robot_path
from drake_mm.model.description_cache import cached_description


def test_a_description_is_parsed_once_and_shared():
    assert cached_description("paper_5dof") is cached_description("paper_5dof")
    assert cached_description("paper_5dof") is cached_description(bundled_robot_path("paper_5dof"))


def test_an_edited_file_is_parsed_again(tmp_path):
    text = bundled_robot_path("paper_5dof").read_text()
    path = written(tmp_path / "robot.yaml", text)
    first = cached_description(path)
    assert cached_description(path) is first
    written(path, text.replace("name: paper_5dof", "name: edited"))
    edited = cached_description(path)
    assert edited is not first and edited.name == "edited" and first.name == "paper_5dof"


def test_loading_validating_and_building_leave_the_shared_description_as_it_was():
    """Shared means nobody may change it: a mismatch derives its own, each formulation only reads it."""
    from drake_mm.scenario.loading import load_scenario
    from drake_mm.station.closed_loop import build_closed_loop
    before = repr(cached_description("paper_5dof"))
    for text in ("{model_mismatch: {mass_scale: [1.5], length_scale: [1.1], center_of_mass_offset: [[0, 0, 0.01]]}}",
                 "{formulation: reduced}", "{formulation: contact}"):
        build_closed_loop(load_scenario("paper_5dof", text))
    assert repr(cached_description("paper_5dof")) == before
