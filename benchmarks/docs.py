"""Regenerate every committed result under ``docs/``: each by the command the README names.

``python -m benchmarks.docs [--only NAME ...] [--list]``

runs, one after the other, every command whose results the README shows, with the arguments
that made the committed files, and writes each command's standard output to
``docs/<name>-stdout.md`` (whole or not at all). The README's tables are copied from those
files; ``tests/benchmarks/test_docs_drift.py`` checks that the committed benchmark is what a
fresh run prints. In a clone of your own, run the commands without ``--out docs/...`` (their
defaults write under ``results/``) so as to keep the shipped files; this command is the
maintainers' way to bring ``docs/`` up to date after a change of behaviour.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from agents.cli import command_parser
from agents.output import exit_on_interrupt, write_text_atomically

__all__ = ["DOCS", "DocsCommand", "main"]

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class DocsCommand:
    """One command behind committed results.

    :param name: its name, and that of its ``docs/<name>-stdout.md``.
    :param module: the module run with ``python -m``.
    :param args: its arguments.
    :param stdout: whether its standard output is kept as ``docs/<name>-stdout.md``.
    """

    name: str
    module: str
    args: tuple[str, ...]
    stdout: bool = True

    @property
    def command(self) -> str:
        return " ".join(("python", "-m", self.module, *self.args))


DOCS: tuple[DocsCommand, ...] = (
    DocsCommand("benchmark", "benchmarks.compare", ("--out", "docs/benchmark", "--no-progress")),
    DocsCommand("models", "benchmarks.models", ("--no-progress",)),
    DocsCommand("cbf_sweep", "benchmarks.cbf_sweep", ("--out", "docs/cbf_sweep")),
    DocsCommand(
        "cbf_sweep_ppo",
        "benchmarks.cbf_sweep",
        (
            *("--policies", "ppo-bare", "ppo-supervised"),
            *("--lookahead", "0.02", "0.05", "0.1", "0.2"),
            *("--gamma", "2", "5"),
            *("--episodes", "200", "--out", "docs/cbf_sweep_ppo"),
        ),
    ),
    DocsCommand("robustness", "benchmarks.robustness", ("--out", "docs/robustness")),
    DocsCommand("attack", "benchmarks.attack", ("--out", "docs/attack")),
    DocsCommand("liveness", "benchmarks.liveness", ("--out", "docs/liveness/liveness.json")),
    DocsCommand(
        "liveness_clutter",
        "benchmarks.liveness",
        ("--scenario", "clutter", "--seconds", "120", "--out", "docs/liveness_clutter/liveness.json"),
    ),
    DocsCommand("paper_figure", "benchmarks.paper_figure", ("--out", "docs/img"), stdout=False),
    DocsCommand(
        "episode_gif", "benchmarks.episode_gif", ("--out", "docs/animation/supervised.gif"), stdout=False
    ),
    DocsCommand("throughput", "benchmarks.throughput", ()),
)
"""Every command whose results are committed, in the order they run."""


def build_parser():  # type: ignore[no-untyped-def]
    parser = command_parser("benchmarks.docs", __doc__)
    names = [c.name for c in DOCS]
    parser.add_argument("--only", nargs="+", choices=names, default=names, help="the commands to run")
    parser.add_argument("--list", action="store_true", help="print the commands and stop")
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    chosen = [c for c in DOCS if c.name in args.only]
    if args.list:
        for c in chosen:
            print(f"{c.command}" + (f"  > docs/{c.name}-stdout.md" if c.stdout else ""))
        return
    start = time.perf_counter()
    for c in chosen:
        began = time.perf_counter()
        print(f"{c.command} ...", flush=True)
        result = subprocess.run(
            [sys.executable, "-m", c.module, *c.args], cwd=ROOT, capture_output=True, text=True, check=False
        )
        if result.returncode != 0:
            sys.stderr.write(result.stderr)
            raise SystemExit(f"{c.command} failed with status {result.returncode}")
        if c.stdout:
            write_text_atomically(ROOT / "docs" / f"{c.name}-stdout.md", result.stdout)
        print(f"  done in {time.perf_counter() - began:.0f} s", flush=True)
    print(f"(wall time {time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    exit_on_interrupt(main)
