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

from bepal_envs import get_spec
from bepal_zoo.plots import ALGO_LABELS
from bepal_zoo.plots.logged_curves import Curve, eval_runs
from bepal_zoo.plots.panels import plot_panels
from bepal_zoo.cli import command_name
from bepal_zoo.cli_args import run_command


def env_key(env_id: str, key: str | None = None) -> tuple[str, bool | None]:
    """The metric plotted for ``env_id`` and whether higher is better (None: unknown for a custom ``key``)."""
    metric, higher_is_better = get_spec(env_id).game.score
    if key is None or key == metric:
        return metric, higher_is_better
    return key, True if key == "r" else None


def axis_label(key: str, higher_is_better: bool | None) -> str:
    """The y-axis label of a metric: its name and which way is better, where known."""
    return key + {True: " (higher is better)", False: " (lower is better)", None: ""}[higher_is_better]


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
    curves: dict[str, dict[str, list[Curve]]] = {}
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
    stem = os.path.splitext(args.output)[0]
    paths = [f"{stem}.png", f"{stem}.pdf"]
    ylabels = {env_id: axis_label(*key) for env_id, key in keys.items()}
    plot_panels(curves, ylabels, paths, "std", names=ALGO_LABELS, order=args.algos)
    print(f"Saved {' and '.join(paths)}")
    return paths


if __name__ == "__main__":
    run_command(main)
