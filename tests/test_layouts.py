"""One Table 1 layout (``bepal_zoo.plots.layouts``): plot-table fills it with training evaluations, the benchmark
page with fresh IQMs and the paper's values; the families, their rows and names cannot drift apart."""

import numpy as np

from bepal_zoo.analysis.page_tables import table1 as page_table1
from bepal_zoo.analysis.paper_values import PAIRS
from bepal_zoo.analysis.scoring import Cell
from bepal_zoo.plots import layouts
from bepal_zoo.plots.table import FinalScores
from bepal_zoo.runs import Run


def cell(algo, env, iqm, seeds=3):
    runs = [Run(algo, algo, env, seed, f"/runs/{algo}/{env}_{seed}", 2_000_000) for seed in range(1, seeds + 1)]
    stats = {"stochastic": {"iqm": iqm, "mean": (iqm[0] + 0.5, iqm[1], iqm[2])}}
    return Cell(algo, algo, env, runs, {"stochastic": np.full(seeds, iqm[0])}, stats)


def test_the_layout_is_each_family_s_method_baseline_and_improvement_one_column_per_env():
    header, rows = layouts.table1(
        [("bepal", "tarmac"), ("ic3net", "mine")],
        {"pp": "pp: steps", "tj-easy": "tj"},
        lambda algo, env: f"{algo}@{env}",
        lambda method, baseline, env: f"{method}-{baseline}@{env}",
    )
    assert header == ["method", "pp: steps", "tj"]
    assert rows == [
        ["BEPAL-Broadcast", "bepal@pp", "bepal@tj-easy"],
        ["TarMAC", "tarmac@pp", "tarmac@tj-easy"],
        ["Improvement", "bepal-tarmac@pp", "bepal-tarmac@tj-easy"],
        ["IC3Net", "ic3net@pp", "ic3net@tj-easy"],
        ["mine", "mine@pp", "mine@tj-easy"],  # an algo without a label is named by itself
        ["Improvement", "ic3net-mine@pp", "ic3net-mine@tj-easy"],
    ]


def test_the_page_fills_the_layout_with_fresh_iqms_beside_the_papers_values():
    cells = [cell("bepal", "pp", (19.5, 19.0, 20.25)), cell("tarmac", "pp", (20.0, 19.5, 21.0))]
    improvement = {"first": "bepal", "second": "tarmac", "env": "pp", "advantage": (0.5, -0.2, 1.1)}
    improvement.update({"paper_advantage": 21.5, "poi": (0.67, 0.3, 1.0), "p": 0.5, "seeds": (3, 3)})
    lines, records = page_table1(cells, [improvement])
    assert lines == [
        "| method | pp |",
        "|---|---|",
        "| BEPAL-Broadcast | 19.50 [19.00, 20.25] (17.65) |",
        "| TarMAC | 20.00 [19.50, 21.00] (39.15) |",
        "| *Improvement* | 0.50 (21.50), P = 0.67, p = 0.50 (3 + 3 seeds) |",
        "| BEPAL-GraphComm | n/a (18.87) |",  # no runs: the paper's value alone
        "| MAGIC | n/a (25.39) |",
        "| *Improvement* | n/a |",
    ]
    assert records[0] == ["BEPAL-Broadcast", "pp", 20.0, 19.5, 19.0, 20.25, 3, 17.65]
    assert records[2] == ["BEPAL-GraphComm", "pp", "", "", "", "", 0, 18.87]
    # plot-table's rows of the same families are the page's, row for row
    _, rows = FinalScores({"pp": "pp: steps_to_capture ↓"}, {"pp": False}, {}).table(list(PAIRS), 3)
    assert [row[0] for row in rows] == [line.split(" | ")[0].removeprefix("| ").strip("*") for line in lines[2:]]
    assert page_table1([cell("bepal", "tj-easy", (0.5, 0.4, 0.6))], []) == ([], [])  # no Table 1 env: no table


def test_plot_table_fills_it_with_final_scores_and_signed_improvements_in_each_metric_s_direction():
    scores = {("bepal", "pp"): (19.0, 3), ("tarmac", "pp"): (20.5, 3), ("bepal", "tj-easy"): (0.9, 2)}
    columns = {"pp": "pp: steps_to_capture ↓", "tj-easy": "tj-easy: success ↑"}
    final = FinalScores(columns, {"pp": False, "tj-easy": True}, scores)
    header, rows = final.table([("bepal", "tarmac")], 2)
    assert header == ["method", "pp: steps_to_capture ↓", "tj-easy: success ↑"]
    assert rows == [["BEPAL-Broadcast", "19.00", "0.90"], ["TarMAC", "20.50", "n/a"], ["Improvement", "+1.50", "n/a"]]
