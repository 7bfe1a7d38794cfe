"""A user's own layout, from a JSON file or a ``module:attribute``: what ``--scenario-file`` reads.

The JSON format (every length in metres, angles in radians; ``goal``, ``start`` and ``name`` are
optional)::

    {
      "name": "two_pillars",
      "goal": [0.0, 0.0],
      "obstacles": [
        {"center": [1.0, 0.4], "safety_distance": 0.3, "release_distance": 0.36},
        {"center": [1.0, -0.5], "safety_distance": 0.25, "release_distance": 0.3}
      ],
      "start": {"radius": [1.8, 2.4], "bearing": [-0.5, 0.5], "heading": [-3.14159, 3.14159]}
    }

``start`` takes the keywords of :class:`~multigoal_env.scenario.StartRegion` (``bearing`` and
``heading`` default to every direction); without it, starts are drawn on the annulus of radius
1.5 to 2.5 m about the goal. Every value is validated by the classes themselves, so a bad file
gets the same message as the same mistake in Python, prefixed by where it is
(``obstacles[1]: Expected `release_distance` (R) to exceed ...``); an unknown key is an error
that names it.

``module:attribute`` names a :class:`~multigoal_env.scenario.Scenario` or any scenario source
(``sample(rng) -> Scenario``, e.g. a :class:`~multigoal_env.scenario.ClutterGenerator`), or a
function of no arguments returning one.
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from multigoal_env.scenario import Obstacle, Scenario, ScenarioSource, StartRegion

__all__ = ["DEFAULT_START", "load_scenario", "scenario_from_dict"]

DEFAULT_START = StartRegion(radius=(1.5, 2.5))
"""The start region of a file that gives none: an annulus about the goal, every bearing and heading."""

_KEYS = {"name", "goal", "obstacles", "start"}
_OBSTACLE_KEYS = {"center", "safety_distance", "release_distance"}
_START_KEYS = {"radius", "bearing", "heading"}


def _pair(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _check_keys(where: str, data: Any, allowed: set[str], required: set[str]) -> None:
    if not isinstance(data, Mapping):
        raise ValueError(f"{where}: expected an object, actually: {data!r}")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}; known keys: {', '.join(sorted(allowed))}")
    missing = sorted(required - set(data))
    if missing:
        raise ValueError(f"{where}: missing key {missing[0]!r}")


def scenario_from_dict(data: Any, *, default_name: str = "custom") -> Scenario:
    """The :class:`~multigoal_env.scenario.Scenario` that ``data`` (the JSON format) describes.

    :param data: the parsed JSON object.
    :param default_name: the name when ``data`` has none.
    """
    _check_keys("scenario", data, _KEYS, {"obstacles"})
    if not isinstance(data["obstacles"], list):
        raise ValueError(f"obstacles: expected a list, actually: {data['obstacles']!r}")
    obstacles = []
    for i, entry in enumerate(data["obstacles"]):
        where = f"obstacles[{i}]"
        _check_keys(where, entry, _OBSTACLE_KEYS, _OBSTACLE_KEYS)
        try:
            obstacles.append(
                Obstacle(
                    center=_pair(entry["center"]),
                    safety_distance=entry["safety_distance"],
                    release_distance=entry["release_distance"],
                )
            )
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None
    start = DEFAULT_START
    if "start" in data:
        _check_keys("start", data["start"], _START_KEYS, {"radius"})
        try:
            start = StartRegion(**{key: _pair(value) for key, value in data["start"].items()})
        except ValueError as error:
            raise ValueError(f"start: {error}") from None
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ValueError(f"name: expected a non-empty string, actually: {name!r}")
    try:
        return Scenario(
            obstacles=tuple(obstacles), goal=_pair(data.get("goal", (0.0, 0.0))), start=start, name=name
        )
    except ValueError as error:
        raise ValueError(f"scenario: {error}") from None


def load_scenario(spec: str) -> tuple[str, Scenario | ScenarioSource]:
    """``(name, source)`` from a JSON file's path or a ``module:attribute``.

    :param spec: ``path/to/layout.json`` or ``package.module:attribute``.
    :raises ValueError: the file or attribute is missing or invalid (the message says where).
    """
    path = Path(spec)
    if path.suffix == ".json" or path.exists():
        if not path.is_file():
            raise ValueError(f"No scenario file at {spec}" + (" (a directory)" if path.is_dir() else ""))
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as error:
            raise ValueError(f"Cannot read {spec}: {error}") from None
        except json.JSONDecodeError as error:
            raise ValueError(f"{spec} is not JSON: {error}") from None
        try:
            scenario = scenario_from_dict(data, default_name=path.stem)
        except ValueError as error:
            raise ValueError(f"{spec}: {error}") from None
        return scenario.name, scenario
    module_name, _, attribute = spec.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"Expected a .json file or `module:attribute`, actually: {spec!r}")
    try:
        value = getattr(importlib.import_module(module_name), attribute)
        if isinstance(value, type) or (callable(value) and not isinstance(value, (Scenario, ScenarioSource))):
            value = value()  # a class (its default instance) or a factory
    except (ImportError, AttributeError, TypeError, ValueError) as error:
        raise ValueError(f"Cannot load {spec!r}: {error}") from None
    if not isinstance(value, (Scenario, ScenarioSource)):
        raise ValueError(
            f"Expected {spec!r} to be a Scenario or a source with sample(rng), actually: {value!r}"
        )
    return getattr(value, "name", attribute), value
