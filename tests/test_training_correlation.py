"""Table 2 from the training logs (bepal_zoo.analysis.training_correlation), and its section of the benchmark page."""

from __future__ import annotations

import csv

import pytest

from bepal_zoo import benchmark_table
from bepal_zoo.analysis import training_correlation as tc
from bepal_zoo.train import train


def write_run(folder, env_id, rows, config=None, loss=True):
    """A run folder with a progress.csv of ``rows`` (steps, loss, score) and, optionally, its config.yml."""
    folder.mkdir(parents=True)
    metric = {"tj-hard": "success", "pp": "steps_to_capture"}[env_id]
    columns = ["time/total_timesteps", f"rollout/ep_{metric}_mean", *(["train/vector_loss"] if loss else [])]
    with open(folder / "progress.csv", "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(columns)
        writer.writerows([steps, score, *([value] if loss else [])] for steps, value, score in rows)
    if config is not None:
        (folder / env_id).mkdir()
        (folder / env_id / "config.yml").write_text("".join(f"{k}: {v}\n" for k, v in config.items()))


# the loss falls and success rises after 300 env-steps; before, under the teacher, the two move together
WARMUP = [(100, 0.50, 0.9), (200, 0.40, 0.5), (300, 0.30, 0.1)]
AFTER = [(400, 0.30, 0.10), (500, 0.20, 0.30), (600, 0.15, 0.35), (700, 0.10, 0.80)]


def test_a_falling_loss_with_rising_success_correlates_negatively_and_the_warmup_is_left_out(tmp_path):
    write_run(tmp_path / "bepal" / "tj-hard_1", "tj-hard", WARMUP + AFTER, {"teacher_prob": 1.0, "teacher_steps": 300})
    write_run(tmp_path / "bepal" / "tj-hard_2", "tj-hard", AFTER)  # no config: no teacher
    write_run(tmp_path / "tarmac" / "tj-hard_1", "tj-hard", AFTER, loss=False)  # logs no belief loss
    results = tc.correlations(tc.find_logged_runs([str(tmp_path)]))
    assert [(r.label, r.rows) for r in results] == [("bepal", 4), ("bepal", 4)]  # the warm-up's 3 rows dropped
    assert all(r.spearman == pytest.approx(-1.0) for r in results)
    assert all(-1.0 < r.pearson < -0.9 for r in results)
    # with the warm-up's rows the correlation would be weaker: they prove the filter, not a constant
    assert tc.pearson([r[1] for r in WARMUP + AFTER], [r[2] for r in WARMUP + AFTER]) > -0.5


def test_steps_to_capture_correlates_positively_and_the_table_gives_the_paper_beside(tmp_path):
    rows = [(s, loss, 40 * score) for s, loss, score in AFTER]  # fewer steps (better) as the loss falls
    write_run(tmp_path / "bepal" / "pp_1", "pp", [(s, loss, 40 - v) for s, loss, v in rows])
    write_run(tmp_path / "bepal" / "tj-hard_1", "tj-hard", AFTER)
    results = tc.main(["-f", str(tmp_path), "-o", str(tmp_path / "out" / "table2.md")])
    by_env = {r.env: r for r in results}
    assert by_env["pp"].spearman == pytest.approx(1.0) and by_env["tj-hard"].spearman == pytest.approx(-1.0)
    table = (tmp_path / "out" / "table2.md").read_text()
    assert "| bepal | tj-hard | 1 | 4 | -0.9" in table and "| -0.25 | -0.54 |" in table  # the paper's Table 2
    assert "| bepal | pp | 1 | 4 | +0.9" in table
    with open(tmp_path / "out" / "table2.csv") as file:
        assert sorted(r["env"] for r in csv.DictReader(file)) == ["pp", "tj-hard"]


def test_a_teacher_throughout_leaves_nothing_and_the_command_says_so(tmp_path, capsys):
    write_run(tmp_path / "bepal" / "tj-hard_1", "tj-hard", WARMUP + AFTER, {"teacher_prob": 0.5})
    assert tc.warmup_end(str(tmp_path / "bepal" / "tj-hard_1"), "tj-hard") == float("inf")
    with pytest.raises(SystemExit) as exit_info:
        tc.run_command(lambda: tc.main(["-f", str(tmp_path)]))
    assert exit_info.value.code == 2
    assert "No run under" in capsys.readouterr().err


def test_the_benchmark_page_has_the_table2_section_for_runs_with_beliefs(tmp_path):
    root = tmp_path / "runs"
    common = ["--env", "pp", "-n", "1600", "--eval-freq", "1600", "--eval-episodes", "2", "--verbose", "0"]
    # 320 env-steps per update: 5 updates, 3 logged beside a rollout (SB3 logs an update with the next rollout)
    common += ["--num-threads", "1", "--hyperparams", "n_envs:8", "batch_size:4"]
    for algo in ("bepal", "tarmac"):
        train(["--algo", algo, *common, "--seed", "1", "--run-folder", str(root / algo / "pp_1")])
    page = tmp_path / "benchmark.md"
    assert benchmark_table.main(["-f", str(root), "-o", str(page), "--n-episodes", "4", "--reps", "200"]) == 0
    section = page.read_text().split("## Belief error against performance over training")[1]
    assert "| bepal | pp | 1 | 3 |" in section and "| tarmac |" not in section
    with open(tmp_path / "table2.csv") as file:
        assert [(r["label"], r["updates"]) for r in csv.DictReader(file)] == [("bepal", "3")]
