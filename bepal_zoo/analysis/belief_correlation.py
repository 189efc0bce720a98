"""Belief accuracy against performance, episode by episode (the paper's Table 2 and Figure 5).

python -m bepal_zoo.analysis.belief_correlation --algo bepal --env pp -f logs --n-episodes 200 -o scatter.png
python -m bepal_zoo.analysis.belief_correlation --algo bepal --env tj-hard -f logs --exp-id 2 --deterministic -o tj.png

Plays ``--n-episodes`` episodes on ``--n-envs`` games at once with the run's model and its vector belief
decoder (any env with a vector target: pp*, tj*, rware, grf-3v1). Per episode: the belief error, the
decoder's mean squared error against the true vector target averaged over the living agents and steps
(the training loss's reduction; targets built after the episode, as training builds them), and the env's
score metric (``steps_to_capture``, ``success``, ``deliveries_per_agent``). Prints their Pearson and Spearman
(average ranks for ties) correlations in the layout of Table 2 and draws the scatter plot to ``-o``, with
the per-episode values in a CSV next to it. As in the paper, a lower error with better play shows as a
positive correlation where lower scores are better (steps to capture) and a negative one elsewhere. The
episodes are the first to finish, as in training's evaluations.
"""

from __future__ import annotations

import argparse
import csv
import os
from typing import Any

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.analysis.decoding import load_run, play_and_decode
from bepal_zoo.cli_args import add_env_packages_argument, add_run_arguments, parse_command_line, positive_int, run_command
from bepal_zoo.cli import command_name
from bepal_zoo.common.extras import pyplot


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_run_arguments(parser)
    parser.add_argument("--n-episodes", type=int, default=200, help="episodes (points of the scatter plot)")
    parser.add_argument("--n-envs", type=positive_int, default=50, help="games played at once")
    parser.add_argument("-o", "--output", default="belief_correlation.png", help="scatter plot (PNG); the CSV gets its stem")
    add_env_packages_argument(parser)
    return parser


def pearson(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson correlation; NaN when either sample is constant."""
    dx, dy = np.asarray(x, dtype=np.float64) - np.mean(x), np.asarray(y, dtype=np.float64) - np.mean(y)
    scale = np.sqrt((dx**2).sum() * (dy**2).sum())
    return float((dx * dy).sum() / scale) if scale > 0 else float("nan")


def average_ranks(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n, tied values sharing the mean of their ranks."""
    x = np.asarray(x)
    order = np.argsort(x, kind="stable")
    _, first, counts = np.unique(x[order], return_index=True, return_counts=True)
    ranks = np.empty(len(x), dtype=np.float64)
    ranks[order] = np.repeat(first + (counts + 1) / 2.0, counts)
    return ranks


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman correlation: Pearson of the average ranks."""
    return pearson(average_ranks(x), average_ranks(y))


def format_table(env_id: str, pearson_r: float, spearman_r: float) -> str:
    """Table 2's rows as Markdown, one column for ``env_id``."""
    rows = [f"| | {env_id} |", "|---|---|", f"| Pearson Corr | {pearson_r:.2f} |", f"| Spearman Corr | {spearman_r:.2f} |"]
    return "\n".join(rows)


def scatter(errors: np.ndarray, scores: np.ndarray, metric: str, title: str, path: str) -> None:
    """Figure 5: one point per episode, belief error against the score metric."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(5.0, 4.0))
    ax.scatter(errors, scores, s=14, alpha=0.6)
    if np.ptp(errors) > 0:
        slope, intercept = np.polyfit(errors, scores, 1)
        line = np.linspace(errors.min(), errors.max(), 2)
        ax.plot(line, slope * line + intercept, color="crimson", lw=1.5, label="least squares")
        ax.legend(frameon=False)
    ax.set_xlabel("belief prediction error (vector MSE)")
    ax.set_ylabel(metric.replace("_", " "))
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def write_csv(errors: np.ndarray, scores: np.ndarray, metric: str, path: str) -> None:
    with open(path, "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["episode", "belief_error", metric])
        writer.writerows((i, f"{e:.8g}", f"{s:.8g}") for i, (e, s) in enumerate(zip(errors, scores, strict=True)))


def belief_correlation(argv: list[str] | None = None) -> dict[str, Any]:
    """Run ``python -m bepal_zoo.analysis.belief_correlation`` with ``argv``.

    :return: ``{"errors": (n,), "scores": (n,), "metric": name, "higher_is_better": bool, "pearson": r,
        "spearman": rho}``, per episode in the order the episodes finished
    """
    args = parse_command_line(build_parser, argv)
    if args.n_episodes < 2:
        raise ValueError(f"--n-episodes must be >= 2 (a correlation needs two points), got {args.n_episodes}")
    metric, higher_is_better = get_spec(args.env).game.score
    model, env = load_run(args, min(args.n_envs, args.n_episodes))
    try:
        episodes = play_and_decode(model, env, args.n_episodes, args.deterministic)
    finally:
        env.close()
    errors = np.array([episode.belief_error() for episode in episodes])
    scores = np.array([episode.metrics[metric] for episode in episodes], dtype=np.float64)
    pearson_r, spearman_r = pearson(errors, scores), spearman(errors, scores)
    better = "higher" if higher_is_better else "lower"
    print(f"{args.algo} on {args.env}, {len(episodes)} episodes: belief error (vector MSE) vs {metric} ({better} is better)")
    print(f"  belief error {errors.mean():.5f} ± {errors.std():.5f}   {metric} {scores.mean():.3f} ± {scores.std():.3f}")
    if np.ptp(errors) == 0 or np.ptp(scores) == 0:
        print(f"  a constant sample ({'belief error' if np.ptp(errors) == 0 else metric}): the correlations are undefined")
    print(format_table(args.env, pearson_r, spearman_r))
    title = f"{args.algo} on {args.env}: Pearson {pearson_r:.2f}, Spearman {spearman_r:.2f}"
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    scatter(errors, scores, metric, title, args.output)
    table = os.path.splitext(args.output)[0] + ".csv"
    write_csv(errors, scores, metric, table)
    print(f"Saved {args.output} and {table}")
    return {
        "errors": errors,
        "scores": scores,
        "metric": metric,
        "higher_is_better": higher_is_better,
        "pearson": pearson_r,
        "spearman": spearman_r,
    }


if __name__ == "__main__":
    run_command(belief_correlation)
