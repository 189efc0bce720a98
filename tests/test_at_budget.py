"""Each finished run's training evaluation at a budget, as a scores.csv for two_by_two."""

import csv

import numpy as np
import yaml

from bepal_zoo.analysis import at_budget, two_by_two
from bepal_zoo.common import run_folder


def fake_run(root, label, seed, scores, steps=(100_009, 200_005, 300_001), deterministic=False, finished=True):
    folder = root / label / f"pp_{seed}"
    (folder / "pp").mkdir(parents=True)
    (folder / "pp.zip").write_bytes(b"")  # find_runs looks for the final model's file only
    (folder / "pp" / "args.yml").write_text(
        yaml.safe_dump({"algo": label.split("-")[0], "seed": seed, "deterministic_eval": deterministic})
    )
    run_folder.write_status(str(folder), timesteps=steps[-1], finished=finished)
    per_episode = np.array([[s - 1.0, s + 1.0] for s in scores])  # two episodes per evaluation, mean s
    np.savez(folder / "evaluations.npz", timesteps=np.array(steps), steps_to_capture=per_episode)
    return folder


def test_the_first_evaluation_at_or_after_the_budget_in_the_mode_it_was_played(tmp_path, capsys):
    root = tmp_path / "runs"
    fake_run(root, "tarmac-a", 1, [40.0, 38.0, 30.0])
    fake_run(root, "tarmac-a", 2, [40.0, 36.0], steps=(100_009, 200_005))
    fake_run(root, "bepal-a", 1, [39.0, 25.0, 20.0], deterministic=True)
    fake_run(root, "bepal-a", 2, [39.0, 24.0, 21.0], finished=False)  # unfinished: not on the page, not here
    out = tmp_path / "scores.csv"
    assert at_budget.main(["-f", str(root), "--steps", "200000", "-o", str(out)]) == 0
    rows = {(r["label"], r["seed"]): r for r in csv.DictReader(out.open())}
    assert sorted(rows) == [("bepal-a", "1"), ("tarmac-a", "1"), ("tarmac-a", "2")]
    assert rows["tarmac-a", "1"]["env_steps"] == "200005" and float(rows["tarmac-a", "1"]["stochastic"]) == 38.0
    assert rows["bepal-a", "1"]["stochastic"] == "" and float(rows["bepal-a", "1"]["greedy"]) == 25.0
    assert rows["bepal-a", "1"]["folder"] == "runs/bepal-a/pp_1"  # relative to the file, as benchmark_table writes it
    assert at_budget.main(["-f", str(root), "--steps", "200000", "--average", "-o", str(out)]) == 0
    rows = {(r["label"], r["seed"]): r for r in csv.DictReader(out.open())}  # the mean of the evaluations up to 200k
    assert float(rows["tarmac-a", "1"]["stochastic"]) == 39.0 and float(rows["bepal-a", "1"]["greedy"]) == 32.0
    assert rows["tarmac-a", "1"]["scoring"] == "mean of the training evaluations up to"
    budgets = two_by_two.read_budgets(str(out))  # what two_by_two's header says of these scores
    assert two_by_two.budget_phrase(budgets["tarmac-a", "pp"]) == " (mean of the training evaluations up to 200k env-steps)"
    # past seed 2's last evaluation: that run is skipped with a warning, the others keep their later scores
    assert at_budget.main(["-f", str(root), "--steps", "250000", "-o", str(out)]) == 0
    rows = {(r["label"], r["seed"]): r for r in csv.DictReader(out.open())}
    assert ("tarmac-a", "2") not in rows and float(rows["tarmac-a", "1"]["stochastic"]) == 30.0
    assert "no evaluation at or after 250,000 env-steps" in capsys.readouterr().err
    stochastic, greedy = two_by_two.read_scores(str(out)), two_by_two.read_scores(str(out), "greedy")  # as two_by_two
    assert stochastic["tarmac-a", "pp"].tolist() == [30.0] and ("bepal-a", "pp") not in stochastic
    assert greedy["bepal-a", "pp"].tolist() == [20.0] and ("tarmac-a", "pp") not in greedy


def test_a_run_without_evaluations_is_named(tmp_path, capsys):
    root = tmp_path / "runs"
    fake_run(root, "tarmac-a", 1, [40.0, 38.0, 30.0])
    (fake_run(root, "tarmac-a", 2, [40.0, 38.0, 30.0]) / "evaluations.npz").unlink()
    assert at_budget.main(["-f", str(root), "--steps", "100000", "-o", str(tmp_path / "s.csv")]) == 0
    assert "tarmac-a/pp_2: no evaluations.npz" in capsys.readouterr().err
    assert len((tmp_path / "s.csv").read_text().splitlines()) == 2  # the header and seed 1


def test_a_budget_no_run_reached_or_below_one_step_is_refused(tmp_path, capsys):
    root = tmp_path / "runs"
    fake_run(root, "tarmac-a", 1, [40.0, 38.0, 30.0])
    assert at_budget.main(["-f", str(root), "--steps", "400000", "-o", str(tmp_path / "s.csv")]) == 2
    assert "No finished run under" in capsys.readouterr().err and not (tmp_path / "s.csv").exists()
    assert at_budget.main(["-f", str(root), "--steps", "0", "-o", str(tmp_path / "s.csv")]) == 2
    assert "--steps must be >= 1 env-step, got 0" in capsys.readouterr().err
