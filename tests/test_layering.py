"""The layers import only downwards, and the heavy dependencies only where they are used.

plant (``multigoal_env``) < controllers (``agents``' laws) < shields (``wrappers``) < harness
(``agents``' evaluation, training and models) < commands (``benchmarks``). The import statements
are read with ``ast`` (every statement, function-local ones included); what a fresh interpreter
loads is checked in subprocesses, by the modules left in ``sys.modules``, not by timing.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import agents

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "stable_baselines3", "matplotlib", "pygame", "ray")
HARNESS = (
    "agents.metrics",
    "agents.rollout",
    "agents.recording",
    "agents.train",
    "agents.pretrained",
    "agents.callbacks",
    "agents.lagrangian",
    "agents.output",
    "agents.cli",
    "agents.rllib",
)
"""The harness modules of ``agents``; the others are the controllers and light policies."""
COMMANDS = (
    "agents.train",
    "benchmarks.attack",
    "benchmarks.cbf_sweep",
    "benchmarks.compare",
    "benchmarks.docs",
    "benchmarks.engines",
    "benchmarks.episode_gif",
    "benchmarks.liveness",
    "benchmarks.models",
    "benchmarks.paper_figure",
    "benchmarks.robustness",
    "benchmarks.soak",
    "benchmarks.throughput",
)


def module_name(path):
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_files(package):
    return sorted((ROOT / package).rglob("*.py"))


def imported(path):
    """The modules that ``path``'s import statements name (``from a import b`` names ``a`` and
    ``a.b``, which may be a submodule)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    here = module_name(path).split(".")
    is_package = path.name == "__init__.py"
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = here if is_package else here[:-1]
                base = base[: len(base) - (node.level - 1)]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module
            names.add(module)
            names.update(f"{module}.{alias.name}" for alias in node.names)
    return names


def imports_of(package, forbidden):
    """``(file, module)`` for every import in ``package`` of a module in or under ``forbidden``."""
    found = []
    for path in package_files(package):
        for name in sorted(imported(path)):
            if any(name == f or name.startswith(f + ".") for f in forbidden):
                found.append((str(path.relative_to(ROOT)), name))
    return found


def test_layering_the_plant_imports_no_layer_above_it():
    assert imports_of("multigoal_env", ("wrappers", "agents", "benchmarks")) == []


def test_layering_the_shields_import_neither_the_harness_nor_the_commands():
    harness_names = tuple(f"agents.{name}" for name in agents._LAZY)  # `from agents import evaluate`
    assert imports_of("wrappers", (*HARNESS, *harness_names, "benchmarks")) == []


def controllers():
    return {module_name(path) for path in package_files("agents")} - set(HARNESS)


def test_layering_the_controllers_import_neither_shields_harness_nor_commands():
    """The package ``__init__`` included: ``wrappers`` imports the obstacle avoider through it."""
    forbidden = ("wrappers", *HARNESS, "benchmarks")
    found = [hit for hit in imports_of("agents", forbidden) if module_name(ROOT / hit[0]) in controllers()]
    assert found == []


def test_layering_every_command_is_checked():
    """Every module that runs as a script (``if __name__ == "__main__"``) is in COMMANDS."""
    scripts = {
        module_name(path)
        for package in ("agents", "benchmarks")
        for path in package_files(package)
        if '__name__ == "__main__"' in path.read_text(encoding="utf-8")
    }
    assert scripts == set(COMMANDS)


def test_harness_names_stay_reachable_from_the_package():
    from agents import metrics, pretrained, recording, rollout

    assert agents.evaluate is rollout.evaluate
    assert agents.EVALUATION_SEED == rollout.EVALUATION_SEED
    assert agents.summarize is metrics.summarize
    assert agents.record_episode is recording.record_episode
    assert agents.load_pretrained is pretrained.load_pretrained
    assert agents.PRETRAINED_MODELS is pretrained.MODELS
    assert set(agents.__all__) <= set(dir(agents))
    with pytest.raises(AttributeError, match="module 'agents' has no attribute 'evaluation'"):
        agents.evaluation  # noqa: B018


def run_python(code):
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


@pytest.mark.slow
def test_importing_the_packages_loads_no_heavy_dependency():
    run_python(
        "import multigoal_env, wrappers, agents; import sys; "
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules "
        "and 'matplotlib' not in sys.modules and 'ray' not in sys.modules"
    )


@pytest.mark.slow
def test_importing_agents_loads_no_harness_module_and_no_shield():
    loaded = run_python(
        "import sys, agents; print(' '.join(m for m in sys.modules if m.startswith(('agents.', 'wrappers'))))"
    ).split()
    assert loaded and set(loaded) <= controllers()


@pytest.mark.slow
@pytest.mark.parametrize("command", COMMANDS)
def test_help_loads_no_heavy_dependency(command):
    code = f"""
import runpy, sys
sys.argv = [{command!r}, "--help"]
try:
    runpy.run_module({command!r}, run_name="__main__")
except SystemExit as error:
    assert error.code in (0, None), error.code
print("loaded:", *(name for name in {HEAVY!r} if name in sys.modules))
"""
    out = run_python(code)
    assert "usage:" in out
    assert out.splitlines()[-1] == "loaded:", f"{command} --help: {out.splitlines()[-1]}"
