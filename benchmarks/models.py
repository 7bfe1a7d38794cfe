"""The shipped models, evaluated on held-out starts: the README's table of models.

``python -m benchmarks.models [--episodes 500]``

evaluates every model of :data:`agents.pretrained.MODELS` on its scenario, alone and under the
supervisor (predictive trigger), over episodes from :data:`agents.rollout.EVALUATION_SEED`
on (seeds training never used), and prints each model's reproducing command and the training
time measured when it was trained (from its card).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from agents.metrics import Summary
from agents.pretrained import MODELS, load_pretrained, model_card
from agents.rollout import EVALUATION_SEED, evaluate

__all__ = ["evaluate_models", "main"]


def evaluate_models(episodes: int, *, names: Sequence[str] = tuple(MODELS)) -> list[tuple[str, str, Summary]]:
    """``(model, "alone" | "supervised", summary)`` for every model and both settings.

    :param episodes: held-out episodes per row.
    :param names: the models, from :data:`agents.pretrained.MODELS`.
    """
    rows = []
    for name in names:
        card = model_card(name)
        model = load_pretrained(name)
        for supervised in (False, True):
            result = evaluate(
                model,
                scenario=card["config"]["scenario"],
                episodes=episodes,
                seed=EVALUATION_SEED,
                supervised=supervised,
            )
            rows.append((name, "supervised" if supervised else "alone", result.summary))
    return rows


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=500)
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be positive, got {args.episodes}")
    rows = evaluate_models(args.episodes)
    print(f"Held-out evaluation: {args.episodes} episodes per row, seeds {EVALUATION_SEED} onwards.\n")
    print("| model | evaluated | success [95% CI] | violation [95% CI] | mean cost | mean time to goal [s] |")
    print("|---|---|---:|---:|---:|---:|")
    for name, setting, s in rows:
        print(
            f"| {name} | {setting} | {s.success} | {s.failure} | {s.mean_cost:.3f} | {s.time_to_goal:.2f} |"
        )
    print("\n| model | reproduce with | training time here [s] |")
    print("|---|---|---:|")
    for name in MODELS:
        card = model_card(name)
        print(f"| {name} | `{card['command']}` | {card['training_seconds']:.0f} |")


if __name__ == "__main__":
    main()
