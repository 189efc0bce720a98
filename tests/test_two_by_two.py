"""The 2x2 of run labels (two methods under two settings) from a benchmark page's scores.csv."""

import csv

import pytest

from bepal_zoo.analysis import two_by_two

SCORES = {  # steps to capture per seed: the baseline fails under setting 1, the treatment gains under both
    "tarmac-a": [36.0, 38.0, 37.0],
    "bepal-a": [21.0, 22.0, 23.0],
    "tarmac-b": [21.0, 22.0, 23.0],
    "bepal-b": [20.0, 21.0, 22.0],
}


def write_scores(path, scores):
    with open(path, "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["label", "algo", "env", "seed", "env_steps", "stochastic", "greedy", "folder"])
        for label, values in scores.items():
            for seed, value in enumerate(values, 1):
                writer.writerow([label, label.split("-")[0], "pp", seed, 5_000_000, value, value - 1.0, "runs"])


def test_effects_and_interaction_are_signed_so_that_positive_favours_the_first(tmp_path, capsys):
    path = tmp_path / "scores.csv"
    write_scores(path, SCORES)
    cells = ["tarmac-a", "bepal-a", "tarmac-b", "bepal-b"]
    argv = [str(path), "--cells", *cells, "--rows", "TarMAC", "BEPAL", "--columns", "authors", "ours", "--reps", "300"]
    assert two_by_two.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "| pp: steps_to_capture, IQM [95 % CI] | authors | ours | ours vs authors |"
    tarmac, bepal, effect = lines[2].split(" | "), lines[3].split(" | "), lines[4].split(" | ")
    assert tarmac[1].startswith("`tarmac-a`: 37.00 [") and tarmac[3].startswith("15.00 [")  # 37 -> 22 steps
    assert bepal[3].startswith("1.00 [")  # 22 -> 21
    assert effect[1].startswith("15.00 [") and "P = 1.00 [1.00, 1.00]" in effect[1]  # BEPAL vs TarMAC, authors
    assert effect[2].startswith("1.00 [")  # under ours
    assert effect[3].startswith("interaction: -14.00 [")  # the treatment gains 14 steps less under ours
    point, low, high = two_by_two.interaction_interval([SCORES[c] for c in cells], False, reps=300)
    assert point == pytest.approx(-14.0) and low <= point <= high


def test_a_missing_label_or_file_is_one_line_naming_it(tmp_path, capsys):
    path = tmp_path / "scores.csv"
    write_scores(path, SCORES)
    assert two_by_two.main([str(path), "--cells", "tarmac-a", "bepal-a", "tarmac-b", "bepal-c"]) == 2
    error = capsys.readouterr().err
    assert "bepal-c" in error and "bepal-b on pp" in error and len(error.strip().splitlines()) == 1
    assert two_by_two.main([str(tmp_path / "none.csv"), "--cells", "a", "b", "c", "d"]) == 2
    assert "none.csv" in capsys.readouterr().err
    assert two_by_two.main([str(path), "--cells", "tarmac-a", "bepal-a", "tarmac-b", "bepal-b", "--envs", "tj-easy"]) == 2
    assert "'tarmac-a'" in capsys.readouterr().err
