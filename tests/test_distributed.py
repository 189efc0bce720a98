"""Data-parallel training: two torchrun workers on loopback run the real ``bepal_zoo.train`` CLI."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import optuna
import pytest
import torch as th

from bepal_zoo import BEPAL
from bepal_zoo.common import distributed
from bepal_zoo.train import train

# Each worker saves its policy's parameters before and after training (and its rollout observations), so the
# test can compare the workers; everything else is the CLI.
WORKER = textwrap.dedent(
    """
    import sys
    import torch as th
    from bepal_zoo import exp_manager, train
    from bepal_zoo.common import distributed

    out = sys.argv.pop(1)
    learn = exp_manager.ExperimentManager.learn

    def recording_learn(self, model, callbacks=None):
        rank = distributed.rank()
        th.save({k: v.clone() for k, v in model.policy.state_dict().items()}, f"{out}/start_{rank}.pt")
        learn(self, model, callbacks)
        th.save(model.policy.state_dict(), f"{out}/end_{rank}.pt")
        th.save(th.as_tensor(model.rollout_buffer.observations), f"{out}/obs_{rank}.pt")
        th.save(model.num_timesteps, f"{out}/steps_{rank}.pt")

    exp_manager.ExperimentManager.learn = recording_learn
    train.train(sys.argv[1:])
    """
)


def launch(tmp_path, name, *argv, workers=2):
    """``torchrun --nproc-per-node 2 worker.py ...``; returns the folder of the recorded tensors."""
    script, out = tmp_path / "worker.py", tmp_path / name
    script.write_text(WORKER)
    out.mkdir()
    command = [
        sys.executable, "-m", "torch.distributed.run", f"--nproc-per-node={workers}",
        "--master-addr=127.0.0.1", f"--master-port={distributed.free_local_port()}",
        str(script), str(out), *argv,
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return out


def load(out, name):
    return th.load(out / name, weights_only=False)


PP = ["--algo", "bepal", "--env", "pp", "--verbose", "0", "--num-threads", "1", "--hyperparams", "n_envs:8"]


def same_parameters(a, b):
    return all(th.equal(a[k], b[k]) for k in a)


def test_two_workers_hold_identical_parameters_and_only_rank_0_writes(tmp_path):
    logs = tmp_path / "logs"
    argv = [*PP, "batch_size:4", "n_epochs:2", "clip_range:0.2", "-n", "1280", "--seed", "3"]
    argv += ["--eval-freq", "640", "--eval-episodes", "4", "--save-freq", "640"]
    out = launch(tmp_path, "run", *argv, "-f", str(logs))
    start, end = load(out, "start_0.pt"), load(out, "end_0.pt")
    assert same_parameters(start, load(out, "start_1.pt"))  # both start from rank 0's initialisation
    assert same_parameters(end, load(out, "end_1.pt"))  # identical after every averaged update
    assert not same_parameters(start, end)  # and training moved them
    # each worker stepped its own 4 games (distinct seeds), and the step count is global: 2 x 4 games x 40 steps
    assert not th.equal(load(out, "obs_0.pt"), load(out, "obs_1.pt"))
    assert load(out, "steps_0.pt") == load(out, "steps_1.pt") == 1280
    # rank 0 alone wrote one run folder, with its evaluations and checkpoints at global step counts
    assert os.listdir(logs / "bepal") == ["pp_1"]
    files = set(os.listdir(logs / "bepal" / "pp_1"))
    assert {"pp.zip", "evaluations.npz", "progress.csv", "rl_model_640_steps.zip", "rl_model_1280_steps.zip"} <= files
    assert list(np.load(logs / "bepal" / "pp_1" / "evaluations.npz")["timesteps"]) == [640, 1280]
    saved = BEPAL.load(logs / "bepal" / "pp_1" / "pp.zip")
    assert saved.num_timesteps == 1280 and saved.n_envs == 4

    # the same seed gives the same run; resuming (-i) continues the global step count on both workers
    again = launch(tmp_path, "again", *argv, "-f", str(tmp_path / "logs_again"))
    assert same_parameters(end, load(again, "end_0.pt"))
    resumed = launch(tmp_path, "resumed", *PP, "-n", "640", "--seed", "3", "-f", str(logs), "--eval-freq", "-1",
                     "-i", str(logs / "bepal" / "pp_1" / "pp.zip"))  # fmt: skip
    assert load(resumed, "steps_0.pt") == load(resumed, "steps_1.pt") == 1280 + 640
    assert same_parameters(load(resumed, "start_0.pt"), end)
    assert same_parameters(load(resumed, "end_0.pt"), load(resumed, "end_1.pt"))


def test_a_trial_uses_both_workers(tmp_path):
    storage = str(tmp_path / "study.log")
    argv = [*PP, "-n", "640", "-optimize", "--n-trials", "2", "--n-evaluations", "1", "--eval-episodes", "4"]
    launch(tmp_path, "tuning", *argv, "--storage", storage, "--study-name", "dp", "--seed", "0", "-f", str(tmp_path / "logs"))
    study = optuna.load_study(study_name="dp", storage=optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(storage)))  # fmt: skip
    # rank 0 ran two trials with the other worker following: two trials in the study, not four
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.COMPLETE] * 2


def test_single_process_counts_and_splits_as_one_worker(tmp_path):
    assert distributed.world_size() == 1 and distributed.is_main_process()
    assert distributed.worker_seed(5) == 5 and distributed.split_over_workers(6, "n_envs") == 6
    folder = train([*PP, "-n", "640", "--seed", "0", "--eval-freq", "-1", "-f", str(tmp_path)])
    assert BEPAL.load(os.path.join(folder, "pp.zip")).num_timesteps == 640


def test_uneven_splits_name_the_setting(monkeypatch):
    monkeypatch.setattr(distributed, "world_size", lambda: 3)
    with pytest.raises(ValueError, match="n_envs=8 does not split over 3 workers"):
        distributed.split_over_workers(8, "n_envs")
