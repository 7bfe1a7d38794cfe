"""Every benchmark command's command line: plain-text help that names ``python -m`` and lists each
option with its default, and bad values (out of range, not finite) as argparse errors, exit code 2
with the option named, never a traceback. Only ``--help`` and parse errors run here: argparse exits
before any benchmark work starts."""

import re

import pytest

from benchmarks import attack, cbf_sweep, compare, liveness, paper_figure, robustness, soak, throughput

COMMANDS = {
    "attack": attack,
    "cbf_sweep": cbf_sweep,
    "compare": compare,
    "liveness": liveness,
    "paper_figure": paper_figure,
    "robustness": robustness,
    "soak": soak,
    "throughput": throughput,
}

REST_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|obj|exc|math):`")


def help_text(name, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    with pytest.raises(SystemExit) as exit_info:
        COMMANDS[name].main(["--help"])
    assert exit_info.value.code in (0, None)
    return capsys.readouterr().out


def option_entries(text):
    """``{option: (heading, help)}`` for every option of the help's ``options:`` section; the
    heading is the option strings and metavars, the help its (unwrapped) text."""
    section = text.split("\noptions:\n", 1)[1]
    entries = {}
    current = None
    for line in section.splitlines():
        if line.startswith("  -") and not line.startswith("   "):
            heading, _, first = line.strip().partition("  ")
            current = [heading, first.strip()]
            for option in re.findall(r"--[\w-]+", heading):
                entries[option] = current
        elif line.startswith("   ") and current is not None:
            current[1] = f"{current[1]} {line.strip()}".strip()
        else:
            break  # the end of the section
    return {option: (heading, help_) for option, (heading, help_) in entries.items()}


def is_flag(heading):
    """Option strings only, no metavar: a switch."""
    return all(word.startswith("-") for word in heading.replace(",", " ").split())


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_help_is_plain_text_and_names_the_module(name, capsys, monkeypatch):
    text = help_text(name, capsys, monkeypatch)
    assert text.startswith(f"usage: python -m benchmarks.{name}")
    assert "``" not in text
    assert not REST_ROLE.search(text), REST_ROLE.search(text)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_help_lists_every_option_with_its_help_and_default(name, capsys, monkeypatch):
    entries = option_entries(help_text(name, capsys, monkeypatch))
    declared = {
        option
        for action in COMMANDS[name].build_parser()._actions
        for option in action.option_strings
        if option.startswith("--")
    }
    assert set(entries) == declared
    for option, (heading, help_) in entries.items():
        if option == "--help":
            continue
        assert help_, f"{option} has no help text"
        assert not help_.startswith("default:"), f"{option} shows only its default: {help_!r}"
        assert "default" in help_ or is_flag(heading), f"{option}: {help_!r}"


BAD_VALUES = [
    # (command, arguments, the option named, what the message says was expected)
    ("attack", ["--episodes", "0"], "--episodes", "positive integer"),
    ("attack", ["--seconds", "0"], "--seconds", "positive number"),
    ("attack", ["--periods", "0.05", "0"], "--periods", "positive number"),
    ("attack", ["--levels", "nan"], "--levels", "finite number"),
    ("attack", ["--levels", "-0.5"], "--levels", "non-negative number"),
    ("attack", ["--levels", "0.5", "3"], "--levels", "[0, 3)"),
    ("attack", ["--seed", "-11"], "--seed", "non-negative integer"),
    ("cbf_sweep", ["--episodes", "0"], "--episodes", "positive integer"),
    ("cbf_sweep", ["--seed", "-11"], "--seed", "non-negative integer"),
    ("cbf_sweep", ["--gamma", "nan"], "--gamma", "finite number"),
    ("cbf_sweep", ["--lookahead", "0"], "--lookahead", "positive"),
    ("compare", ["--episodes", "0"], "--episodes", "positive"),
    ("compare", ["--episodes", "1.5"], "--episodes", "int"),
    ("compare", ["--workers", "0"], "--workers", "positive integer"),
    ("compare", ["--seed", "-11"], "--seed", "non-negative integer"),
    ("compare", ["--disturbance", "nan"], "--disturbance", "finite number"),
    ("compare", ["--disturbance", "0", "-1"], "--disturbance", "non-negative"),
    ("liveness", ["--seconds", "0"], "--seconds", "positive number"),
    ("liveness", ["--seconds", "inf"], "--seconds", "finite number"),
    ("liveness", ["--dt", "-0.05"], "--dt", "positive"),
    ("liveness", ["--bound", "0"], "--bound", "positive"),
    ("liveness", ["--bound", "nan"], "--bound", "finite number"),
    ("liveness", ["--layouts", "0"], "--layouts", "positive integer"),
    ("liveness", ["--first-layout", "-1"], "--first-layout", "non-negative integer"),
    ("liveness", ["--scenario", "maze"], "--scenario", "invalid choice"),
    ("paper_figure", ["--dt", "0"], "--dt", "positive number"),
    ("paper_figure", ["--dt", "nan"], "--dt", "finite number"),
    ("paper_figure", ["--starts", "5"], "--starts", "integer >= 12"),
    ("robustness", ["--levels", "nan"], "--levels", "finite number"),
    ("robustness", ["--levels", "0", "-0.1"], "--levels", "non-negative number"),
    ("robustness", ["--episodes", "0"], "--episodes", "positive integer"),
    ("robustness", ["--seed", "-11"], "--seed", "non-negative integer"),
    ("soak", ["--robots", "0"], "--robots", "positive integer"),
    ("soak", ["--steps", "-1"], "--steps", "positive integer"),
    ("throughput", ["--rounds", "0"], "--rounds", "positive integer"),
]


@pytest.mark.parametrize(
    ("name", "argv", "option", "expected"),
    BAD_VALUES,
    ids=[f"{name} {' '.join(argv)}" for name, argv, _, _ in BAD_VALUES],
)
def test_bad_values_are_argparse_errors(name, argv, option, expected, capsys):
    with pytest.raises(SystemExit) as exit_info:
        COMMANDS[name].main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    prefix = f"python -m benchmarks.{name}: error: "
    (message,) = [line for line in err.splitlines() if line.startswith(prefix)]
    assert option in message and expected in message, message
