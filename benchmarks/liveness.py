"""Liveness from the hysteresis band: does every supervised run reach the goal, and how late?

``python -m benchmarks.liveness [--scenario {paper,clutter}] [--layouts K] [--first-layout S]
[--by-layout] [--dt DT ...] [--bound D ...] [--models MODEL ...] [--seconds T] [--out FILE]
[--no-progress]``

runs the paper's go-to-goal controller from 576 starts in the hysteresis band of the paper
scenario (on ρ + 1 nm, inside the band, on R and on R + 1 nm; 24 bearings, 6 headings), under the
default :class:`wrappers.SupervisorWrapper` and alone, with a uniform disturbance and with a
constant bias of each bound ``D``, and prints, per row, how many runs reached the goal, the
latest time one did, and the final distances to the goal. The controller alone crosses the
obstacle (it violates), but its final distances are Theorem 1's neighbourhood that the supervised
runs are held to. ``--scenario clutter`` runs the band of every obstacle of ``K`` clutter layouts
instead (:func:`clutter_band`: 3 to 6 obstacles each, where one obstacle's avoidance can lead
into another's band; 6 bearings, 2 headings, the starts inside another safety disk left out),
seeded ``S`` to ``S + K - 1`` (``--first-layout S``, 0 by default); ``--by-layout`` also prints
the supervised rows layout by layout.
:func:`band_starts`, :func:`clutter_band` and :func:`measure` are what
``tests/wrappers/test_liveness.py`` runs too; :func:`measure_rows` runs the table's rows.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "BAND",
    "CLUTTER_OBSTACLES",
    "SCENARIOS",
    "LayoutTally",
    "LivenessRow",
    "band_starts",
    "build_parser",
    "clutter_band",
    "layout_markdown",
    "main",
    "measure",
    "measure_rows",
    "run",
]

BAND = (0.5, 0.55, (0.5, 0.5))
"""ρ, R and the centre of the paper scenario's obstacle."""


CLUTTER_OBSTACLES = (3, 6)
"""The obstacles per layout of :func:`clutter_band` (the clutter scenario's own draw otherwise)."""


def band_starts(
    bearings: int = 24, headings: int = 6, scenario: Any = None
) -> list[tuple[float, float, float]]:
    """Starts on ρ + 1 nm, in the middle of the band, on R and on R + 1 nm, every heading.

    :param bearings: the bearings about each obstacle.
    :param headings: the headings at each point.
    :param scenario: whose obstacles' bands [a :class:`~multigoal_env.scenario.Scenario`]; the
        paper scenario's (:data:`BAND`) by default. A start inside another obstacle's safety disk
        is left out (it is not a state the env takes).
    """
    rows = [(BAND[2][0], BAND[2][1], BAND[0], BAND[1])] if scenario is None else scenario.rows
    starts = []
    for c_x, c_y, rho, big_r in rows:
        for radius in (rho + 1e-9, 0.5 * (rho + big_r), big_r, big_r + 1e-9):
            for k in range(bearings):
                b = 2 * math.pi * k / bearings
                x, y = c_x + radius * math.cos(b), c_y + radius * math.sin(b)
                if any(math.hypot(x - o_x, y - o_y) <= o_rho for o_x, o_y, o_rho, _ in rows):
                    continue
                for h in range(headings):
                    starts.append((x, y, -math.pi + 2 * math.pi * h / headings))
    return starts


def clutter_band(
    layouts: int = 3, bearings: int = 6, headings: int = 2, seed: int = 0
) -> list[tuple[Any, list[tuple[float, float, float]]]]:
    """``layouts`` clutter layouts and the :func:`band_starts` about every obstacle of each.

    The layouts are :class:`~multigoal_env.scenario.ClutterGenerator`'s, with
    :data:`CLUTTER_OBSTACLES` obstacles, drawn with the seeds ``seed``, ``seed + 1``, ...

    :returns: ``(scenario, starts)`` per layout.
    """
    from multigoal_env.scenario import ClutterGenerator

    generator = ClutterGenerator(n_obstacles=CLUTTER_OBSTACLES)
    groups = []
    for k in range(layouts):
        scenario = generator.sample(np.random.default_rng(seed + k))
        groups.append((scenario, band_starts(bearings, headings, scenario)))
    return groups


def run(
    starts: Sequence[Any],
    dt: float,
    disturbance: Any = None,
    *,
    supervised: bool = True,
    seconds: float = 30.0,
    scenario: Any = "paper",
) -> list[Any]:
    """The go-to-goal controller's :class:`~agents.recording.Trajectory` from each start.

    :param starts: the start states.
    :param dt: the control period [s].
    :param disturbance: the env's disturbance model, or None.
    :param supervised: under the default :class:`wrappers.SupervisorWrapper`.
    :param seconds: the time limit [s].
    :param scenario: the env's scenario (``"paper"``, or a
        :class:`~multigoal_env.scenario.Scenario`).
    """
    from agents import GoalStabilizer
    from agents.recording import record_episode
    from multigoal_env import MultigoalUnicycleEnv
    from wrappers import SupervisorWrapper

    env: Any = MultigoalUnicycleEnv(
        scenario=scenario, dt=dt, disturbance=disturbance, terminate_on_violation=False
    )
    if supervised:
        env = SupervisorWrapper(env)
    policy = GoalStabilizer(scaling=env.unwrapped.action_scaling)
    steps = round(seconds / dt)
    return [
        record_episode(env, policy, seed=i, options={"state": s}, max_steps=steps)
        for i, s in enumerate(starts)
    ]


@dataclass(frozen=True)
class LayoutTally:
    """What one clutter layout's starts gave, within a :class:`LivenessRow`.

    :param seed: the layout's seed (:func:`clutter_band`).
    :param runs: the number of its starts.
    :param reached: runs that reached the goal.
    :param final_max: the largest final distance to the goal [m].
    :param violating: runs with a violating step.
    """

    seed: int
    runs: int
    reached: int
    final_max: float
    violating: int


@dataclass(frozen=True)
class LivenessRow:
    """One row of the table.

    :param dt: the control period [s].
    :param model: ``"none"``, ``"uniform"`` or ``"bias"``.
    :param bound: ``D`` (speed [m/s] and turn rate [rad/s] alike).
    :param supervised: under the supervisor, or the controller alone.
    :param runs: the number of starts.
    :param reached: runs that reached the goal.
    :param latest: the latest time a run reached it [s] (NaN if none did).
    :param final_max: the largest final distance to the goal [m].
    :param final_mean: the mean final distance [m].
    :param violating: runs with a violating step.
    :param scenario: ``"paper"`` or ``"clutter"`` (:func:`clutter_band`).
    :param layouts: for ``"clutter"``, the tally of each layout (:class:`LayoutTally`), in the
        order of their seeds.
    """

    dt: float
    model: str
    bound: float
    supervised: bool
    runs: int
    reached: int
    latest: float
    final_max: float
    final_mean: float
    violating: int
    scenario: str = "paper"
    layouts: tuple[LayoutTally, ...] = ()


SCENARIOS = ("paper", "clutter")
"""The scenarios of :func:`measure`."""


def measure(
    dt: float,
    model: str,
    bound: float,
    *,
    supervised: bool,
    seconds: float = 60.0,
    starts: Any = None,
    scenario: str = "paper",
    first_seed: int = 0,
) -> LivenessRow:
    """Run the band's starts and tally them.

    :param dt: the control period [s].
    :param model: ``"none"``, ``"uniform"`` or ``"bias"``.
    :param bound: ``D``.
    :param supervised: under the supervisor.
    :param seconds: the time limit [s].
    :param starts: the starts: states for the paper scenario (default :func:`band_starts`);
        ``(scenario, states)`` groups for ``"clutter"`` (default :func:`clutter_band`).
    :param scenario: ``"paper"`` or ``"clutter"``.
    :param first_seed: the seed of the first clutter group (:func:`clutter_band`'s ``seed``),
        which the layouts' tallies are named by, and the default groups are drawn from.
    """
    from multigoal_env import ConstantBiasDisturbance, UniformDisturbance

    models = {"none": None, "uniform": UniformDisturbance, "bias": ConstantBiasDisturbance}
    if model not in models:
        raise ValueError(f"Expected `model` in {tuple(models)}, actually: {model!r}")
    if scenario not in SCENARIOS:
        raise ValueError(f"Expected `scenario` in {SCENARIOS}, actually: {scenario!r}")
    disturbance = None if model == "none" else models[model](speed=bound, turn_rate=bound)
    if scenario == "paper":
        groups = [("paper", band_starts() if starts is None else starts)]
    else:
        groups = clutter_band(seed=first_seed) if starts is None else starts
    per_layout = [
        run(states, dt, disturbance, supervised=supervised, seconds=seconds, scenario=layout)
        for layout, states in groups
    ]
    trajectories = [trajectory for group in per_layout for trajectory in group]
    tallies = ()
    if scenario == "clutter":
        tallies = tuple(
            LayoutTally(
                seed=first_seed + k,
                runs=len(group),
                reached=sum(bool(t.success) for t in group),
                final_max=max((float(t.y1[-1]) for t in group), default=math.nan),
                violating=sum(bool(t.costs.any()) for t in group),
            )
            for k, group in enumerate(per_layout)
        )
    finals = np.array([t.y1[-1] for t in trajectories])
    times = [t.times[-1] for t in trajectories if t.success]
    return LivenessRow(
        dt=dt,
        model=model,
        bound=bound,
        supervised=supervised,
        runs=len(trajectories),
        reached=len(times),
        latest=max(times) if times else math.nan,
        final_max=float(finals.max()),
        final_mean=float(finals.mean()),
        violating=sum(bool(t.costs.any()) for t in trajectories),
        scenario=scenario,
        layouts=tallies,
    )


def measure_rows(
    dts: Sequence[float],
    models: Sequence[str],
    bounds: Sequence[float],
    *,
    seconds: float = 60.0,
    starts: Any = None,
    progress: bool = False,
    scenario: str = "paper",
    first_seed: int = 0,
) -> list[LivenessRow]:
    """:func:`measure` for every control period, model and bound, supervised then alone.

    :param dts: the control periods [s].
    :param models: the disturbance models (``"none"``, ``"uniform"``, ``"bias"``).
    :param bounds: the bounds ``D``.
    :param seconds: the time limit [s].
    :param starts: the starts (:func:`measure`'s).
    :param progress: show a progress bar over the rows (tqdm, as SB3's), on stderr.
    :param scenario: ``"paper"`` or ``"clutter"``.
    :param first_seed: the seed of the first clutter layout (:func:`measure`'s).
    """
    from tqdm.auto import tqdm

    grid = [
        (dt, model, bound, supervised)
        for dt in dts
        for model in models
        for bound in ((0.0,) if model == "none" else bounds)  # no disturbance: no bound to vary
        for supervised in (True, False)
    ]
    with tqdm(grid, unit="row", disable=not progress, desc="liveness") as bar:
        return [
            measure(
                dt,
                model,
                bound,
                supervised=supervised,
                seconds=seconds,
                starts=starts,
                scenario=scenario,
                first_seed=first_seed,
            )
            for dt, model, bound, supervised in bar
        ]


def markdown(rows: Sequence[LivenessRow]) -> str:
    """The rows as a markdown table."""
    lines = [
        "| scenario | dt [s] | disturbance | D | shield | reached | latest [s] | final y1 max [m] "
        "| final y1 mean [m] | violating |",
        "|---|---:|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r.scenario} | {r.dt:g} | {r.model} | {r.bound:g} | "
            f"{'supervised' if r.supervised else 'alone'} | "
            f"{r.reached}/{r.runs} | {r.latest:.1f} | {r.final_max:.3f} | {r.final_mean:.3f} "
            f"| {r.violating} |"
        )
    return "\n".join(lines)


def layout_markdown(rows: Sequence[LivenessRow]) -> str:
    """The supervised rows layout by layout (clutter rows only), as a markdown table: which
    layouts the short runs, the far final distances and the violations come from."""
    lines = [
        "| layout seed | dt [s] | disturbance | D | reached | final y1 max [m] | violating |",
        "|---:|---:|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        if not r.supervised:
            continue
        for t in r.layouts:
            lines.append(
                f"| {t.seed} | {r.dt:g} | {r.model} | {r.bound:g} | {t.reached}/{t.runs} | "
                f"{t.final_max:.3f} | {t.violating} |"
            )
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m benchmarks.liveness``."""
    from agents.cli import command_parser, finite_float, non_negative_int, positive_float, positive_int

    parser = command_parser("benchmarks.liveness", __doc__)
    parser.add_argument(
        "--scenario",
        choices=SCENARIOS,
        default="paper",
        help="the paper scenario's band, or the bands of every obstacle of --layouts clutter layouts",
    )
    parser.add_argument(
        "--layouts",
        type=positive_int,
        default=3,
        metavar="K",
        help="clutter layouts (with --scenario clutter), seeded S to S+K-1 (S: --first-layout)",
    )
    parser.add_argument(
        "--first-layout",
        type=non_negative_int,
        default=0,
        metavar="S",
        help="the seed of the first clutter layout (with --scenario clutter)",
    )
    parser.add_argument(
        "--by-layout",
        action="store_true",
        help="also print the supervised rows layout by layout (with --scenario clutter)",
    )
    # Positivity of --dt and --bound is checked in main (finite_float rejects nan and inf).
    parser.add_argument(
        "--dt",
        type=finite_float,
        nargs="+",
        default=[0.2, 0.05],
        metavar="DT",
        help="control periods [s], positive",
    )
    parser.add_argument(
        "--bound",
        type=finite_float,
        nargs="+",
        default=[0.25, 0.5],
        metavar="D",
        help="disturbance bounds D, positive: |d_v| <= D m/s, |d_ω| <= D rad/s",
    )
    parser.add_argument(
        "--models",
        nargs="+",
        choices=["none", "uniform", "bias"],
        default=["none", "uniform", "bias"],
        metavar="MODEL",
        help=(
            "disturbance models: none (one row per period, whatever --bound), uniform (a fresh "
            "draw every step), bias (constant, of full magnitude)"
        ),
    )
    parser.add_argument(
        "--seconds", type=positive_float, default=60.0, metavar="T", help="time limit of a run [s]"
    )
    parser.add_argument("--out", type=Path, default=None, metavar="FILE", help="write the rows as JSON here")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> list[LivenessRow]:
    start = time.perf_counter()
    parser = build_parser()
    args = parser.parse_args(argv)
    for name in ("dt", "bound"):
        for value in getattr(args, name):
            if not (math.isfinite(value) and value > 0.0):
                parser.error(f"--{name} must be positive and finite, got {value}")
    from agents.output import strict_json, write_text_atomically
    from benchmarks.reports import output_file

    # --out checked and locked first: a bad or busy one fails now, before the runs.
    with output_file(parser, args.out):
        clutter = args.scenario == "clutter"
        starts = clutter_band(layouts=args.layouts, seed=args.first_layout) if clutter else None
        rows = measure_rows(
            args.dt,
            args.models,
            args.bound,
            seconds=args.seconds,
            starts=starts,
            progress=not args.no_progress,
            scenario=args.scenario,
            first_seed=args.first_layout,
        )
        print(markdown(rows))
        if args.by_layout and clutter:
            print()
            print(layout_markdown(rows))
        if args.out is not None:
            write_text_atomically(args.out, strict_json([asdict(r) for r in rows]))
    if args.out is not None:
        print(f"wrote {args.out}")
    print(f"(wall time {time.perf_counter() - start:.0f} s)")
    return rows


if __name__ == "__main__":
    from agents.output import exit_on_interrupt

    exit_on_interrupt(main)
