"""The shipped models, evaluated on held-out starts, on their own scenario and on the other one:
the README's table of models.

``python -m benchmarks.models [--episodes 500]``

evaluates every model of :data:`agents.pretrained.MODELS` on both scenarios, alone and under the
supervisor (predictive trigger), over episodes from :data:`agents.rollout.EVALUATION_SEED` on
(seeds training never used), and prints each model's reproducing command and the training time
measured when it was trained (from its card). A clutter model on the paper scenario is the test
of generalisation: the clutter scenario draws 0 to 6 obstacles, so a layout of one obstacle and
padded slots is in its training distribution; a paper model on clutter is out of it (it has
never seen more than one obstacle).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence

from agents.cli import command_parser, positive_int
from agents.metrics import Summary, number
from agents.output import exit_on_interrupt
from agents.pretrained import MODELS, load_pretrained, model_card
from agents.rollout import EVALUATION_SEED, evaluate
from multigoal_env.scenario import SCENARIO_NAMES

__all__ = ["evaluate_models", "main"]


def evaluate_models(
    episodes: int,
    *,
    names: Sequence[str] = tuple(MODELS),
    scenarios: Sequence[str] = SCENARIO_NAMES,
    progress: bool = False,
) -> list[tuple[str, str, str, Summary]]:
    """``(model, scenario evaluated, "alone" | "supervised", summary)`` for every model, scenario
    and setting.

    :param episodes: held-out episodes per row.
    :param names: the models, from :data:`agents.pretrained.MODELS`.
    :param scenarios: the scenarios to evaluate every model on.
    :param progress: show a progress bar (tqdm, as SB3's).
    """
    from tqdm.auto import tqdm

    rows = []
    with tqdm(total=len(names) * len(scenarios) * 2, unit="row", disable=not progress, desc="models") as bar:
        for name in names:
            model = load_pretrained(name)
            for scenario in scenarios:
                for supervised in (False, True):
                    result = evaluate(
                        model,
                        scenario=scenario,
                        episodes=episodes,
                        seed=EVALUATION_SEED,
                        supervised=supervised,
                    )
                    rows.append((name, scenario, "supervised" if supervised else "alone", result.summary))
                    bar.update()
    return rows


def build_parser() -> argparse.ArgumentParser:
    parser = command_parser("benchmarks.models", __doc__)
    parser.add_argument("--episodes", type=positive_int, default=500, help="held-out episodes per row")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    parser = build_parser()
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows = evaluate_models(args.episodes, progress=not args.no_progress)
    print(f"Held-out evaluation: {args.episodes} episodes per row, seeds {EVALUATION_SEED} onwards.\n")
    print(
        "| model | trained on | evaluated on | shield | success [95% CI] | violation [95% CI] "
        "| mean cost | mean time to goal [s] |"
    )
    print("|---|---|---|---|---:|---:|---:|---:|")
    for name, scenario, setting, s in rows:
        trained = model_card(name)["config"]["scenario"]
        print(
            f"| {name} | {trained} | {scenario} | {'supervisor' if setting == 'supervised' else 'none'} "
            f"| {s.success} | {s.failure} | {number(s.mean_cost)} | {number(s.time_to_goal, '.2f')} |"
        )
    print("\n| model | reproduce with | training time here [s] |")
    print("|---|---|---:|")
    for name in MODELS:
        card = model_card(name)
        print(f"| {name} | `{card['command']}` | {card['training_seconds']:.0f} |")
    print(f"\n(wall time {time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    exit_on_interrupt(main)
