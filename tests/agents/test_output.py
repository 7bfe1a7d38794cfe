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


def test_an_interrupt_that_leaves_an_object_half_built_still_ends_with_the_message(tmp_path):
    """A Ctrl-C inside a library's constructor (pyparsing's, under matplotlib) leaves an object
    whose finaliser fails at exit; the command still exits 130 with its message as the last line."""
    import subprocess
    import sys

    script = tmp_path / "command.py"
    script.write_text(
        "from agents.output import exit_on_interrupt\n"
        "class HalfBuilt:\n"
        "    def __init__(self):\n"
        "        raise KeyboardInterrupt\n"
        "        self.expr = None\n"
        "    def __del__(self):\n"
        "        self.expr is None\n"
        "def main():\n"
        "    global kept\n"
        "    kept = HalfBuilt.__new__(HalfBuilt)\n"
        "    kept.__init__()\n"
        "exit_on_interrupt(main)\n"
    )
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=root, timeout=60)
    assert done.returncode == 130
    assert done.stderr.rstrip().endswith("(or the new one, if it was already in place)"), done.stderr
    assert "Exception ignored" not in done.stderr
