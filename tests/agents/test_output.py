"""Result files: strict JSON (no bare NaN), the committed ones included."""

import json
import math
from pathlib import Path

import pytest

from agents.output import strict_json

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
COMMITTED = sorted(DOCS.glob("*/*.json")) + sorted((ROOT / "agents" / "models").glob("*.json"))


def refuse(constant):
    raise ValueError(f"not strict JSON: {constant}")


def test_non_finite_values_become_null_at_any_depth():
    text = strict_json({"a": math.nan, "b": [1.0, math.inf, {"c": -math.inf}], "d": (2, "x")})
    assert json.loads(text, parse_constant=refuse) == {
        "a": None,
        "b": [1.0, None, {"c": None}],
        "d": [2, "x"],
    }
    assert text.endswith("\n")


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_committed_result_file_is_strict_json(path):
    json.loads(path.read_text(), parse_constant=refuse)
