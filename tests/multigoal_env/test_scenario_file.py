"""A user's own layout from a JSON file or a module:attribute (issue 15, item 7)."""

import json
import re

import pytest

from multigoal_env import ClutterGenerator, Scenario
from multigoal_env.scenario_file import DEFAULT_START, load_scenario, scenario_from_dict

LAYOUT = {
    "name": "two_pillars",
    "goal": [0.0, 0.0],
    "obstacles": [
        {"center": [1.0, 0.4], "safety_distance": 0.3, "release_distance": 0.36},
        {"center": [1.0, -0.5], "safety_distance": 0.25, "release_distance": 0.3},
    ],
    "start": {"radius": [1.8, 2.4], "bearing": [-0.5, 0.5]},
}


def test_the_documented_example_is_a_scenario(tmp_path):
    path = tmp_path / "layout.json"
    path.write_text(json.dumps(LAYOUT))
    name, scenario = load_scenario(str(path))
    assert name == "two_pillars" and isinstance(scenario, Scenario)
    assert scenario.rows == ((1.0, 0.4, 0.3, 0.36), (1.0, -0.5, 0.25, 0.3))
    assert scenario.start.radius == (1.8, 2.4) and scenario.start.bearing == (-0.5, 0.5)


def test_defaults_name_goal_and_start(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"obstacles": []}))
    name, scenario = load_scenario(str(path))
    assert name == "mine" and scenario.goal == (0.0, 0.0) and scenario.start == DEFAULT_START


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"walls": []}, "scenario: unknown key 'walls'; known keys: goal, name, obstacles, start"),
        ({"obstacles": "none"}, "obstacles: expected a list, actually: 'none'"),
        (
            {"obstacles": [{"center": [1, 0], "safety_distance": 0.3}]},
            "obstacles[0]: missing key 'release_distance'",
        ),
        (
            {"obstacles": [{"center": [1, 0], "safety_distance": 0.3, "release_distance": 0.2}]},
            "obstacles[0]: Expected `release_distance` (R) to exceed `safety_distance` (rho) = 0.3, actually: 0.2",
        ),
        ({"start": {"radius": [0, 1]}}, "start: Expected `radius` to be positive, actually: (0, 1)"),
        ({"goal": [1.0, 0.4]}, "scenario: Expected"),  # the goal inside a release disk
        ({"name": ""}, "name: expected a non-empty string"),
    ],
)
def test_bad_files_get_the_classes_messages_and_where(tmp_path, change, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({**LAYOUT, **change}))
    with pytest.raises(ValueError, match=re.escape(f"{path}: {message}")):
        load_scenario(str(path))


def test_missing_or_broken_files_and_specs():
    with pytest.raises(ValueError, match=re.escape("No scenario file at nowhere.json")):
        load_scenario("nowhere.json")
    with pytest.raises(ValueError, match=re.escape("Expected a .json file or `module:attribute`")):
        load_scenario("layout")
    with pytest.raises(ValueError, match=re.escape("Cannot load 'multigoal_env:nothing'")):
        load_scenario("multigoal_env:nothing")
    with pytest.raises(ValueError, match="to be a Scenario or a source with sample"):
        load_scenario("multigoal_env:SCENARIO_NAMES")


def test_module_attribute_takes_scenarios_sources_and_factories():
    name, scenario = load_scenario("multigoal_env:paper_scenario")  # a function returning one
    assert name == "paper" and isinstance(scenario, Scenario)
    name, source = load_scenario("multigoal_env:ClutterGenerator")  # a class: its default instance
    assert name == "clutter" and isinstance(source, ClutterGenerator)
    assert scenario_from_dict({"obstacles": []}).name == "custom"


def test_the_readme_example_is_valid(tmp_path):
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    block = readme.split("```json\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "example.json"
    path.write_text(block)
    name, scenario = load_scenario(str(path))
    assert name == "two_pillars" and len(scenario.obstacles) == 2


def test_odd_inputs_are_value_errors_too(tmp_path):
    """A review's findings: a huge integer, a directory, a non-UTF-8 file, a class needing
    arguments, a relative module name."""
    huge = tmp_path / "huge.json"
    huge.write_text(
        '{"obstacles": [{"center": [1'
        + "0" * 400
        + ', 0], "safety_distance": 0.3, "release_distance": 0.4}]}'
    )
    with pytest.raises(ValueError, match=re.escape("obstacles[0]: Expected `center` to be finite numbers")):
        load_scenario(str(huge))
    folder = tmp_path / "layouts.json"
    folder.mkdir()
    with pytest.raises(ValueError, match=re.escape("(a directory)")):
        load_scenario(str(folder))
    latin = tmp_path / "latin.json"
    latin.write_bytes(b'{"name": "caf\xe9", "obstacles": []}')
    with pytest.raises(ValueError, match="Cannot read"):
        load_scenario(str(latin))
    for spec in ("multigoal_env.scenario:Scenario", ".relative:thing"):
        with pytest.raises(ValueError, match=re.escape(f"Cannot load {spec!r}")):
            load_scenario(spec)
