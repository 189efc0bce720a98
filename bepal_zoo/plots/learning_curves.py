"""Learning curves of zoo runs: evaluation (or training) metric against env-steps, each seed and their mean
(``--band std``: the mean and a standard-deviation band, as the paper draws them; ``iqm``: rliable's).

    python -m bepal_zoo.plots.learning_curves -f logs --algos bepal tarmac --env pp -o pp.png   # the env's score
    python -m bepal_zoo.plots.learning_curves --algos bepal tarmac --env rware \
        --mark 1500000 "teacher removed" --band std -o rware.png      # the paper's Figure 3
    python -m bepal_zoo.plots.learning_curves --algos bepal tarmac --env grf-3v1 --level 0.014 untrained
    python -m bepal_zoo.plots.learning_curves --algos tarmac-paper bepal-paper --env pp --source train \
        --key train/talk_rate --smooth 100 -o talk_rate.png

Reads ``--key`` (default: the env's score, as ``plots.curves``) from ``evaluations.npz`` of every
``<log_folder>/<algo>/<env>_<N>/`` run (``--source train`` reads
``progress.csv`` and its ``rollout/ep_<key>_mean`` column instead, or the column ``key`` itself when it names
one, such as ``train/talk_rate``; ``--smooth N`` draws the running mean of N rows).
"""

from __future__ import annotations

import argparse
import warnings

from bepal_envs import get_spec
from bepal_zoo.cli_args import add_env_packages_argument, env_id_type, parse_command_line, run_command
from bepal_zoo.runs import run_folders
from bepal_zoo.cli import command_name
from bepal_zoo.plots.logged_curves import read_curve, running_mean
from bepal_zoo.plots.panels import BANDS, plot_panels


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "-f", "--log-folder", nargs="+", default=["logs"], help="run roots; each algo is read from the first that has it"
    )
    parser.add_argument("--algos", nargs="+", required=True)
    parser.add_argument("--env", required=True, type=env_id_type, metavar="ENV")
    parser.add_argument(
        "--key",
        default=None,
        help="the env's score (default: steps_to_capture, success, deliveries_per_agent), r (team return), l, "
        "another env metric, or (--source train) a progress.csv column such as train/talk_rate",
    )
    parser.add_argument("--source", choices=["eval", "train"], default="eval")
    parser.add_argument("--smooth", type=int, default=1, metavar="N", help="draw the running mean of N rows (default 1: none)")
    parser.add_argument("-o", "--output", default="learning_curve.png")
    parser.add_argument("--mark", nargs=2, action="append", metavar=("STEPS", "LABEL"), default=[], help="a vertical line")
    parser.add_argument("--level", nargs=2, action="append", metavar=("VALUE", "LABEL"), default=[], help="a horizontal line")
    parser.add_argument(
        "--band",
        choices=BANDS,
        default="seeds",
        help="seeds: every seed thin and their mean; std: the mean, shaded one standard deviation over seeds (the "
        "paper's figures); iqm: the interquartile mean with its 95 %% bootstrap band",
    )
    add_env_packages_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> None:
    plot_runs(parse_command_line(build_parser, argv))


def plot_runs(args: argparse.Namespace) -> None:
    """The figure of ``main``'s arguments: each algo's runs on one env, summarised by ``args.band``."""
    key = args.key or get_spec(args.env).game.score[0]
    curves = {}
    roots = [args.log_folder] if isinstance(args.log_folder, str) else args.log_folder
    for algo in args.algos:
        folders = next((found for root in roots if (found := run_folders(root, algo, args.env))), [])
        if folders:
            curves[algo] = [running_mean(*read_curve(folder, key, args.source), args.smooth) for folder in folders]
    missing = [algo for algo in args.algos if algo not in curves]
    if not curves:
        raise FileNotFoundError(f"No runs of {', '.join(missing)} on {args.env} under {' or '.join(roots)}")
    if missing:  # a campaign part-way through: the figure of the algorithms trained so far
        warnings.warn(f"No runs of {', '.join(missing)} on {args.env} under {' or '.join(roots)}: left out", stacklevel=2)
    marks = [(float(steps), label) for steps, label in args.mark]
    levels = [(float(value), label) for value, label in args.level]
    plot_panels({args.env: curves}, {args.env: key}, [args.output], args.band, marks=marks, levels=levels)
    print(f"Saved {args.output}")


if __name__ == "__main__":
    run_command(main)
