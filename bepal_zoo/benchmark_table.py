"""The scored zoo page, ``benchmark.md``: fresh evaluations of every finished run, statistics over seeds.

python -m bepal_zoo.benchmark_table -f ~/bepal-runs/pp-zoo -o benchmark.md --out-dir docs/results/pp-zoo
python -m bepal_zoo.benchmark_table -f docs/results/pp-zoo/runs --n-episodes 1024 --transfer-from pp-obstacles

Every finished run under ``-f`` (``<folder>/<label>/<env>_<N>/`` with the final ``<env>.zip``; the label is
the algo unless a campaign plan named it otherwise) is played afresh on ``--n-episodes`` episodes (default
1,024: one set of 256 read about a step above 2,048 for three models) of games seeded with ``--seed``
(default 1,000,000: training used the run's seed and seed + 10,000, so these games were never trained or
evaluated on), with sampled actions, as the paper reports, and with greedy ones. The same games serve every
run, so runs are compared on the same episodes. Results are kept in ``<run>/fresh_evaluations.json`` (keyed by
the hash of the policy's weights and the protocol, and trusted only where the model replays each game's first
episode as stored), so the page is rebuilt without replaying what has not changed.

A run's score is its mean of the env's metric over the episodes; over seeds the page gives the mean and
the interquartile mean (IQM) with 95 % stratified-bootstrap intervals (rliable; with 3 seeds the IQM
equals the mean, and an interval from 3 values covers less than its nominal 95 %: read it as such), and for
each Table 1 pair (BEPAL-Broadcast vs TarMAC, BEPAL-GraphComm vs MAGIC), for the same pair under a shared
label suffix (``bepal-paper`` vs ``tarmac-paper``) and for each ``--pairs FIRST:SECOND``, the first's advantage
and the probability that it improves on the second, P(X > Y) over seeds, each with its interval, and the exact
permutation test's p of the two means, on which the verdict rests (``--alpha``, ``--min-seeds``). Writes ``-o``
(Markdown), and into ``--out-dir``: ``scores.csv`` (a row per run), ``improvements.csv`` (a row per
comparison), ``table1.md`` / ``table1.csv`` (the paper's layout, its values beside ours; when a run holds a
Table 1 algorithm under its own name), ``curves.png`` (Figure 2 style: per env, the IQM over seeds of every
evaluation with a bootstrap band; runs of another protocol in ``curves_<protocol>.png``) and, with
``--transfer-from ENV``, ``table3.md`` / ``.csv`` (that env's models played on ``--transfer-to``), and, where
runs log a belief loss, ``table2.md`` / ``.csv`` (the paper's Table 2: belief loss against the score over
training, ``bepal_zoo.analysis.training_correlation``)."""

from __future__ import annotations

import argparse
import os
import sys

from bepal_envs import get_spec
from bepal_zoo.analysis.fresh_evaluation import EVAL_SEED
from bepal_zoo.analysis.page_tables import improvement_table, runs_table, table1, transfer_table, write_csv, write_table
from bepal_zoo.analysis.paper_values import PAPER_TABLE1
from bepal_zoo.analysis.scoring import SCORES_COLUMNS, Cell, improvement_records, improvements, score_cells
from bepal_zoo.analysis.statistics import require_rliable
from bepal_zoo.analysis.training_correlation import CSV_HEADER as TABLE2_HEADER, correlations, table2
from bepal_zoo.cli import command_name
from bepal_zoo.cli_args import add_env_packages_argument, command_status, label_pair, parse_command_line, run_command
from bepal_zoo.common.extras import pyplot
from bepal_zoo.common.run_folder import atomic_open, check_writable
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.plots import ALGO_LABELS
from bepal_zoo.plots.logged_curves import Curve, read_curve
from bepal_zoo.plots.panels import plot_panels
from bepal_zoo.runs import Run, find_runs
from bepal_zoo.ship import ship, write_zoo_readme, zoo_table


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("-f", "--folder", nargs="+", required=True, help="roots of run folders (<label>/<env>_<N>/)")
    parser.add_argument("--envs", nargs="+", default=None, help="only these env ids")
    parser.add_argument("--n-episodes", type=int, default=1024, help="episodes of each fresh evaluation (>= 1024 advised)")
    parser.add_argument("--seed", type=int, default=EVAL_SEED, help="seed of the evaluation games (never a training seed)")
    parser.add_argument("--reps", type=int, default=20_000, help="bootstrap replications")
    parser.add_argument("--transfer-from", default=None, help="env whose models are also played on --transfer-to (Table 3)")
    parser.add_argument("--transfer-to", nargs="+", default=["pp", "pp-obstacles", "pp-moving", "pp-large"])
    parser.add_argument("-o", "--output", default="benchmark.md", help="the Markdown page")
    parser.add_argument(
        "--out-dir", default=None, help="scores.csv, improvements.csv, table1/2/3.*, curves.png (default: next to -o)"
    )
    parser.add_argument("--num-threads", type=int, default=1, help="torch and BLAS threads")
    parser.add_argument("--ship", default=None, metavar="ZOO", help="copy each median seed into ZOO (bepal-trained-agents)")
    parser.add_argument(
        "--min-seeds",
        type=int,
        default=3,
        help="seeds an (algo, env) needs to be shipped, and each side of a comparison to get a verdict",
    )
    parser.add_argument(
        "--alpha",
        type=float,
        default=0.1,
        help="the permutation test's p at or below which a comparison's verdict names a side",
    )
    parser.add_argument(
        "--replay",
        action="store_true",
        help="play every evaluation afresh, ignoring the runs' fresh_evaluations.json (run folders from elsewhere: "
        "a cache is otherwise trusted where each game's first episode replays as stored)",
    )
    parser.add_argument(
        "--pairs",
        nargs="+",
        default=[],
        type=label_pair,
        metavar="FIRST:SECOND",
        help="more labels to compare (beside the Table 1 pairs), e.g. tarmac-paper-masked:tarmac-paper",
    )
    add_env_packages_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parse_command_line(build_parser, argv)
    return command_status(lambda: _write_page(args))


def _write_page(args: argparse.Namespace) -> int:
    for name, value in (("--n-episodes", args.n_episodes), ("--reps", args.reps), ("--min-seeds", args.min_seeds)):
        if value < 1:  # checked before the evaluations, which take minutes
            raise ValueError(f"{name} must be >= 1, got {value}")
    if not 0.0 < args.alpha < 1.0:
        raise ValueError(f"--alpha must be between 0 and 1, got {args.alpha}")
    for env in [*(args.envs or []), *([args.transfer_from] if args.transfer_from else []), *args.transfer_to]:
        get_spec(env)
    pyplot("bepal_zoo benchmark-table")  # and rliable, both before the evaluations
    require_rliable()
    set_num_threads(args.num_threads)
    runs = find_runs(args.folder, args.envs)
    if not runs:
        raise FileNotFoundError(f"No finished run (<label>/<env>_<N>/<env>.zip) under {', '.join(args.folder)}")
    out_dir = args.out_dir or os.path.dirname(os.path.abspath(args.output))
    for folder in {out_dir, os.path.dirname(os.path.abspath(args.output))}:
        check_writable(folder)
    if args.replay:
        for run in runs:
            cache = os.path.join(run.folder, "fresh_evaluations.json")
            if os.path.isfile(cache):
                os.remove(cache)
    page = build_page(runs, args, out_dir)
    with atomic_open(args.output, "w") as file:
        file.write(page)
    print(f"Wrote {args.output} and {out_dir}/")
    return 0


def build_page(runs: list[Run], args: argparse.Namespace, out_dir: str) -> str:
    def progress(message: str) -> None:
        print(message, file=sys.stderr)

    cells = score_cells(runs, args.n_episodes, args.reps, args.seed, progress)
    rows = improvements(cells, args.reps, args.pairs)
    t1_md, t1_rows = table1(cells, rows)
    # else every cell would read n/a, or there would be no column
    has_table1 = bool(t1_md) and any(c.label == c.algo and c.algo in PAPER_TABLE1 for c in cells)
    rel = os.path.relpath(out_dir, os.path.dirname(os.path.abspath(args.output)))
    if has_table1:
        columns = ["method", "env", "mean", "iqm", "iqm_ci_low", "iqm_ci_high", "seeds", "paper"]
        write_table(out_dir, "table1", t1_md, columns, t1_rows)
    write_csv(os.path.join(out_dir, "improvements.csv"), *improvement_records(rows, args.min_seeds, args.alpha))
    write_csv(
        os.path.join(out_dir, "scores.csv"),
        list(SCORES_COLUMNS),
        [
            [
                c.label,
                c.algo,
                c.env,
                r.seed,
                r.n_timesteps,
                c.scores["stochastic"][i],
                c.scores["greedy"][i],
                os.path.relpath(r.folder, out_dir),
            ]
            for c in cells
            for i, r in enumerate(c.runs)
        ],
    )
    # one figure per protocol (their budgets differ: 2M for the zoo, 5M+ for the paper's): curves.png for the
    # zoo's (or the only one), curves_<protocol>.png for another
    protocols = list(dict.fromkeys(c.protocol for c in cells))
    figures = {}
    for protocol in protocols:
        name = "curves.png" if protocol == "zoo" or len(protocols) == 1 else f"curves_{protocol}.png"
        figures[protocol] = name
        plot_training_curves([c for c in cells if c.protocol == protocol], os.path.join(out_dir, name), min(args.reps, 2000))
    lines = [
        "# Benchmark",
        "",
        "Zoo agents scored as the paper reports them and as rliable advises. Every row: the final models of",
        f"its seeds, each played afresh on {args.n_episodes} episodes of games no run trained or evaluated on",
        f"(seed {args.seed:,}), sampled actions unless marked greedy. Over seeds: IQM and mean with 95 %",
        "stratified-bootstrap intervals (rliable). With 3 seeds the IQM is the mean, and the intervals cover",
        "less than their nominal 95 % (a 3-seed mean's about 75 %, a difference of two about 80 %, in simulation);",
        "with one seed they are undefined (-). The paper column is the paper's value at its own budget.",
        *metric_notes(cells),
        "Rebuild with `python -m bepal_zoo.benchmark_table " + " ".join(_argv_for_page(args)) + "`.",
        "",
        "## Runs",
        "",
        *runs_table(cells),
        "",
        "## BEPAL against its baseline",
        "",
        "Each Table 1 pair (the BEPAL method first), the same pair under another setting (a shared label suffix,",
        "e.g. `-paper`) and any pair asked for with `--pairs`. Advantage: the first's mean minus the second's, signed",
        "so that positive favours the first, with a 95 % bootstrap interval (seeds resampled independently).",
        "P(first better): rliable's probability of improvement, the share of (seed of the first, seed of the",
        "second) pairs in which the first scores better, ties counting half (3 + 3 seeds: 9 pairs), with its",
        "stratified-bootstrap interval. p: the exact permutation test of the two means (two-sided); with 3 + 3",
        "seeds its smallest value is 0.10, every seed of one ahead of every seed of the other. The verdict calls",
        f"a side better where p <= {args.alpha:g} and both have {args.min_seeds}+ seeds; between two equal methods",
        f"that happens at most {args.alpha:.0%} of the time, per comparison (none is corrected for their number).",
        "",
        *(
            improvement_table(rows, args.min_seeds, args.alpha)
            if rows
            else ["No pair has finished runs under both labels yet."]
        ),
        "",
    ]
    if has_table1:
        lines += ["## Table 1 layout", "", "Ours: IQM [95 % CI] over seeds; in brackets, the paper's value.", "", *t1_md, ""]
    for protocol, name in figures.items():
        lines += [f"![curves, {protocol} protocol]({rel}/{name})", ""]
    belief_runs = correlations([(r.folder, c.label, c.env) for c in cells for r in c.runs])
    if belief_runs:
        t2_md, t2_rows = table2(belief_runs)
        write_table(out_dir, "table2", t2_md, TABLE2_HEADER, t2_rows)
        lines += [
            "## Belief error against performance over training (Table 2 layout)",
            "",
            "Per run, over its logged PPO updates after any teacher warm-up: the belief decoder's training loss",
            "against the score of the latest training episodes, Pearson and Spearman; over seeds, the mean",
            "[min, max]. Negative where higher scores are better, positive for steps to capture, where a lower",
            "error goes with better play (`python -m bepal_zoo.analysis.training_correlation`).",
            "",
            *t2_md,
            "",
        ]
    if args.ship:
        os.makedirs(args.ship, exist_ok=True)
        shipped = ship(cells, args.ship, args.min_seeds)
        progress(f"Shipped into {args.ship}: {', '.join(shipped) or 'nothing (no algo and env with enough seeds)'}")
        write_zoo_readme(args.ship, zoo_table(args.ship, args.n_episodes, args.seed, cells), args.n_episodes, args.seed)
    if args.transfer_from:
        t3_md, t3_rows = transfer_table(
            runs, args.transfer_from, args.transfer_to, args.n_episodes, args.reps, progress, args.seed
        )
        header = ["label", "trained_on", "played_on", "iqm", "iqm_ci_low", "iqm_ci_high", "seeds", "paper"]
        write_table(out_dir, "table3", t3_md, header, t3_rows)
        lines += [
            "## Transfer (Table 3 layout)",
            "",
            f"The {args.transfer_from} models played on other maps (steps to capture, IQM [95 % CI] over seeds).",
            "",
            *t3_md,
            "",
        ]
    return "\n".join(lines)


#: what each game's score means on the page, and the paper's budget for it (the authors' epoch accounting)
METRIC_NOTES = {
    "PredatorPrey": "Predator-Prey: steps to capture, lower is better (40 = never; 80 on pp-large); the paper trained "
    "20.8M env-steps.",
    "TrafficJunction": "Traffic Junction: success, the share of episodes without a collision, higher is better; the "
    "paper trained about 179M env-steps (2,000 epochs of 16 processes).",
    "RoboticWarehouse": "Robotic Warehouse: shelves delivered per agent and episode, higher is better; the paper "
    "trained about 40M env-steps, the first 30M with its teacher.",
    "Football": "Football (academy 3 vs 1): success, the share of episodes with a goal, higher is better.",
}


def metric_notes(cells: list[Cell]) -> list[str]:
    """A line per game on the page, in the order of its rows."""
    games = dict.fromkeys(get_spec(c.env).game.__name__ for c in cells)
    return [METRIC_NOTES.get(game, f"{game}: {_metric_sentence(game, cells)}") for game in games]


def _metric_sentence(game: str, cells: list[Cell]) -> str:
    env = next(c.env for c in cells if get_spec(c.env).game.__name__ == game)
    metric, higher = get_spec(env).game.score
    return f"{metric.replace('_', ' ')}, {'higher' if higher else 'lower'} is better."


def plot_training_curves(cells: list[Cell], path: str, reps: int) -> None:
    """Figure 2 style: per env, each label's IQM over seeds of every evaluation, 95 % bootstrap band."""
    curves: dict[str, dict[str, list[Curve]]] = {}
    for cell in cells:
        metric = get_spec(cell.env).game.score[0]
        curves.setdefault(cell.env, {})[cell.label] = [read_curve(run.folder, metric) for run in cell.runs]
    ylabels = {env: get_spec(env).game.score[0].replace("_", " ") for env in curves}
    suptitle = "Training evaluations: IQM over seeds, 95 % bootstrap band"
    plot_panels(curves, ylabels, [path], "iqm", names=ALGO_LABELS, xlabel="env-steps", suptitle=suptitle, reps=reps)


def _argv_for_page(args: argparse.Namespace) -> list[str]:
    argv = ["-f", *args.folder, "-o", args.output, "--n-episodes", str(args.n_episodes)]
    if args.out_dir:
        argv += ["--out-dir", args.out_dir]
    if args.transfer_from:
        argv += ["--transfer-from", args.transfer_from, "--transfer-to", *args.transfer_to]
    if args.ship:
        argv += ["--ship", args.ship]
    if args.pairs:
        argv += ["--pairs", *(f"{first}:{second}" for first, second in args.pairs)]
    if args.envs:
        argv += ["--envs", *args.envs]
    defaults = build_parser()
    for name in ("seed", "reps", "min_seeds", "alpha"):  # the settings that change the page, where not the default
        if getattr(args, name) != defaults.get_default(name):
            argv += [f"--{name.replace('_', '-')}", str(getattr(args, name))]
    return argv


if __name__ == "__main__":
    run_command(main)
