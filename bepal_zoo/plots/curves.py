"""Learning curves of several algorithms on several envs, one panel per env (the paper's Figures 2 and 3).

    python -m bepal_zoo.plots.curves -f logs --algos bepal tarmac --envs pp tj-easy -o curves.png
    python -m bepal_zoo.plots.curves -f logs --algos bepal tarmac --envs rware --key deliveries -o rware.png

Reads ``evaluations.npz`` of every ``<log_folder>/<algo>/<env>_<N>/`` run and draws, per algorithm, the mean
over seeds with a shaded band of one standard deviation (over seeds, ``ddof=0``). Seeds evaluated at different
steps are aligned by linear interpolation onto the union of their evaluation steps, kept to the range that
every seed covers (nothing is extrapolated; runs with the same ``--eval-freq`` and ``n_envs`` are used as
they are). The default key of each env is its score metric (``steps_to_capture``, ``success``,
``deliveries_per_agent``). Writes the figure as PNG and PDF with the stem of ``-o``.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.plots import ALGO_LABELS
from bepal_zoo.plots.learning_curves import align, eval_runs, read_curve
from bepal_zoo.cli import command_name
from bepal_zoo.common.extras import pyplot
from bepal_zoo.cli_args import run_command
from bepal_zoo.analysis.statistics import iqm_curve

if TYPE_CHECKING:
    from bepal_zoo.analysis.scoring import Cell


def env_key(env_id: str, key: str | None = None) -> tuple[str, bool | None]:
    """The metric plotted for ``env_id`` and whether higher is better (None: unknown for a custom ``key``)."""
    metric, higher_is_better = get_spec(env_id).game.score
    if key is None or key == metric:
        return metric, higher_is_better
    return key, True if key == "r" else None


def steps_label(steps: float) -> str:
    """Tick label of an env-step count: 0, 500k, 1.5M."""
    if abs(steps) >= 1e6:
        return f"{steps / 1e6:g}M"
    return f"{steps / 1e3:g}k" if steps else "0"


def plot_panels(
    curves: dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]],
    keys: dict[str, tuple[str, bool | None]],
    output: str,
    algos: list[str] | None = None,
) -> list[str]:
    """Draw one panel per env of ``curves[env][algo]`` (the seeds' curves); returns the PNG and PDF paths.

    :param algos: the order of the colours (default: as the algorithms first appear), the same in every panel
    """
    plt = pyplot()

    algos = algos or list(dict.fromkeys(algo for runs in curves.values() for algo in runs))
    colors = dict(zip(algos, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 4, strict=False))
    ncols = min(len(curves), 4)
    nrows = -(-len(curves) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.8 * ncols, 3.6 * nrows), squeeze=False)
    for ax, (env_id, runs) in zip(axes.flat, curves.items(), strict=False):
        key, higher_is_better = keys[env_id]
        for algo, seeds in runs.items():
            steps, values = align(seeds)
            mean, std = values.mean(0), values.std(0)
            label = f"{ALGO_LABELS.get(algo, algo)} ({len(seeds)} seed{'s' if len(seeds) > 1 else ''})"
            ax.plot(steps, mean, color=colors[algo], linewidth=1.8, label=label, marker="o" if len(steps) == 1 else None)
            ax.fill_between(steps, mean - std, mean + std, color=colors[algo], alpha=0.2, linewidth=0)
        direction = {True: " (higher is better)", False: " (lower is better)", None: ""}[higher_is_better]
        ax.set_title(env_id)
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: steps_label(x)))
        ax.set_ylabel(key + direction)
        ax.grid(alpha=0.3)
        if runs:
            ax.legend(fontsize="small")
        else:
            ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes, color="gray")
    for ax in list(axes.flat)[len(curves) :]:
        ax.set_visible(False)
    fig.tight_layout()
    stem = os.path.splitext(output)[0]
    paths = [f"{stem}.png", f"{stem}.pdf"]
    for path in paths:
        fig.savefig(path, dpi=150)
    plt.close(fig)
    return paths


def main(argv: list[str] | None = None) -> list[str]:
    """Run ``python -m bepal_zoo.plots.curves`` with ``argv``; returns the written PNG and PDF paths."""
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("-f", "--log-folder", default="logs", help="root of the run folders")
    parser.add_argument("--algos", nargs="+", required=True, help="algorithm folders, e.g. bepal tarmac")
    parser.add_argument("--envs", nargs="+", required=True, help="env ids, one panel each")
    parser.add_argument("--key", default=None, help="r (team return), l, or an env metric (default: each env's score)")
    parser.add_argument("-o", "--output", default="curves.png", help="the figure; written as <stem>.png and <stem>.pdf")
    args = parser.parse_args(argv)
    keys: dict[str, tuple[str, bool | None]] = {}
    curves: dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]] = {}
    for env_id in args.envs:
        try:
            keys[env_id] = env_key(env_id, args.key)
        except ValueError as error:
            parser.error(str(error))
        curves[env_id] = {}
        for algo in args.algos:
            runs = eval_runs(args.log_folder, algo, env_id, keys[env_id][0])
            if runs:
                curves[env_id][algo] = runs
            else:
                print(f"No evaluated runs of {algo} on {env_id} under {args.log_folder}", file=sys.stderr)
    if not any(curves.values()):
        raise FileNotFoundError(
            f"No evaluated runs of {', '.join(args.algos)} on {', '.join(args.envs)} under {args.log_folder}"
        )
    paths = plot_panels(curves, keys, args.output, args.algos)
    print(f"Saved {' and '.join(paths)}")
    return paths


def plot_iqm_curves(cells: list[Cell], path: str, reps: int) -> None:
    """Figure 2 style: per env, each label's IQM over seeds of every evaluation, 95 % bootstrap band."""
    plt = pyplot()
    envs = list(dict.fromkeys(c.env for c in cells))
    figure, axes = plt.subplots(1, len(envs), figsize=(max(4.2 * len(envs), 6.0), 3.6), squeeze=False)
    for ax, env in zip(axes[0], envs, strict=True):
        metric = get_spec(env).game.score[0]
        for cell in (c for c in cells if c.env == env):
            curves = [read_curve(r.folder, metric) for r in cell.runs]
            try:
                steps, values = align(curves)
            except ValueError as error:
                raise ValueError(f"{cell.label} on {env} ({cell.runs[0].folder}, ...): {error}") from None
            point, low, high = iqm_curve(values, reps)
            name = ALGO_LABELS.get(cell.label, cell.label)
            ax.plot(steps, point, label=f"{name} ({len(curves)})")
            ax.fill_between(steps, low, high, alpha=0.2)
        ax.set_title(env)
        ax.set_xlabel("env-steps")
        ax.set_ylabel(metric.replace("_", " "))
        ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: steps_label(x)))
        ax.legend(fontsize=8)
    figure.suptitle("Training evaluations: IQM over seeds, 95 % bootstrap band", fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


if __name__ == "__main__":
    run_command(main)
