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
``--transfer-from ENV``, ``table3.md`` / ``.csv`` (that env's models played on ``--transfer-to``).
"""

from __future__ import annotations

import argparse
import csv
import glob
import hashlib
import json
import os
import shutil
import sys
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import yaml
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import get_spec, make_vec_env
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.evaluation import check_obs, evaluate_team_policy
from bepal_zoo.common.run_folder import atomic_open, check_writable, compact_model, error_line, read_status
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.utils import add_env_packages_argument, parse_command_line, label_pair, run_env_kwargs
from bepal_zoo.plots import ALGO_LABELS
from bepal_zoo.analysis.statistics import (
    compare,
    format_budgets,
    format_interval,
    format_steps,
    format_value,
    interval_estimates,
    iqm_curve,
    metric_digits,
    require_rliable,
)
from bepal_zoo.analysis.transfer import sensor_kwargs
from bepal_zoo.cli import command_name
from bepal_zoo.common.extras import pyplot

#: the paper's Table 1: {algo: {env id: value}} (steps to capture, success rate, RWARE reward)
PAPER_TABLE1: dict[str, dict[str, float]] = {
    "bepal": {
        "pp": 17.65,
        "pp-obstacles": 19.22,
        "pp-moving": 20.85,
        "tj-hard": 0.8332,
        "tj-hard-add0.1": 0.6375,
        "grf-3v1": 0.8627,
        "rware": 14.11,
    },
    "tarmac": {
        "pp": 39.15,
        "pp-obstacles": 39.55,
        "pp-moving": 38.93,
        "tj-hard": 0.6624,
        "tj-hard-add0.1": 0.1876,
        "grf-3v1": 0.3080,
        "rware": 0.04,
    },
    "bepal_graph": {
        "pp": 18.87,
        "pp-obstacles": 20.59,
        "pp-moving": 24.29,
        "tj-hard": 0.9200,
        "tj-hard-add0.1": 0.8274,
        "grf-3v1": 0.6322,
        "rware": 13.27,
    },
    "magic": {
        "pp": 25.39,
        "pp-obstacles": 30.43,
        "pp-moving": 32.15,
        "tj-hard": 0.8557,
        "tj-hard-add0.1": 0.4632,
        "grf-3v1": 0.2048,
        "rware": 12.29,
    },
}
TABLE1_ENVS = ("pp", "pp-obstacles", "pp-moving", "tj-hard", "tj-hard-add0.1", "grf-3v1", "rware")
PAIRS = (("bepal", "tarmac"), ("bepal_graph", "magic"))
#: the paper's Table 3 (BEPAL-Broadcast trained on pp-obstacles, "Transfer" row), by the env it is played on
PAPER_TABLE3 = {"pp": 19.76, "pp-obstacles": 22.41, "pp-large": 54.62}
EVAL_SEED = 1_000_000
MODES = {"stochastic": False, "greedy": True}
#: the columns of ``scores.csv``: a row per run, its fresh score in each mode
SCORES_COLUMNS = ("label", "algo", "env", "seed", "env_steps", *MODES, "folder")


@dataclass(frozen=True)
class Run:
    label: str
    algo: str
    env: str
    seed: int | None
    folder: str
    n_timesteps: int
    protocol: str = "zoo"
    #: trained with its preset's settings (no ``--hyperparams`` given): the paper's value applies to it
    own_settings: bool = True
    #: its training evaluations played greedy actions (``--deterministic-eval``)
    deterministic_eval: bool = False

    @property
    def model(self) -> str:
        return os.path.join(self.folder, f"{self.env}.zip")


def find_runs(folders: list[str], envs: list[str] | None = None) -> list[Run]:
    """Every finished run (a final ``<env>.zip``, and ``status.json`` finished where there is one)."""
    runs = []
    for root in folders:
        if not os.path.isdir(root):
            raise FileNotFoundError(f"No folder {root!r} (-f: the root of the run folders)")
        for model in sorted(glob.glob(os.path.join(glob.escape(root), "*", "*_[0-9]*", "*.zip"))):
            folder, name = os.path.split(model)
            env, label = name.removesuffix(".zip"), os.path.basename(os.path.dirname(folder))
            if not os.path.basename(folder).startswith(f"{env}_") or (envs and env not in envs):
                continue  # best_model.zip, checkpoints, other envs
            status = read_status(folder)
            if status and status.get("finished") is not True:  # ("no" is not finished)
                continue
            config = _read_yaml(os.path.join(folder, env, "config.yml"))
            args = _read_yaml(os.path.join(folder, env, "args.yml"))
            steps = int(status.get("timesteps") or config.get("n_timesteps") or 0)
            protocol = str(args.get("protocol") or "zoo")
            algo, own = str(args.get("algo", label)), not args.get("hyperparams")
            greedy = bool(args.get("deterministic_eval"))
            runs.append(Run(label, algo, env, args.get("seed"), folder, steps, protocol, own, greedy))
    return runs


def _read_yaml(path: str) -> dict[str, Any]:
    if not os.path.isfile(path):
        return {}
    with open(path) as file:
        return dict(yaml.safe_load(file) or {})


# ------------------------------------------------------------------------------------------ fresh evaluations
def _policy_hash(path: str) -> str:
    """Hash of a model's policy weights: a compact copy (no optimizer state, as shipped) plays the same, so
    the shipped agent reuses the evaluation its run folder stored."""
    with zipfile.ZipFile(path) as archive:
        return hashlib.sha256(archive.read("policy.pth")).hexdigest()[:16]


def fresh_evaluation(
    run: Run,
    eval_env: str,
    n_episodes: int,
    deterministic: bool,
    seed: int = EVAL_SEED,
    n_envs: int = 64,
    progress: Callable[[str], None] | None = None,
) -> dict[str, np.ndarray]:
    """Per-episode results of ``run``'s final model on ``eval_env`` (cached in ``fresh_evaluations.json``);
    ``progress`` is told which evaluation it is and whether it is played or read from the cache."""
    cache_path = os.path.join(run.folder, "fresh_evaluations.json")
    cache: dict[str, Any] = {}
    if os.path.isfile(cache_path):
        with open(cache_path) as file:
            try:
                cache = json.load(file)
            except json.JSONDecodeError as error:
                raise ValueError(
                    f"{cache_path} is not valid JSON ({error}): delete it to play the evaluations again"
                ) from None
    setting = f"{eval_env}|{'greedy' if deterministic else 'stochastic'}|{n_episodes}|{seed}|{n_envs}|"
    key = setting + _policy_hash(run.model)
    if progress is not None:
        mode = "greedy" if deterministic else "stochastic"
        where = "" if eval_env == run.env else f" on {eval_env}"
        progress(f"{mode} evaluation of {run.folder}{where} ({n_episodes} episodes{', cached' if key in cache else ''})")

    def play(episodes: int) -> dict[str, np.ndarray]:
        model = BEPAL.load(run.model, device="cpu")
        kwargs = sensor_kwargs(run.env, run_env_kwargs(run.folder, run.env), eval_env)
        env = make_vec_env(eval_env, min(n_envs, n_episodes), seed=seed, **kwargs)
        try:
            check_obs(model, env, f"{run.label} trained on {run.env}", eval_env)
            set_random_seed(seed)
            results = evaluate_team_policy(cast(CommActorCriticPolicy, model.policy), env, episodes, deterministic)
        finally:
            env.close()
        return {name: np.round(values, 5) for name, values in results.items()}

    if key not in cache:
        cache = {k: v for k, v in cache.items() if not k.startswith(setting)}  # the same setting of an older model
        cache[key] = {name: values.tolist() for name, values in play(n_episodes).items()}
        with atomic_open(cache_path, "w") as out:
            json.dump(cache, out)
    else:  # a stored evaluation is only trusted where the model replays it: each game's first episode
        first = play(min(n_envs, n_episodes))
        if not _in_order(first, cache[key]):
            raise ValueError(
                f"{cache_path}: its {eval_env} evaluation ({'greedy' if deterministic else 'sampled'}) is not what "
                f"{run.model} plays (each game's first episode differs): delete it to play the evaluations again"
            )
    return {name: np.asarray(values) for name, values in cache[key].items()}


def _in_order(episodes: dict[str, np.ndarray], stored: dict[str, list[float]]) -> bool:
    """Whether ``episodes`` are among the ``stored`` ones, in their order (an evaluation records episodes as
    they finish, so each game's first comes in the same order among the others, however many are played)."""
    if set(episodes) != set(stored):
        return False
    rows = list(zip(*(stored[name] for name in sorted(stored)), strict=True))
    wanted = list(zip(*(episodes[name].tolist() for name in sorted(episodes)), strict=True))
    position = 0
    for row in rows:
        if position < len(wanted) and np.allclose(row, wanted[position], atol=1e-5):
            position += 1
    return position == len(wanted)


# ------------------------------------------------------------------------------------------ the page
def _rank(order: Any, name: str) -> int:
    """Position of ``name`` in ``order`` (the paper's order of envs or algos); unknown names come last."""
    names = list(order)
    return names.index(name) if name in names else len(names)


def _digits(env: str) -> int:
    return metric_digits(get_spec(env).game.score[0])


@dataclass
class Cell:
    """One (label, env) row: the runs, their scores per mode and the statistics."""

    label: str
    algo: str
    env: str
    runs: list[Run]
    scores: dict[str, np.ndarray]  # mode -> a score per run
    stats: dict[str, dict[str, tuple[float, float, float]]]  # mode -> mean / iqm

    @property
    def protocol(self) -> str:
        return self.runs[0].protocol

    @property
    def paper(self) -> float | None:
        """The paper's Table 1 value for this row: its algo's, where the row is that algo with the settings
        of a preset (the zoo's or the paper protocol's), not a variant of it. A row labelled as its algo counts
        as the preset whatever its runs' ``--hyperparams`` (the label is the claim: label a variant otherwise)."""
        if self.label == self.algo or all(r.own_settings for r in self.runs):
            return PAPER_TABLE1.get(self.algo, {}).get(self.env)
        return None


def score_cells(
    runs: list[Run], n_episodes: int, reps: int, seed: int = EVAL_SEED, progress: Callable[[str], None] = print
) -> list[Cell]:
    groups: dict[tuple[str, str], list[Run]] = {}
    for run in runs:
        groups.setdefault((run.label, run.env), []).append(run)
    cells = []
    for (label, env), members in sorted(
        groups.items(), key=lambda item: (_rank(TABLE1_ENVS, item[0][1]), _rank(ALGO_LABELS, item[0][0]), item[0])
    ):
        metric = get_spec(env).game.score[0]
        scores = {}
        for mode, deterministic in MODES.items():
            values = []
            for run in members:
                values.append(
                    float(fresh_evaluation(run, env, n_episodes, deterministic, seed, progress=progress)[metric].mean())
                )
            scores[mode] = np.asarray(values)
        stats = {mode: interval_estimates({"s": s}, reps)["s"] for mode, s in scores.items()}
        cells.append(Cell(label, members[0].algo, env, members, scores, stats))
    return cells


def runs_table(cells: list[Cell]) -> list[str]:
    lines = [
        "| algo | protocol | env | env-steps | seeds | metric | IQM [95 % CI] | mean [95 % CI] | greedy IQM [95 % CI] "
        "| paper |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        d, metric = _digits(c.env), get_spec(c.env).game.score[0]
        paper = c.paper
        lines.append(
            f"| {c.label} | {c.protocol} | {c.env} | {format_budgets([r.n_timesteps for r in c.runs])} | {len(c.runs)} "
            f"| {metric} | "
            f"{format_interval(c.stats['stochastic']['iqm'], d)} | {format_interval(c.stats['stochastic']['mean'], d)} | "
            f"{format_interval(c.stats['greedy']['iqm'], d)} | {format_value(paper, d)} |"
        )
    return lines


def comparison_pairs(cells: list[Cell], extra: list[tuple[str, str]] | None = None) -> list[tuple[str, str]]:
    """The (first, second) labels to compare: each Table 1 pair (``bepal`` vs ``tarmac``) and each pair of
    labels that extends it by the same suffix (``bepal-paper`` vs ``tarmac-paper``), then ``extra``."""
    labels = {c.label: c.algo for c in cells}
    pairs = []
    for bepal, baseline in PAIRS:
        for label, algo in labels.items():
            if algo != bepal or not (label == bepal or label.startswith(f"{bepal}-")):
                continue
            other = baseline + label.removeprefix(bepal)
            if labels.get(other) == baseline:
                pairs.append((label, other))
    for first, second in extra or []:
        missing = [label for label in (first, second) if label not in labels]
        if missing:  # a campaign still training, or a typo: the page is written without the pair
            print(
                f"--pairs {first}:{second} skipped: no finished runs labelled {', '.join(map(repr, missing))} "
                f"(labels: {', '.join(sorted(labels))})",
                file=sys.stderr,
            )
            continue
        pairs.append((first, second))
    return list(dict.fromkeys(pairs))


def improvements(cells: list[Cell], reps: int, extra_pairs: list[tuple[str, str]] | None = None) -> list[dict[str, Any]]:
    """Per compared pair (:func:`comparison_pairs`) and env with both: the first's mean advantage and its
    probability of improvement over the second, with intervals, and the permutation test's p."""
    by_key = {(c.label, c.env): c for c in cells}
    out = []
    for first, second in comparison_pairs(cells, extra_pairs):
        for env in dict.fromkeys(c.env for c in cells):
            if (first, env) not in by_key or (second, env) not in by_key:
                continue
            higher = bool(get_spec(env).game.score[1])
            a, b = by_key[first, env], by_key[second, env]
            x, y = a.scores["stochastic"], b.scores["stochastic"]
            sign = 1.0 if higher else -1.0
            paper = None
            if a.paper is not None and b.paper is not None and a.algo != b.algo:
                paper = sign * (a.paper - b.paper)
            out.append(
                {
                    "first": first,
                    "second": second,
                    "env": env,
                    **compare(x, y, higher, reps),
                    "paper_advantage": paper,
                    "seeds": (len(x), len(y)),
                }
            )
    return out


def verdict(row: dict[str, Any], min_seeds: int = 3, alpha: float = 0.1) -> str:
    """A side is called better where both have ``min_seeds`` seeds and the exact permutation test of their means
    gives p <= ``alpha`` (two-sided: the chance of such a call between equal methods is at most ``alpha``). The
    bootstrap interval of P is no test: 3 + 3 seeds with one overlap read P = 0.89 [0.56, 1.00] at p = 0.20."""
    if min(row["seeds"]) < min_seeds:
        return f"too few seeds to judge (< {min_seeds})"
    if row["p"] > alpha:
        return "not resolved by these seeds"
    return f"{row['first'] if row['advantage'][0] > 0 else row['second']} better"


def improvement_records(
    rows: list[dict[str, Any]], min_seeds: int = 3, alpha: float = 0.1
) -> tuple[list[str], list[list[Any]]]:
    """The comparison rows as ``improvements.csv``'s header and rows."""
    header = ["first", "second", "env", "seeds_first", "seeds_second", "advantage", "advantage_ci_low"]
    header += ["advantage_ci_high", "paper_advantage", "p_improvement", "p_improvement_ci_low", "p_improvement_ci_high"]
    header += ["permutation_p", "verdict"]
    records = [
        [
            r["first"],
            r["second"],
            r["env"],
            *r["seeds"],
            *r["advantage"],
            r["paper_advantage"],
            *r["poi"],
            r["p"],
            verdict(r, min_seeds, alpha),
        ]
        for r in rows
    ]
    return header, records


def improvement_table(rows: list[dict[str, Any]], min_seeds: int = 3, alpha: float = 0.1) -> list[str]:
    lines = [
        "| pair | env | seeds | advantage [95 % CI] | advantage (paper) | P(first better) [95 % CI] | p | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        d = _digits(row["env"])
        lines.append(
            f"| {row['first']} vs {row['second']} | {row['env']} | {row['seeds'][0]} + {row['seeds'][1]} "
            f"| {format_interval(row['advantage'], d)} | {format_value(row['paper_advantage'], d)} "
            f"| {format_interval(row['poi'], 2)} | {row['p']:.2f} | {verdict(row, min_seeds, alpha)} |"
        )
    return lines


def table1(cells: list[Cell], rows: list[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """The paper's Table 1 layout, ours (IQM [CI]) beside the paper's value; and the same as CSV rows."""
    by_key = {(c.label, c.env): c for c in cells}
    envs = [e for e in TABLE1_ENVS if any(c.env == e for c in cells)]
    poi = {(r["first"], r["env"]): r for r in rows if (r["first"], r["second"]) in PAIRS}
    md = ["| method | " + " | ".join(envs) + " |", "|---|" + "---|" * len(envs)]
    records: list[list[Any]] = []
    for bepal, baseline in PAIRS:
        for algo in (bepal, baseline):
            line = []
            for env in envs:
                d, paper = _digits(env), PAPER_TABLE1[algo].get(env)
                cell = by_key.get((algo, env))
                if cell is None:
                    line.append(f"n/a ({format_value(paper, d)})")
                    records.append([ALGO_LABELS[algo], env, "", "", "", "", 0, paper])
                    continue
                iqm, mean = cell.stats["stochastic"]["iqm"], cell.stats["stochastic"]["mean"]
                line.append(f"{format_interval(iqm, d)} ({format_value(paper, d)})")
                records.append([ALGO_LABELS[algo], env, mean[0], iqm[0], iqm[1], iqm[2], len(cell.runs), paper])
            md.append(f"| {ALGO_LABELS[algo]} | " + " | ".join(line) + " |")
        line = []
        for env in envs:
            row = poi.get((bepal, env))
            if row is None:
                line.append("n/a")
                continue
            d = _digits(env)
            ours, theirs = format_value(row["advantage"][0], d), format_value(row["paper_advantage"], d)
            seeds = " + ".join(map(str, row["seeds"]))  # P and p from a few seeds are rough: say how few
            line.append(f"{ours} ({theirs}), P = {row['poi'][0]:.2f}, p = {row['p']:.2f} ({seeds} seeds)")
        md.append("| *Improvement* | " + " | ".join(line) + " |")
    return md, records


def transfer_table(
    runs: list[Run],
    source: str,
    targets: list[str],
    n_episodes: int,
    reps: int,
    progress: Callable[[str], None] = print,
    seed: int = EVAL_SEED,
) -> tuple[list[str], list[list[Any]]]:
    """Table 3: the ``source`` env's models of every label played on each of ``targets``."""
    labels = sorted({r.label for r in runs if r.env == source}, key=lambda name: (_rank(ALGO_LABELS, name), name))
    md = [f"| trained on {source}, played on | " + " | ".join(targets) + " |", "|---|" + "---|" * len(targets)]
    paper = [format_value(PAPER_TABLE3.get(target), 2) for target in targets]
    md.append("| paper (BEPAL-Broadcast, Transfer) | " + " | ".join(paper) + " |")
    records: list[list[Any]] = []
    for label in labels:
        members = [r for r in runs if r.env == source and r.label == label]
        line = []
        for target in targets:
            metric = get_spec(target).game.score[0]
            values = []
            for run in members:
                values.append(float(fresh_evaluation(run, target, n_episodes, False, seed, progress=progress)[metric].mean()))
            stat = interval_estimates({"s": np.asarray(values)}, reps)["s"]["iqm"]
            line.append(format_interval(stat, 2))
            records.append([label, source, target, stat[0], stat[1], stat[2], len(values), PAPER_TABLE3.get(target)])
        md.append(f"| {label} ({len(members)} seeds) | " + " | ".join(line) + " |")
    return md, records


def _unique_steps(steps: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A curve with each evaluation step once (the last of a step evaluated twice), so seeds line up."""
    _, last = np.unique(steps[::-1], return_index=True)
    keep = np.sort(len(steps) - 1 - last)
    return steps[keep], values[keep]


def plot_curves(cells: list[Cell], path: str, reps: int) -> None:
    """Figure 2 style: per env, each label's IQM over seeds of every evaluation, 95 % bootstrap band."""
    plt = pyplot()

    from bepal_zoo.plots.curves import steps_label
    from bepal_zoo.plots.learning_curves import read_curve

    envs = list(dict.fromkeys(c.env for c in cells))
    figure, axes = plt.subplots(1, len(envs), figsize=(max(4.2 * len(envs), 6.0), 3.6), squeeze=False)
    for ax, env in zip(axes[0], envs, strict=True):
        metric = get_spec(env).game.score[0]
        for cell in (c for c in cells if c.env == env):
            curves = [_unique_steps(*read_curve(r.folder, metric)) for r in cell.runs]
            steps = curves[0][0]
            for s, _ in curves[1:]:
                steps = np.intersect1d(steps, s)
            if not len(steps):
                raise ValueError(f"{cell.label} on {env}: its seeds share no evaluation step ({cell.runs[0].folder}, ...)")
            values = np.stack([v[np.isin(s, steps)] for s, v in curves])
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


# ------------------------------------------------------------------------------------------ shipping
SHIPPED_FILES = ("evaluations.npz", "progress.csv", "fresh_evaluations.json")


def median_run(cell: Cell) -> Run:
    """The seed whose sampled-action score is the median (of an even count, the better of the middle two)."""
    higher = bool(get_spec(cell.env).game.score[1])
    order = np.argsort(-cell.scores["stochastic"] if higher else cell.scores["stochastic"], kind="stable")
    return cell.runs[int(order[(len(order) - 1) // 2])]


def ship(cells: list[Cell], zoo: str, min_seeds: int = 3) -> list[str]:
    """Copy the median seed of every (algo, env) with ``min_seeds`` finished seeds into ``zoo`` as
    ``<algo>/<env>_1/`` (the run-folder layout enjoy reads; the model without its optimizer state)."""
    shipped = []
    for cell in cells:
        if cell.label != cell.algo or len(cell.runs) < min_seeds:
            continue
        run = median_run(cell)
        target = os.path.join(zoo, cell.algo, f"{cell.env}_1")
        shutil.rmtree(target, ignore_errors=True)
        os.makedirs(target)
        compact_model(run.model, os.path.join(target, f"{cell.env}.zip"))
        for name in SHIPPED_FILES:
            if os.path.isfile(os.path.join(run.folder, name)):
                shutil.copy2(os.path.join(run.folder, name), target)
        shutil.copytree(os.path.join(run.folder, cell.env), os.path.join(target, cell.env))
        shipped.append(f"{cell.algo}/{cell.env} (seed {run.seed})")
    return shipped


def zoo_table(zoo: str, n_episodes: int, seed: int = EVAL_SEED, cells: list[Cell] | None = None) -> list[str]:
    """A row per agent in ``zoo``: its own fresh evaluation (as the page's) and the page's interval over seeds."""
    by_key = {(c.algo, c.env): c for c in cells or [] if c.label == c.algo}
    lines = [
        "| algo | env | env-steps | seed | metric | this agent (mean ± std) | greedy | IQM over seeds [95 % CI] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for run in find_runs([zoo]):
        metric, d = get_spec(run.env).game.score[0], _digits(run.env)
        sampled = fresh_evaluation(run, run.env, n_episodes, False, seed)[metric]
        greedy = fresh_evaluation(run, run.env, n_episodes, True, seed)[metric]
        cell = by_key.get((run.algo, run.env))
        if cell is not None and _policy_hash(run.model) not in {_policy_hash(r.model) for r in cell.runs}:
            cell = None  # shipped from an earlier campaign of the cell: the cell's interval is not this agent's
        interval = f"{format_interval(cell.stats['stochastic']['iqm'], d)} ({len(cell.runs)} seeds)" if cell else "-"
        lines.append(
            f"| {run.algo} | {run.env} | {format_steps(run.n_timesteps)} | {run.seed} | {metric} | "
            f"{format_value(sampled.mean(), d)} ± {format_value(sampled.std(), d)} | {format_value(greedy.mean(), d)} "
            f"| {interval} |"
        )
    return lines


def write_zoo_readme(zoo: str, table: list[str], n_episodes: int, seed: int) -> None:
    text = [
        "# bepal-trained-agents",
        "",
        "Zoo agents in the run-folder layout of `bepal_zoo.train` (`<algo>/<env>_1/<env>.zip`, `evaluations.npz`,",
        "`progress.csv`, `<env>/config.yml`, `args.yml`, `command.txt`, and `fresh_evaluations.json`, the episodes",
        "scored below); `python -m bepal_zoo.enjoy --algo ALGO --env ENV` plays one (this folder is its default).",
        "Where a campaign trained several seeds, the agent is the seed with the median score (`_1` numbers the",
        "folder, not the seed: the table names the seed); `benchmark.md` at the repository root has every seed's",
        "score and the comparisons. The models",
        "carry no optimizer state (training one further with `-i` starts the optimizer afresh).",
        "",
        f"Scores: {n_episodes} fresh episodes (games seeded {seed:,}, never trained on), sampled actions unless",
        "greedy; written by `python -m bepal_zoo.benchmark_table ... --ship bepal-trained-agents`.",
        "Random play never catches the prey: 40 steps (80 on pp-large). A row without an interval is a single",
        "agent from outside the campaigns, or one of an earlier campaign whose cell is being retrained (not a",
        "seed of the page's row); its `<env>/command.txt` says how it was trained.",
        "",
        *table,
        "",
    ]
    with atomic_open(os.path.join(zoo, "README.md"), "w") as file:
        file.write("\n".join(text))


def write_csv(path: str, header: list[str], rows: list[list[Any]]) -> None:
    with atomic_open(path, "w") as file:
        writer = csv.writer(file, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(rows)


def write_table(out_dir: str, stem: str, markdown: list[str], header: list[str], rows: list[list[Any]]) -> None:
    """``<stem>.md`` and ``<stem>.csv`` in ``out_dir``."""
    with atomic_open(os.path.join(out_dir, f"{stem}.md"), "w") as file:
        file.write("\n".join(markdown) + "\n")
    write_csv(os.path.join(out_dir, f"{stem}.csv"), header, rows)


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
        "--out-dir", default=None, help="scores.csv, improvements.csv, table1.*, table3.*, curves.png (default: next to -o)"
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
    try:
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
        page = build_page(runs, args, out_dir)
        with atomic_open(args.output, "w") as file:
            file.write(page)
        print(f"Wrote {args.output} and {out_dir}/")
    except (ValueError, OSError) as error:
        line = error_line(error)
        if line is None:
            raise
        print(f"{command_name()}: error: {line}", file=sys.stderr)
        return 2
    return 0


def build_page(runs: list[Run], args: argparse.Namespace, out_dir: str) -> str:
    def progress(message: str) -> None:
        print(message, file=sys.stderr)

    cells = score_cells(runs, args.n_episodes, args.reps, args.seed, progress)
    rows = improvements(cells, args.reps, args.pairs)
    t1_md, t1_rows = table1(cells, rows)
    has_table1 = any(c.label == c.algo and c.algo in PAPER_TABLE1 for c in cells)  # else every cell would read n/a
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
        plot_curves([c for c in cells if c.protocol == protocol], os.path.join(out_dir, name), min(args.reps, 2000))
    lines = [
        "# Benchmark",
        "",
        "Zoo agents scored as the paper reports them and as rliable advises. Every row: the final models of",
        f"its seeds, each played afresh on {args.n_episodes} episodes of games no run trained or evaluated on",
        f"(seed {args.seed:,}), sampled actions unless marked greedy. Over seeds: IQM and mean with 95 %",
        "stratified-bootstrap intervals (rliable). With 3 seeds the IQM is the mean, and the intervals cover",
        "less than their nominal 95 % (a 3-seed mean's about 75 %, a difference of two about 80 %, in simulation);",
        "with one seed they are undefined (-). The paper column is the paper's value at its own budget (20.8M",
        "env-steps on Predator-Prey).",
        "Predator-Prey: steps to capture, lower is better (40 = never; 80 on pp-large). Rebuild with",
        "`python -m bepal_zoo.benchmark_table " + " ".join(_argv_for_page(args)) + "`.",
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
    sys.exit(main())
