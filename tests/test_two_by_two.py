"""The 2x2 of run labels (two methods under two settings) from a benchmark page's scores.csv."""

import csv

import numpy as np
import pytest

from bepal_zoo.analysis import statistics, two_by_two

SCORES = {  # steps to capture per seed: the baseline fails under setting 1, the treatment gains under both
    "tarmac-a": [36.0, 38.0, 37.0],
    "bepal-a": [21.0, 22.0, 23.0],
    "tarmac-b": [21.0, 22.0, 23.0],
    "bepal-b": [20.0, 21.5, 22.0],
}
CELLS = ["tarmac-a", "bepal-a", "tarmac-b", "bepal-b"]


def write_scores(path, scores, env="pp"):
    with open(path, "a", newline="") as file:
        writer = csv.writer(file)
        if file.tell() == 0:
            writer.writerow(["label", "algo", "env", "seed", "env_steps", "stochastic", "greedy", "folder"])
        for label, values in scores.items():
            for seed, value in enumerate(values, 1):
                writer.writerow([label, label.split("-")[0], env, seed, 5_000_000, value, value - 1.0, "runs"])


def effect(first, second, reps):  # what the table must print for "first vs second" (lower is better)
    x, y = np.array(SCORES[first]), np.array(SCORES[second])
    advantage = statistics.format_interval(statistics.advantage_interval(x, y, False, reps), 2)
    improvement = statistics.format_interval(statistics.probability_of_improvement(x, y, False, reps), 2)
    return f"{advantage}, P = {improvement}, p = {statistics.permutation_p_value(x, y):.2f}"


def test_effects_and_interaction_are_signed_so_that_positive_favours_the_first(tmp_path, capsys):
    path = tmp_path / "scores.csv"
    write_scores(path, SCORES)
    argv = [str(path), "--cells", *CELLS, "--rows", "TarMAC", "BEPAL", "--columns", "authors", "ours", "--reps", "300"]
    assert two_by_two.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "| pp: steps_to_capture at 5M env-steps, mean [95 % CI] | authors | ours | ours vs authors |"
    tarmac, bepal, treatment = lines[2].split(" | "), lines[3].split(" | "), lines[4].split(" | ")
    assert tarmac[1].startswith("`tarmac-a`: 37.00 [36.00, 38.00] (3 seeds)")
    assert tarmac[3].rstrip(" |") == effect("tarmac-b", "tarmac-a", 300)  # 37 -> 22 steps: 15.00 [...]
    assert bepal[3].rstrip(" |") == effect("bepal-b", "bepal-a", 300)
    assert treatment[1] == effect("bepal-a", "tarmac-a", 300) and treatment[1].startswith("15.00 [")
    assert treatment[2] == effect("bepal-b", "tarmac-b", 300)
    point, low, high = two_by_two.interaction_interval([SCORES[c] for c in CELLS], False, reps=300)
    assert point == pytest.approx((22.0 - 21.1667) - 15.0, abs=1e-3) and low < point < high
    assert treatment[3] == f"interaction: {statistics.format_interval((point, low, high), 2)} |"


def test_greedy_scores_an_output_file_and_every_env_with_the_four_cells(tmp_path):
    path, out = tmp_path / "scores.csv", tmp_path / "2x2.md"
    write_scores(path, SCORES, "pp")
    write_scores(path, SCORES, "pp-moving")
    write_scores(path, {"tarmac-a": [30.0, 31.0]}, "pp-obstacles")  # one cell only: no table
    assert two_by_two.main([str(path), "--cells", *CELLS, "--mode", "greedy", "--reps", "200", "-o", str(out)]) == 0
    text = out.read_text()
    assert "| pp: " in text and "| pp-moving: " in text and "pp-obstacles" not in text
    assert "`tarmac-a`: 36.00 [" in text  # greedy = stochastic - 1 here
    assert "| first setting | second setting |" in text  # default column names


def test_bad_input_is_one_line_naming_it(tmp_path, capsys):
    path = tmp_path / "scores.csv"
    write_scores(path, SCORES)

    def error(argv):
        assert two_by_two.main(argv) == 2
        message = capsys.readouterr().err
        assert len(message.strip().splitlines()) == 1
        return message

    assert "bepal-c" in error([str(path), "--cells", "tarmac-a", "bepal-a", "tarmac-b", "bepal-c"])
    assert "none.csv" in error([str(tmp_path / "none.csv"), "--cells", "a", "b", "c", "d"])
    assert "four different labels" in error([str(path), "--cells", "a", "a", "b", "c"])
    assert "'tarmac-a'" in error([str(path), "--cells", *CELLS, "--envs", "tj-easy"])
    bare = tmp_path / "bare.csv"
    bare.write_text("label,env,stochastic\ntarmac-a,pp,oops\n")
    assert "line 2 (tarmac-a on pp): stochastic 'oops' is not a number" in error([str(bare), "--cells", *CELLS])
    assert "has no column greedy" in error([str(bare), "--cells", *CELLS, "--mode", "greedy"])
    bare.write_text("label,env,stochastic,greedy\ntarmac-a,pp,,\n")  # a broken row: no score in either mode
    assert "stochastic '' is not a number" in error([str(bare), "--cells", *CELLS])
    bare.write_text("label,env,stochastic\ntarmac-a,pp,nan\n")
    assert "must be a non-empty list of finite numbers" in error([str(bare), "--cells", *CELLS])


def test_the_header_names_the_budget_of_the_scores(tmp_path, capsys):
    path = tmp_path / "scores.csv"
    write_scores(path, SCORES)  # every run at 5,000,000 env-steps
    assert two_by_two.main([str(path), "--cells", *CELLS, "--reps", "100"]) == 0
    assert capsys.readouterr().out.startswith("| pp: steps_to_capture at 5M env-steps, mean [95 % CI] |")
    assert two_by_two.main([str(path), "--cells", *CELLS, "--reps", "100", "--title", "Fresh scores."]) == 0
    assert capsys.readouterr().out.startswith("Fresh scores.\n\n| pp: steps_to_capture at 5M")
    assert two_by_two.budget_phrase([(1_000_012, "at"), (2_000_005, "at"), (1_000_012, "at")]) == " at 1M/2M env-steps"
    up_to = "mean of the training evaluations up to"
    assert two_by_two.budget_phrase([(400_010, up_to)]) == f" ({up_to} 400k env-steps)"
    assert two_by_two.budget_phrase([]) == ""


def test_a_cell_with_too_few_seeds_gives_no_effects_of_its_own(tmp_path, capsys):
    path = tmp_path / "scores.csv"
    write_scores(path, {**SCORES, "bepal-b": [20.0]})
    assert two_by_two.main([str(path), "--cells", *CELLS, "--reps", "200"]) == 0
    tarmac, bepal, versus = capsys.readouterr().out.splitlines()[2:5]
    assert "`bepal-b`: 20.00 [-, -] (1 seed)" in bepal and bepal.endswith("| too few seeds (< 3) |")
    assert versus.endswith("| too few seeds (< 3) | interaction: too few seeds |")
    # the effects between cells that have their seeds are still given
    assert tarmac.endswith(f"| {effect('tarmac-b', 'tarmac-a', 200)} |")
    assert f"| {effect('bepal-a', 'tarmac-a', 200)} |" in versus
