"""Table of zoo runs: budget, wall time and the last and best evaluation of each run.

python -m bepal_zoo.plots.summary -f logs --algos bepal tarmac --env pp      # the env's score: steps_to_capture
"""

from __future__ import annotations

import argparse
import csv
import os

import numpy as np
import yaml

from bepal_envs import get_spec
from bepal_zoo.plots.logged_curves import read_curve
from bepal_zoo.cli_args import add_env_packages_argument, env_id_type, exit_with_error, parse_command_line, run_command
from bepal_zoo.runs import run_folders
from bepal_zoo.cli import command_name


def wall_time(folder: str) -> float:
    """Seconds of training logged in ``progress.csv`` (its last ``time/time_elapsed``)."""
    with open(os.path.join(folder, "progress.csv")) as file:
        elapsed = [float(r["time/time_elapsed"]) for r in csv.DictReader(file) if r.get("time/time_elapsed")]
    return elapsed[-1] if elapsed else float("nan")


def run_seed(folder: str, env_id: str) -> str:
    """The ``--seed`` of a run, from its saved arguments."""
    path = os.path.join(folder, env_id, "args.yml")
    if not os.path.isfile(path):
        return "?"
    with open(path) as file:
        return str(yaml.safe_load(file).get("seed"))


def summary_rows(log_folder: str, algos: list[str], env_id: str, key: str, lower_is_better: bool) -> list[list[str]]:
    """One row per run (last, mean of the last 3 and best evaluation) and a mean row per algo."""
    rows = []
    for algo in algos:
        lasts = []
        for folder in run_folders(log_folder, algo, env_id):
            steps, values = read_curve(folder, key)
            best = values.min() if lower_is_better else values.max()
            lasts.append(values[-1])
            rows.append(
                [
                    algo,
                    os.path.basename(folder),
                    run_seed(folder, env_id),
                    f"{int(steps[-1]):,}",
                    f"{wall_time(folder) / 60:.1f}",
                    f"{values[-1]:.3f}",
                    f"{np.mean(values[-3:]):.3f}",
                    f"{best:.3f}",
                ]
            )
        if len(lasts) > 1:
            rows.append([algo, "mean", "", "", "", f"{np.mean(lasts):.3f}", "", ""])
    return rows


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("-f", "--log-folder", default="logs")
    parser.add_argument("--algos", nargs="+", required=True)
    parser.add_argument("--env", required=True, type=env_id_type, metavar="ENV")
    parser.add_argument("--key", default=None, help="an env metric or r (default: the env's score metric)")
    parser.add_argument("--lower-is-better", action="store_true", help="default: from the env's score")
    add_env_packages_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> None:
    args = parse_command_line(build_parser, argv)
    metric, higher_is_better = get_spec(args.env).game.score
    key = args.key or metric
    lower_is_better = args.lower_is_better or (key == metric and not higher_is_better)
    header = ["algo", "run", "seed", "env-steps", "wall min", f"last {key}", "last 3 evals", f"best {key}"]
    rows = summary_rows(args.log_folder, args.algos, args.env, key, lower_is_better)
    widths = [max(len(str(x)) for x in column) for column in zip(header, *rows, strict=True)]
    for row in [header, *rows]:
        print("  ".join(str(x).ljust(w) for x, w in zip(row, widths, strict=True)))
    if not rows:
        exit_with_error(f"No runs of {', '.join(args.algos)} on {args.env} under {args.log_folder}")


if __name__ == "__main__":
    run_command(main)
