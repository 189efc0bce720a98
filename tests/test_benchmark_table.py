"""The benchmark page: fresh evaluations of finished runs, rliable statistics, the paper's layouts."""

import csv
import json
import os
import shutil

import numpy as np
import pytest
import yaml

from bepal_zoo import benchmark_table, ship
from bepal_zoo import runs as run_folders
from bepal_zoo.analysis import fresh_evaluation as fresh, scoring
from bepal_zoo.analysis import statistics
from bepal_zoo.common import run_folder
from bepal_zoo.enjoy import enjoy
from bepal_zoo.train import train


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    for algo in ("tarmac", "bepal"):
        for seed in (1, 2):
            argv = [
                "--algo",
                algo,
                "--env",
                "pp",
                "--seed",
                str(seed),
                "-n",
                "640",
                "--eval-freq",
                "320",
                "--eval-episodes",
                "4",
                "--verbose",
                "0",
                "--num-threads",
                "1",
                "--hyperparams",
                "n_envs:8",
                "batch_size:4",
            ]
            train([*argv, "--run-folder", str(root / algo / f"pp_{seed}")])
    unfinished = root / "tarmac" / "pp_3"  # a run still training is not scored
    train([*argv[:5], "3", *argv[6:], "--run-folder", str(unfinished)])
    run_folder.write_status(str(unfinished), timesteps=320, finished=False)
    return root


def spot_checks_only(monkeypatch):
    """From here on an evaluation may only be checked (each game's first episode replayed), not played again."""
    evaluate = fresh.evaluate_team_policy

    def spot_check(policy, env, n_episodes, deterministic):
        assert n_episodes == env.num_envs, f"a stored evaluation was played again ({n_episodes} episodes)"
        return evaluate(policy, env, n_episodes, deterministic)

    monkeypatch.setattr(fresh, "evaluate_team_policy", spot_check)


def test_the_page_scores_finished_runs_afresh_and_reuses_its_evaluations(runs, tmp_path, monkeypatch):
    page = tmp_path / "benchmark.md"
    argv = [
        "-f",
        str(runs),
        "-o",
        str(page),
        "--n-episodes",
        "8",
        "--reps",
        "500",
        "--transfer-from",
        "pp",
        "--transfer-to",
        "pp",
        "pp-large",
    ]
    assert benchmark_table.main(argv) == 0
    text = page.read_text()
    assert "| tarmac | zoo | pp | 0.64k | 2 | steps_to_capture |" in text and "| bepal | zoo | pp |" in text
    assert "| bepal vs tarmac | pp | 2 + 2 |" in text and "17.65" in text  # the paper's value beside ours
    with open(tmp_path / "scores.csv") as file:
        rows = list(csv.DictReader(file))
    assert sorted((r["label"], r["seed"]) for r in rows) == [("bepal", "1"), ("bepal", "2"), ("tarmac", "1"), ("tarmac", "2")]
    assert all(1 <= float(r["stochastic"]) <= 40 and 1 <= float(r["greedy"]) <= 40 for r in rows)
    with open(tmp_path / "table1.csv") as file:
        methods = [r["method"] for r in csv.DictReader(file)]
    assert {"BEPAL-Broadcast", "TarMAC"} <= set(methods)
    improvement = next(line for line in (tmp_path / "table1.md").read_text().splitlines() if "*Improvement*" in line)
    assert ", p = " in improvement and "(2 + 2 seeds)" in improvement  # a P always says from how few seeds
    with open(tmp_path / "improvements.csv") as file:
        (pair,) = [r for r in csv.DictReader(file) if r["env"] == "pp"]
    assert (pair["first"], pair["second"], pair["seeds_first"], pair["paper_advantage"]) == ("bepal", "tarmac", "2", "21.5")
    assert float(pair["advantage_ci_low"]) <= float(pair["advantage"]) <= float(pair["advantage_ci_high"])
    assert 0.0 <= float(pair["p_improvement_ci_low"]) <= float(pair["p_improvement"]) <= float(pair["p_improvement_ci_high"])
    assert pair["verdict"] == "too few seeds to judge (< 3)"
    assert "| tarmac (2 seeds) |" in (tmp_path / "table3.md").read_text()
    assert os.path.getsize(tmp_path / "curves.png") > 5000

    spot_checks_only(monkeypatch)
    assert benchmark_table.main(argv) == 0
    assert page.read_text() == text  # the same page from the stored episodes


def test_traffic_junction_rows_join_the_page_with_their_metric_and_paper_values(runs, tmp_path):
    tj = tmp_path / "tj"
    for seed in (1, 2):
        argv = "--algo tarmac --env tj-hard -n 640 --eval-freq 640 --eval-episodes 2 --verbose 0 --num-threads 1"
        argv += f" --hyperparams n_envs:8 batch_size:4 --seed {seed} --run-folder {tj / 'tarmac' / f'tj-hard_{seed}'}"
        train(argv.split())
    page = tmp_path / "benchmark.md"
    argv = ["-f", str(runs), str(tj), "-o", str(page), "--n-episodes", "8", "--reps", "200"]
    assert benchmark_table.main(argv) == 0
    text = page.read_text()
    assert "| tarmac | zoo | tj-hard | 0.64k | 2 | success |" in text and text.count("| 0.662 |") == 1  # the paper's TarMAC
    assert "Predator-Prey: steps to capture, lower is better" in text
    assert "Traffic Junction: success, the share of episodes without a collision, higher is better" in text
    with open(tmp_path / "scores.csv") as file:
        tj_scores = [float(r["stochastic"]) for r in csv.DictReader(file) if r["env"] == "tj-hard"]
    assert len(tj_scores) == 2 and all(0.0 <= score <= 1.0 for score in tj_scores)


@pytest.mark.parametrize(
    "env, scores, median_seed",
    [
        ("pp", [30.0, 10.0, 20.0], 3),  # steps to capture: lower is better
        ("tj-easy", [0.3, 0.1, 0.2], 3),  # success: higher is better
        ("pp", [30.0, 10.0, 20.0, 25.0], 3),  # of an even count, the better of the middle two
        ("tj-easy", [0.3, 0.1, 0.2, 0.25], 4),
    ],
)
def test_median_run_is_the_median_seed_whichever_way_the_metric_points(env, scores, median_seed):
    runs = [run_folders.Run("x", "bepal", env, seed, f"x/{env}_{seed}", 1) for seed in range(1, len(scores) + 1)]
    cell = scoring.Cell("x", "bepal", env, runs, {"stochastic": np.array(scores)}, {})
    assert scoring.median_run(cell).seed == median_seed


def test_the_median_seed_is_shipped_and_plays_with_enjoy(runs, tmp_path):
    zoo = tmp_path / "zoo"
    argv = ["-f", str(runs), "-o", str(tmp_path / "b.md"), "--n-episodes", "8", "--reps", "200", "--ship", str(zoo)]
    assert benchmark_table.main([*argv, "--min-seeds", "3"]) == 0
    assert not (zoo / "tarmac").exists()  # 2 seeds are not enough for the default 3
    assert benchmark_table.main([*argv, "--min-seeds", "2"]) == 0
    with open(tmp_path / "scores.csv") as file:
        scores = {(r["label"], r["seed"]): float(r["stochastic"]) for r in csv.DictReader(file)}
    best_tarmac = min(("1", "2"), key=lambda seed: scores["tarmac", seed])  # of two, the better one
    shipped_args = yaml.safe_load(open(zoo / "tarmac" / "pp_1" / "pp" / "args.yml"))
    assert str(shipped_args["seed"]) == best_tarmac
    readme = (zoo / "README.md").read_text()
    assert "| tarmac | pp | 0.64k |" in readme and "(2 seeds)" in readme
    results = enjoy(["--algo", "tarmac", "--env", "pp", "-f", str(zoo), "--n-episodes", "4", "--n-envs", "4", "--no-render"])
    assert len(results["steps_to_capture"]) == 4
    # an agent that is no seed of its page row (shipped from an earlier campaign of the cell) gets no interval
    shutil.copy(runs / "tarmac" / "pp_3" / "pp.zip", zoo / "tarmac" / "pp_1" / "pp.zip")
    cells = scoring.score_cells(run_folders.find_runs([str(runs)]), 8, 200)
    table = ship.zoo_table(str(zoo), 8, cells=cells)
    (row,) = [line for line in table if line.startswith("| tarmac | pp |")]
    assert row.endswith("| - |"), row


def test_a_shipped_agent_reuses_its_runs_stored_evaluations(runs, tmp_path, monkeypatch):
    zoo = tmp_path / "zoo"
    argv = ["-f", str(runs), "-o", str(tmp_path / "b.md"), "--n-episodes", "8", "--reps", "200"]
    assert benchmark_table.main(argv) == 0  # the runs' evaluations, stored in their folders

    spot_checks_only(monkeypatch)  # the compact copy of an evaluated model is not played again
    assert benchmark_table.main([*argv, "--ship", str(zoo), "--min-seeds", "2"]) == 0
    assert "| bepal | pp |" in (zoo / "README.md").read_text()


def test_a_pair_under_another_setting_and_asked_for_pairs_are_compared(runs, tmp_path, capsys):
    root = tmp_path / "runs"
    for label in ("tarmac", "bepal"):
        shutil.copytree(runs / label, root / label)
        shutil.copytree(runs / label, root / f"{label}-paper")  # the same pair under a protocol, own settings
        for seed in (1, 2, 3):
            args_path = root / f"{label}-paper" / f"pp_{seed}" / "pp" / "args.yml"
            if args_path.exists():
                args = yaml.safe_load(args_path.read_text())
                args_path.write_text(yaml.safe_dump({**args, "hyperparams": {}, "protocol": "paper"}))
    shutil.copytree(runs / "tarmac", root / "tarmac-masked")  # a variant with settings of its own
    page = tmp_path / "b.md"
    argv = ["-f", str(root), "-o", str(page), "--n-episodes", "8", "--reps", "200"]
    assert benchmark_table.main([*argv, "--pairs", "tarmac-masked:tarmac-paper"]) == 0
    text = page.read_text()
    for pair in ("bepal vs tarmac", "bepal-paper vs tarmac-paper", "tarmac-masked vs tarmac-paper"):
        assert f"| {pair} | pp | 2 + 2 |" in text
    assert "bepal-paper vs tarmac-masked" not in text and "tarmac-masked vs tarmac |" not in text
    assert text.count("| too few seeds to judge (< 3) |") == 3  # 2 + 2 seeds: intervals, but no verdict
    assert "| bepal-paper | paper | pp |" in text and text.count("| 17.65 |") == 2  # bepal, bepal-paper
    assert text.split("| bepal-paper vs tarmac-paper |")[1].split("\n")[0].count("21.50") == 1  # the paper's gap
    assert text.split("| tarmac-masked | zoo |")[1].split("\n")[0].endswith("| - |")  # a variant: no paper value
    assert "--pairs tarmac-masked:tarmac-paper" in text  # the rebuild command
    assert "](./curves.png)" in text and "](./curves_paper.png)" in text  # a figure per protocol
    assert os.path.getsize(tmp_path / "curves_paper.png") > 5000

    assert benchmark_table.main([*argv, "--pairs", "tarmac:tarmac-x"]) == 0  # e.g. a campaign still training
    assert "--pairs tarmac:tarmac-x skipped: no finished runs labelled 'tarmac-x'" in capsys.readouterr().err

    variants = tmp_path / "variants"  # a page of labelled runs only (the paper protocol's): no Table 1 layout
    for label in ("tarmac-paper", "bepal-paper"):
        shutil.copytree(root / label, variants / "runs" / label)
    argv = ["-f", str(variants / "runs"), "-o", str(variants / "b.md"), *argv[4:], "--min-seeds", "2"]
    assert benchmark_table.main(argv) == 0
    text = (variants / "b.md").read_text()
    row = text.split("| bepal-paper vs tarmac-paper | pp | 2 + 2 |")[1].split("\n")[0]
    assert row.endswith(("| not resolved by these seeds |", "| bepal-paper better |", "| tarmac-paper better |"))
    assert "--reps 200 --min-seeds 2`" in text  # the rebuild command keeps the settings that change the page
    assert "Table 1 layout" not in text and not (variants / "table1.csv").exists()


@pytest.mark.parametrize(
    "flags, message",
    [
        (["-o", "b.md"], "No folder"),
        (["--envs", "pp-huge"], "pp-huge"),
        (["--reps", "0"], "--reps must be >= 1, got 0"),
        (["--alpha", "1.5"], "--alpha must be between 0 and 1, got 1.5"),
        (["--n-episodes", "0"], "--n-episodes"),
        (["--min-seeds", "0"], "--min-seeds"),
    ],
)
def test_bad_arguments_give_one_line(tmp_path, capsys, flags, message):
    folder = tmp_path / "none" if message == "No folder" else tmp_path
    assert benchmark_table.main(["-f", str(folder), *flags]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines


def test_a_verdict_needs_the_seeds_and_the_permutation_test_and_names_the_side_ahead():
    row = {"first": "bepal", "second": "tarmac", "seeds": (3, 3), "advantage": (2.0, 1.0, 3.0), "p": 0.10}
    assert scoring.verdict(row) == "bepal better"  # every seed ahead: p = 0.10, the least 3 + 3 allow
    assert scoring.verdict({**row, "advantage": (-2.0, -3.0, -1.0)}) == "tarmac better"
    assert scoring.verdict({**row, "p": 0.2}) == "not resolved by these seeds"  # one overlap
    assert scoring.verdict({**row, "seeds": (1, 3), "p": 0.0}) == "too few seeds to judge (< 3)"
    assert scoring.verdict(row, alpha=0.05) == "not resolved by these seeds"
    fast, slow = [18.0, 19.0, 20.0], [30.0, 31.0, 32.0]
    assert scoring.verdict({**row, "p": statistics.permutation_p_value(fast, slow)}) == "bepal better"


def test_the_evaluation_cache_keeps_each_setting_and_names_a_broken_file(runs, tmp_path):
    folder = tmp_path / "tarmac" / "pp_1"
    shutil.copytree(runs / "tarmac" / "pp_1", folder)
    (folder / "fresh_evaluations.json").unlink(missing_ok=True)
    (run,) = run_folders.find_runs([str(tmp_path)])
    said = []
    four = fresh.fresh_evaluation(run, "pp", 4, False, progress=said.append)
    fresh.fresh_evaluation(run, "pp", 8, False)
    cache = json.loads((folder / "fresh_evaluations.json").read_text())
    assert sorted(key.split("|")[2] for key in cache) == ["4", "8"]  # another episode count is not stale
    again = fresh.fresh_evaluation(run, "pp", 4, False, progress=said.append)  # from the cache
    assert again["steps_to_capture"].tolist() == four["steps_to_capture"].tolist()
    assert said == [
        f"stochastic evaluation of {folder} (4 episodes)",
        f"stochastic evaluation of {folder} (4 episodes, cached)",
    ]
    fresh.fresh_evaluation(run, "pp-moving", 4, True, progress=said.append)
    assert said[-1] == f"greedy evaluation of {folder} on pp-moving (4 episodes)"
    three_each = fresh.fresh_evaluation(run, "pp", 12, False, n_envs=4)  # games play 3 episodes each
    assert fresh.fresh_evaluation(run, "pp", 12, False, n_envs=4)["r"].tolist() == three_each["r"].tolist()
    cache = json.loads((folder / "fresh_evaluations.json").read_text())
    forged = {key: {**value, "steps_to_capture": [1.0] * len(value["steps_to_capture"])} for key, value in cache.items()}
    (folder / "fresh_evaluations.json").write_text(json.dumps(forged))  # scores the model never played
    with pytest.raises(ValueError, match=r"fresh_evaluations\.json: its pp evaluation \(sampled\) is not what .* plays"):
        fresh.fresh_evaluation(run, "pp", 8, False)
    (folder / "fresh_evaluations.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"fresh_evaluations\.json is not valid JSON"):
        fresh.fresh_evaluation(run, "pp", 4, False)
