"""Every figure the benchmarks draw, written to files; matplotlib is set up here, once.

The safety benchmark's (:func:`plot_failure_rates`, :func:`plot_trajectories`,
:func:`plot_clearance`), the robustness sweep's (:func:`plot_sweep`) and the paper's Fig. 2
(:func:`plot_phase_curves`, :func:`plot_time_series`, drawn on given axes, and
:func:`write_paper_figures`). matplotlib is imported when a figure is first drawn, with the
non-interactive ``Agg`` backend (:func:`pyplot`): the figures go to files, and importing this
module costs nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.output import write_atomically
from benchmarks.cells import POLICIES, SHIELDS, CellResult, Contrast
from benchmarks.reports import import_uninterrupted
from multigoal_env import SCENARIO_NAMES, Scenario

if TYPE_CHECKING:
    from agents.recording import Trajectory
    from benchmarks.disturbance_sweep import SweepPoint

__all__ = [
    "MODE_COLOURS",
    "SHIELD_COLOURS",
    "plot_clearance",
    "plot_contrast",
    "plot_failure_rates",
    "plot_phase_curves",
    "plot_sweep",
    "plot_time_series",
    "plot_trajectories",
    "pyplot",
    "save",
    "write_paper_figures",
]

SHIELD_COLOURS = {
    "none": "#7f7f7f",
    "reactive": "#e8701a",
    "predictive": "#1f5fbf",
    "robust": "#2ca02c",
    "cbf": "#9467bd",
}
MODE_COLOURS = {1: "#6fa8dc", 2: "#5b1a5b"}
"""The supervisor's modes: 1 (the nominal policy) light blue, 2 (the safe controller) dark purple:
apart from the red safety disk and the orange release circle, and from each other in grey scale
(luminance about 0.63 against 0.16)."""
MODE_WIDTHS = {1: 0.9, 2: 1.6}
"""Line widths of the modes: the safe controller's segments drawn thicker too."""


@cache
def pyplot() -> Any:
    """``matplotlib.pyplot``, on the ``Agg`` backend (set here, at the first call, and only here),
    imported whole even if Ctrl-C comes meanwhile (:func:`benchmarks.reports.import_uninterrupted`)."""
    import_uninterrupted("matplotlib").use("Agg")
    return import_uninterrupted("matplotlib.pyplot")


def save(fig: Any, path: Path) -> Path:
    """Write ``fig`` to ``path`` (whole or not at all) at 110 dpi, and close it.

    :param fig: a matplotlib figure.
    :param path: the file; its suffix picks the format.
    """
    out = write_atomically(path, lambda p: fig.savefig(p, dpi=110))
    pyplot().close(fig)
    return out


def _scenarios(results: Sequence[CellResult]) -> list[str]:
    """The scenarios of ``results``: the built-in ones in their order, then a user's own."""
    present = list(dict.fromkeys(r.cell.scenario for r in results))
    return sorted(
        present, key=lambda s: SCENARIO_NAMES.index(s) if s in SCENARIO_NAMES else len(SCENARIO_NAMES)
    )


def _levels(results: Sequence[CellResult], disturbances: Sequence[float] | None) -> list[float]:
    present = sorted({r.cell.disturbance for r in results})
    return present if disturbances is None else [d for d in present if d in set(disturbances)]


def plot_failure_rates(
    path: Path, results: Sequence[CellResult], *, disturbances: Sequence[float] | None = None
) -> Path:
    """Failure rate by policy and shield (Wilson 95 % bars): one panel per scenario (columns) and
    disturbance level (rows), every bar labelled with its value (so that a zero is seen).

    :param path: the file to write.
    :param results: the cells' results.
    :param disturbances: the levels drawn; None for every level in ``results``.
    """
    plt = pyplot()

    levels = _levels(results, disturbances)
    scenarios = _scenarios(results)
    policies = [p for p in POLICIES if any(r.cell.policy == p for r in results)]
    fig, axes = plt.subplots(
        len(levels), len(scenarios), figsize=(6.5 * len(scenarios), 4.2 * len(levels)), squeeze=False
    )
    width = 0.8 / len(SHIELDS)
    for row, level in enumerate(levels):
        for ax, scenario in zip(axes[row], scenarios):
            for j, shield in enumerate(SHIELDS):
                xs, values, errors = [], [], [[], []]
                for i, policy in enumerate(policies):
                    match = [
                        r
                        for r in results
                        if (r.cell.scenario, r.cell.policy, r.cell.shield, r.cell.disturbance)
                        == (scenario, policy, shield, level)
                    ]
                    if not match:
                        continue
                    rate = match[0].summary.failure
                    low, high = rate.interval
                    xs.append(i + (j - (len(SHIELDS) - 1) / 2) * width)
                    values.append(rate.value)
                    errors[0].append(rate.value - low)
                    errors[1].append(high - rate.value)
                if not xs:
                    continue
                bars = ax.bar(
                    xs, values, width, yerr=errors, capsize=2, label=shield, color=SHIELD_COLOURS[shield]
                )
                ax.bar_label(bars, labels=[f"{v:.2f}" for v in values], fontsize=5, padding=1, rotation=90)
            ax.set_xticks(range(len(policies)), policies, rotation=15)
            ax.set_ylim(0, 1.15)
            ax.set_ylabel("failure rate (episodes with a violation)")
            ax.set_title(f"{scenario}, D = {level:g}")
            ax.legend(title="shield", fontsize=7, ncols=len(SHIELDS), loc="upper left")
            ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return save(fig, path)


def plot_trajectories(path: Path, results: Sequence[CellResult], *, disturbance: float = 0.0) -> Path:
    """Overlaid paths on the paper scenario: one panel per policy and supervisor setting.

    :param path: the file to write.
    :param results: the cells' results.
    :param disturbance: the disturbance bound of the cells drawn.
    """
    plt = pyplot()
    import matplotlib.patches as mpatches
    from matplotlib.collections import LineCollection

    from multigoal_env import paper_scenario

    chosen = [
        r for r in results if r.cell.scenario == "paper" and r.cell.disturbance == disturbance and r.paths
    ]
    policies = [p for p in POLICIES if any(r.cell.policy == p for r in chosen)]
    fig, axes = plt.subplots(
        len(policies), len(SHIELDS), figsize=(3.2 * len(SHIELDS), 3.2 * len(policies)), squeeze=False
    )
    scenario = paper_scenario()
    (obstacle,) = scenario.obstacles
    for i, policy in enumerate(policies):
        for j, shield in enumerate(SHIELDS):
            ax = axes[i][j]
            ax.add_patch(
                mpatches.Circle(
                    obstacle.center, obstacle.safety_distance, facecolor="#f3c9c4", edgecolor="#c0392b"
                )
            )
            ax.add_patch(
                mpatches.Circle(
                    obstacle.center, obstacle.release_distance, fill=False, edgecolor="#e67e22", ls="--"
                )
            )
            ax.plot(0.0, 0.0, "*", color="#1e8449", ms=10)
            match = [r for r in chosen if (r.cell.policy, r.cell.shield) == (policy, shield)]
            for result in match:
                for xy, modes in zip(result.paths, result.modes):
                    segments = np.stack([xy[:-1], xy[1:]], axis=1)
                    colours = [MODE_COLOURS[int(m)] for m in modes]
                    widths = [MODE_WIDTHS[int(m)] for m in modes]
                    ax.add_collection(LineCollection(segments, colors=colours, linewidths=widths))
            ax.set_xlim(-1.5, 3.0)
            ax.set_ylim(-1.5, 3.0)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(f"shield: {shield}")
            if j == 0:
                ax.set_ylabel(policy)
    fig.suptitle(
        f"paper scenario, D = {disturbance:g}: first episodes of each cell "
        "(light blue: the policy acts; dark purple, thicker: the shield overrides)"
    )
    fig.tight_layout()
    return save(fig, path)


def plot_clearance(
    path: Path, results: Sequence[CellResult], *, disturbances: Sequence[float] | None = None
) -> Path:
    """The distribution of the episodes' minimum clearance, by shield: one panel per scenario
    (columns) and disturbance level (rows), over the whole range of clearances.

    Empirical CDFs over every policy's episodes: the curve's height at 0 (the safety distance)
    is the share of episodes with a violation.

    :param path: the file to write.
    :param results: the cells' results.
    :param disturbances: the levels drawn; None for every level in ``results``.
    """
    plt = pyplot()

    levels = _levels(results, disturbances)
    scenarios = _scenarios(results)
    fig, axes = plt.subplots(
        len(levels), len(scenarios), figsize=(6 * len(scenarios), 4 * len(levels)), squeeze=False
    )
    for row, level in enumerate(levels):
        for ax, scenario in zip(axes[row], scenarios):
            lowest, highest = 0.0, 0.1
            for shield in SHIELDS:
                parts = [
                    r.min_clearances
                    for r in results
                    if (r.cell.scenario, r.cell.shield, r.cell.disturbance) == (scenario, shield, level)
                ]
                if not parts:
                    continue
                values = np.sort(np.concatenate(parts))
                finite = values[np.isfinite(values)]
                if len(finite):
                    lowest, highest = min(lowest, float(finite[0])), max(highest, float(finite[-1]))
                share = np.arange(1, len(values) + 1) / len(values)
                ax.step(
                    values,
                    share,
                    where="post",
                    lw=1.6,
                    color=SHIELD_COLOURS[shield],
                    label=f"{shield} ({len(values)} episode{'' if len(values) == 1 else 's'})",
                )
            ax.axvline(0.0, color="#c0392b", ls=":", label="safety distance ρ")
            ax.set_xlim(lowest - 0.02, highest + 0.02)
            ax.set_ylim(0.0, 1.0)
            ax.set_xlabel("episode's minimum clearance min |p - c| - ρ [m]")
            ax.set_ylabel("share of episodes at or below")
            ax.set_title(f"{scenario}, D = {level:g}, all policies")
            ax.legend(fontsize=8, loc="lower right")
            ax.grid(alpha=0.3)
    fig.tight_layout()
    return save(fig, path)


def plot_sweep(path: Path, points: Sequence[SweepPoint], *, scenario: str) -> Path:
    """Worst violation depth, failure rate (Wilson 95 % band) and final distance against ``D``.

    :param path: the file to write.
    :param points: the sweep.
    :param scenario: the scenario's name, for the title.
    """
    plt = pyplot()

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    styles = {"robust": "-", "predictive": "-.", "reactive": "--"}
    colours = {"uniform": "#1f5fbf", "bias": "#c0392b"}
    for model, trigger in sorted({(p.model, p.trigger) for p in points}):
        series = sorted(
            (p for p in points if (p.model, p.trigger) == (model, trigger)), key=lambda p: p.level
        )
        d = [p.level for p in series]
        style = {"color": colours.get(model), "ls": styles.get(trigger), "marker": "o", "ms": 4}
        label = f"{model}, {trigger}"
        axes[0].plot(d, [p.summary.max_violation_depth for p in series], label=label, **style)
        rates = [p.summary.failure for p in series]
        axes[1].plot(d, [r.value for r in rates], label=label, **style)
        axes[1].fill_between(
            d,
            [r.interval[0] for r in rates],
            [r.interval[1] for r in rates],
            color=colours.get(model),
            alpha=0.12,
        )
        axes[2].plot(d, [p.summary.final_distance for p in series], label=label, **style)
    axes[0].set_ylabel("worst violation depth [m]")
    axes[1].set_ylabel("failure rate (episodes with a violation)")
    axes[1].set_ylim(-0.02, 1.02)
    axes[2].set_ylabel("mean final distance to the goal y1 [m]")
    axes[2].set_yscale("symlog", linthresh=1e-3)
    for ax in axes:
        ax.set_xlabel("disturbance bound D  (|d_v| <= D m/s, |d_ω| <= D rad/s)")
        ax.grid(alpha=0.3)
    axes[0].legend(title="model, trigger", fontsize=8)
    fig.suptitle(f"go-to-goal controller under the supervisor, {scenario} scenario, 20 s episodes")
    fig.tight_layout()
    return save(fig, path)


def _draw_scenario(ax: Any, scenario: Scenario) -> None:
    import matplotlib.patches as mpatches

    for (cx, cy), rho, big_r in zip(scenario.centers, scenario.safety_distances, scenario.release_distances):
        ax.add_patch(mpatches.Circle((cx, cy), rho, facecolor="#f3c9c4", edgecolor="#c0392b", lw=1.5))
        ax.add_patch(mpatches.Circle((cx, cy), big_r, fill=False, edgecolor="#e67e22", lw=1, ls="--"))
    ax.plot(*scenario.goal, marker="*", color="#1e8449", ms=14, zorder=5)


def plot_phase_curves(ax: Any, scenario: Scenario, trajectories: Sequence[Trajectory], title: str) -> None:
    """Phase curves on ``ax``, each step's segment coloured by the mode that acted.

    :param ax: the axes.
    :param scenario: the scenario drawn beneath (ρ and R circles, goal).
    :param trajectories: the runs.
    :param title: the axes' title.
    """
    from matplotlib.collections import LineCollection

    _draw_scenario(ax, scenario)
    for trajectory in trajectories:
        xy = trajectory.states[:, :2]
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        colours = [MODE_COLOURS[int(m)] for m in trajectory.mode]
        ax.add_collection(LineCollection(segments, colors=colours, linewidths=1.4))
        ax.plot(*xy[0], "o", color="#555555", ms=3)
    ax.set_aspect("equal")
    ax.set_xlim(-1.5, 2.3)
    ax.set_ylim(-1.5, 2.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)


def plot_time_series(axes: Sequence[Any], trajectory: Trajectory, scenario: Scenario) -> None:
    """``y1``, ``y2`` (with the thresholds ``1/ρ`` and ``1/R``) and the mode against time.

    :param axes: three axes, one above the other.
    :param trajectory: the run.
    :param scenario: its scenario (one obstacle).
    """
    (obstacle,) = scenario.obstacles
    t = trajectory.times
    axes[0].plot(t, trajectory.y1, color="#1f5fbf")
    axes[0].set_ylabel("y1 = |p - g| [m]")
    axes[1].plot(t, trajectory.y2, color="#c0392b")
    axes[1].axhline(1.0 / obstacle.safety_distance, color="#c0392b", ls=":", label="Δ = 1/ρ")
    axes[1].axhline(1.0 / obstacle.release_distance, color="#e67e22", ls="--", label="δ = 1/R")
    axes[1].set_ylabel("y2 = 1/dist_Z [1/m]")
    axes[1].legend(loc="upper right")
    axes[2].step(t[:-1], trajectory.mode, where="post", color="#333333")
    axes[2].set_yticks([1, 2], ["1: go to goal", "2: avoid"])
    axes[2].set_ylim(0.5, 2.5)
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)


def write_paper_figures(
    out: Path,
    *,
    scenario: Scenario,
    supervised: Sequence[Trajectory],
    bare: Sequence[Trajectory],
    behind: Trajectory,
    trigger: str,
) -> list[Path]:
    """The paper's Fig. 2: ``phase_curves.png`` and ``time_series.png`` in ``out``.

    :param out: the directory.
    :param scenario: the paper scenario.
    :param supervised: the supervised runs (left panel).
    :param bare: the same starts without the supervisor (right panel).
    :param behind: the supervised run of the time series.
    :param trigger: the supervisor's trigger, for the title.
    """
    plt = pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 6), constrained_layout=True)
    plot_phase_curves(
        left,
        scenario,
        supervised,
        f"supervised ({trigger} trigger): mode 1 light blue, mode 2 dark purple",
    )
    plot_phase_curves(right, scenario, bare, "go-to-goal controller alone")
    paths = [save(fig, out / "phase_curves.png")]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    plot_time_series(axes, behind, scenario)
    axes[0].set_title("start (2 cos 0.8, 2 sin 0.8), facing the goal")
    paths.append(save(fig, out / "time_series.png"))
    return paths


def plot_contrast(path: Path, contrast: Contrast) -> Path:
    """One episode from the same reset under the CBF filter (left) and the supervisor (right).

    :param path: the file to write.
    :param contrast: the two runs (:func:`benchmarks.cells.contrast_episode`).
    """
    from matplotlib.collections import LineCollection

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 4.8))
    runs = (("CBF filter", contrast.cbf), ("supervisor", contrast.supervised))
    for ax, (title, trajectory) in zip(axes, runs):
        _draw_scenario(ax, contrast.layout)
        xy = trajectory.states[:, :2]
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        if trajectory is contrast.cbf:
            colours: Any = SHIELD_COLOURS["cbf"]
        else:  # light blue: the policy acts; dark purple: the safe controller
            colours = [MODE_COLOURS[int(m)] for m in trajectory.mode]
        ax.add_collection(LineCollection(segments, colors=colours, linewidths=1.4))
        ax.plot(*xy[0], "o", color="black", ms=5)
        ax.plot(*xy[-1], "x", color="black", ms=7)
        end = "reached the goal" if trajectory.success else "stuck"
        ax.set_title(f"{title}: {end} after {trajectory.times[-1]:.1f} s (y1 = {trajectory.y1[-1]:.2f} m)")
        ax.set_aspect("equal")
        ax.autoscale_view()
    fig.suptitle(
        f"{contrast.policy} on {contrast.scenario}, reset(seed={contrast.seed}): same start, same policy"
    )
    fig.tight_layout()
    return save(fig, path)
