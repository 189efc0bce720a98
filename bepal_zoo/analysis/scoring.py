"""Scores over seeds: a cell per (label, env) with its runs' fresh scores and their intervals, the comparisons of
each pair of methods (advantage, probability of improvement, the permutation test) and their verdicts."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.analysis.fresh_evaluation import EVAL_SEED, MODES, fresh_evaluation
from bepal_zoo.analysis.paper_values import PAIRS, PAPER_TABLE1, TABLE1_ENVS
from bepal_zoo.analysis.statistics import compare, interval_estimates, metric_digits
from bepal_zoo.plots import ALGO_LABELS
from bepal_zoo.runs import Run

#: the columns of ``scores.csv``: a row per run, its fresh score in each mode
SCORES_COLUMNS = ("label", "algo", "env", "seed", "env_steps", *MODES, "folder")


def rank_in(order: Any, name: str) -> int:
    """Position of ``name`` in ``order`` (the paper's order of envs or algos); unknown names come last."""
    names = list(order)
    return names.index(name) if name in names else len(names)


def env_digits(env: str) -> int:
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
        groups.items(), key=lambda item: (rank_in(TABLE1_ENVS, item[0][1]), rank_in(ALGO_LABELS, item[0][0]), item[0])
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


def median_run(cell: Cell) -> Run:
    """The seed whose sampled-action score is the median (of an even count, the better of the middle two)."""
    higher = bool(get_spec(cell.env).game.score[1])
    order = np.argsort(-cell.scores["stochastic"] if higher else cell.scores["stochastic"], kind="stable")
    return cell.runs[int(order[(len(order) - 1) // 2])]
