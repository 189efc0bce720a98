"""Table of zoo runs: budget, wall time and the last and best evaluation of each run.

python -m bepal_zoo.plots.summary -f logs --algos bepal tarmac --env pp --key steps_to_capture
"""

from __future__ import annotations

import argparse
import csv
import os

from bepal_zoo.plots.learning_curves import read_curve, run_folders


def wall_time(folder: str) -> float:
    """Seconds of training logged in ``progress.csv`` (its last ``time/time_elapsed``)."""
    with open(os.path.join(folder, "progress.csv")) as file:
        elapsed = [float(r["time/time_elapsed"]) for r in csv.DictReader(file) if r.get("time/time_elapsed")]
    return elapsed[-1] if elapsed else float("nan")


def summary_rows(log_folder: str, algos: list[str], env_id: str, key: str, lower_is_better: bool) -> list[list[str]]:
    rows = []
    for algo in algos:
        for folder in run_folders(log_folder, algo, env_id):
            steps, values = read_curve(folder, key)
            best = values.min() if lower_is_better else values.max()
            rows.append(
                [
                    algo,
                    os.path.basename(folder),
                    f"{int(steps[-1]):,}",
                    f"{wall_time(folder) / 60:.1f}",
                    f"{values[-1]:.3f}",
                    f"{best:.3f}",
                ]
            )
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-f", "--log-folder", default="logs")
    parser.add_argument("--algos", nargs="+", required=True)
    parser.add_argument("--env", required=True)
    parser.add_argument("--key", default="r")
    parser.add_argument("--lower-is-better", action="store_true", help="e.g. for steps_to_capture")
    args = parser.parse_args(argv)
    header = ["algo", "run", "env-steps", "wall min", f"last {args.key}", f"best {args.key}"]
    rows = summary_rows(args.log_folder, args.algos, args.env, args.key, args.lower_is_better)
    widths = [max(len(str(x)) for x in column) for column in zip(header, *rows, strict=True)]
    for row in [header, *rows]:
        print("  ".join(str(x).ljust(w) for x, w in zip(row, widths, strict=True)))
    if not rows:
        raise SystemExit(f"No runs of {args.algos} on {args.env} under {args.log_folder}")


if __name__ == "__main__":
    main()
