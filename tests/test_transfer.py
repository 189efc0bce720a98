"""bepal_zoo.analysis.transfer on tiny real training runs: Table 3's layout, its values, and mismatched observations."""

import csv

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import make_vec_env
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.evaluation import evaluate_team_policy
from bepal_zoo.runs import find_run
from bepal_zoo.train import train
from bepal_zoo.analysis.transfer import transfer

th.set_num_threads(1)

TINY = ["-n", "640", "--eval-freq", "-1", "--verbose", "0", "--num-threads", "1"]


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """bepal/pp_1 and tarmac/pp_1 (compact observations), ic3net-encoded tarmac/pp_2."""
    folder = str(tmp_path_factory.mktemp("zoo"))
    for algo, hyperparams in [("bepal", []), ("tarmac", []), ("tarmac", ["env_kwargs:{obs_encoding: ic3net}"])]:
        train(["--algo", algo, "--env", "pp", *TINY, "-f", folder, "--hyperparams", "n_envs:8", *hyperparams])
    return folder


def independent(root, algo, env_id, seed, n_envs, n_episodes, **kwargs):
    """evaluate_team_policy of run ``algo/pp_1``'s final model on ``env_id`` (with ``kwargs``), seeded as transfer seeds."""
    model = BEPAL.load(f"{find_run(root, algo, 'pp', 1)}/pp.zip")
    env = make_vec_env(env_id, n_envs, seed=seed, **kwargs)
    set_random_seed(seed)
    return evaluate_team_policy(model.policy, env, n_episodes)


def test_transfer_table_matches_independent_evaluations(root, tmp_path, capsys):
    output = tmp_path / "out" / "table.md"
    argv = ["--algo", "bepal", "--algo", "tarmac", "--train-env", "pp", "--eval-envs", "pp", "pp-large", "-f", root]
    scores = transfer([*argv, "--exp-id", "1", "--n-episodes", "12", "--n-envs", "6", "--seed", "3", "-o", str(output)])
    out = capsys.readouterr().out
    assert list(scores) == ["bepal", "tarmac"] and all(list(cells) == ["pp", "pp-large"] for cells in scores.values())
    for algo, cells in scores.items():
        # pp-large keeps the run's vision (pp's 1; pp-large's own is 2), so the 12x12 model plays 20x20
        for env_id, kwargs in [("pp", {}), ("pp-large", {"vision": 1})]:
            expected = independent(root, algo, env_id, 3, 6, 12, **kwargs)
            assert set(cells[env_id]) == {"r", "l", "success", "steps_to_capture"} and len(cells[env_id]["r"]) == 12
            for key, values in expected.items():
                np.testing.assert_array_equal(cells[env_id][key], values, err_msg=f"{algo} on {env_id}: {key}")
        assert np.ptp(cells["pp"]["r"]) > 0  # the returns vary, so equal arrays mean the same episodes
        assert cells["pp-large"]["l"].max() == 80  # pp-large's own max_steps
    lines = output.read_text().splitlines()
    assert lines[0] == "| trained on pp | pp: steps_to_capture | pp-large: steps_to_capture |"
    for line, (algo, label) in zip(lines[2:4], [("bepal", "BEPAL-Broadcast"), ("tarmac", "TarMAC")], strict=True):
        values = [scores[algo][env_id]["steps_to_capture"] for env_id in ("pp", "pp-large")]
        cells = [f"{v.mean():.2f} ± {v.std():.2f}" for v in values]
        assert line == f"| {label} ({algo}) trained on pp | {cells[0]} | {cells[1]} |"
    assert len(lines) == 6 and "\n".join(lines[:4]) in out
    with open(tmp_path / "out" / "table.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert [(row["algo"], row["eval_env"]) for row in rows] == [(a, e) for a in scores for e in ("pp", "pp-large")]
    for row in rows:
        values = scores[row["algo"]][row["eval_env"]]["steps_to_capture"]
        assert float(row["mean"]) == pytest.approx(values.mean(), abs=1e-6) and int(row["episodes"]) == 12


def test_transfer_names_both_sizes_when_observations_differ(root, tmp_path):
    """ic3net observations grow with the grid (D^2 + N + 4 per cell): the 12x12 model cannot read 20x20's."""
    argv = ["--algo", "tarmac", "--train-env", "pp", "-f", root, "--exp-id", "2", "--n-episodes", "2", "--n-envs", "2"]
    sizes = r"5 agents x 1377 dims, but pp-large \(vision 1, obs_encoding 'ic3net'\) gives 5 agents x 3681 dims"
    with pytest.raises(ValueError, match=sizes):
        transfer([*argv, "--eval-envs", "pp", "pp-large", "-o", str(tmp_path / "t.md")])
    assert not (tmp_path / "t.md").exists()  # checked before anything is played
    assert len(transfer([*argv, "--eval-envs", "pp"])["tarmac"]["pp"]["r"]) == 2  # its own env keeps its encoding
