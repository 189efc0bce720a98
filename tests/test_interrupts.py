"""Runs that are never misread: an interrupt checkpoints and says so, a resume rolls the best model back with
the evaluations, a damaged checkpoint falls back to the one before it, a missing curve is refused."""

import json
import os
import random
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest

from bepal_zoo.common import run_folder
from test_campaign import wait_for

TINY = ["--hyperparams", "n_envs:8", "batch_size:4", "--num-threads", "1", "--verbose", "0", "--eval-episodes", "8"]


def train_command(folder, *extra, n=3200, save_freq=640, eval_freq=640):
    return [
        sys.executable, "-m", "bepal_zoo.train", "--algo", "tarmac", "--env", "pp", "--seed", "3", "-n", str(n),
        "--save-freq", str(save_freq), "--eval-freq", str(eval_freq), *TINY, *(["--run-folder", folder] if folder else []),
        *extra,
    ]  # fmt: skip


def interrupt_after_first_checkpoint(command, folder, signum, cwd=None, preexec_fn=None):
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd, preexec_fn=preexec_fn
    )
    wait_for(lambda: run_folder.latest_checkpoint(folder) is not None)
    process.send_signal(signum)
    out, err = process.communicate(timeout=120)
    return process.returncode, out, err


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_an_interrupted_run_folder_checkpoints_stays_unfinished_says_so_and_continues(tmp_path, signum):
    folder = str(tmp_path / "run")
    code, _, err = interrupt_after_first_checkpoint(train_command(folder), folder, signum)
    assert code == 128 + signum
    status = run_folder.read_status(folder)
    assert status["finished"] is False and status["timesteps"] < 3200
    assert run_folder.latest_checkpoint(folder)[0] == status["timesteps"]  # nothing trained since is lost
    (line,) = [line for line in err.splitlines() if line.strip()]
    assert line.startswith(f"Interrupted at {status['timesteps']:,} of 3,200 env-steps: checkpoint ")
    assert "the same command continues the run" in line
    assert subprocess.run(train_command(folder), capture_output=True, timeout=300).returncode == 0
    assert list(np.load(os.path.join(folder, "evaluations.npz"))["timesteps"]) == list(range(640, 3201, 640))
    assert run_folder.read_status(folder)["finished"] is True


def test_ctrl_c_checkpoints_a_run_started_in_the_background(tmp_path):
    """``cmd &`` starts a process with SIGINT ignored (and a campaign driver started so passes that on to its
    runs, which it stops with SIGINT): the run still checkpoints and stops."""
    folder = str(tmp_path / "run")
    ignore_sigint = lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)  # noqa: E731
    command = train_command(folder, n=64000)
    code, _, _ = interrupt_after_first_checkpoint(command, folder, signal.SIGINT, preexec_fn=ignore_sigint)
    assert code == 130
    status = run_folder.read_status(folder)
    assert status["finished"] is False and run_folder.latest_checkpoint(folder)[0] == status["timesteps"]


def test_an_interrupted_run_with_checkpoints_but_no_run_folder_is_not_finished(tmp_path):
    """``--save-freq`` without ``--run-folder``: the checkpoint is kept, the status says unfinished, no final model."""
    command = train_command(None, "-f", str(tmp_path / "logs"))
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = str(tmp_path / "logs" / "tarmac" / "pp_1")
    wait_for(lambda: run_folder.latest_checkpoint(run) is not None)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130
    assert run_folder.read_status(run)["finished"] is False
    assert not os.path.exists(os.path.join(run, "pp.zip"))
    assert "Interrupted at " in err and "continue it with -i " in err


def test_an_interrupted_plain_run_saves_its_model_and_says_it_is_unfinished(tmp_path):
    command = train_command(None, "-f", str(tmp_path / "logs"), save_freq=0, eval_freq=0, n=200_000)
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = tmp_path / "logs" / "tarmac" / "pp_1"
    wait_for(lambda: (run / "progress.csv").is_file() and (run / "progress.csv").stat().st_size > 0)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 143
    assert "Interrupted at " in err and "the unfinished model is saved to" in err and (run / "pp.zip").is_file()
    assert run_folder.read_status(str(run))["finished"] is False  # the page does not score it as finished


def fake_model(path, steps):
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps({"num_timesteps": steps}))


def test_a_resume_puts_back_the_best_model_of_its_checkpoint(tmp_path):
    folder = str(tmp_path)
    checkpoint = os.path.join(folder, "rl_model_1280_steps.zip")
    fake_model(checkpoint, 1280)
    best = os.path.join(folder, "best_model.zip")
    fake_model(best, 640)
    run_folder.snapshot_best(folder, checkpoint)
    fake_model(os.path.join(folder, "new.zip"), 1920)
    os.replace(os.path.join(folder, "new.zip"), best)  # a better model after the checkpoint, then a kill
    assert run_folder.model_timesteps(best) == 1920
    assert run_folder.roll_back_best(folder, (1280, checkpoint)) is None
    assert run_folder.model_timesteps(best) == 640  # the best of the evaluations the resume keeps
    os.remove(run_folder.best_snapshot(checkpoint))  # a folder from before snapshots: a later best is dropped
    fake_model(best, 1920)
    assert "removed" in run_folder.roll_back_best(folder, (1280, checkpoint)) and not os.path.exists(best)


def best_model_matches_the_evaluations(folder):
    """The best model is the one of the run's best recorded evaluation (the first of equal ones)."""
    evaluations = np.load(os.path.join(folder, "evaluations.npz"))
    means = evaluations["results"].mean(axis=1)
    return (
        run_folder.model_timesteps(os.path.join(folder, "best_model.zip")) == evaluations["timesteps"][int(np.argmax(means))]
    )


def test_kill_9_at_random_moments_leaves_the_best_model_of_the_recorded_best(tmp_path):
    folder = str(tmp_path / "run")
    command = train_command(folder, n=6400, save_freq=1280)
    rng = random.Random(0)
    for _ in range(3):
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_for(lambda p=process: run_folder.read_status(folder).get("pid") == p.pid or p.poll() is not None)
        time.sleep(rng.uniform(2.0, 8.0))
        process.kill()
        process.wait()
    assert subprocess.run(command, capture_output=True, timeout=300).returncode == 0
    assert best_model_matches_the_evaluations(folder)
    assert list(np.load(os.path.join(folder, "evaluations.npz"))["timesteps"]) == list(range(640, 6401, 640))


def test_a_damaged_latest_checkpoint_falls_back_to_the_one_before_it(tmp_path):
    folder = str(tmp_path / "run")
    command = train_command(folder, n=3200)
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for(lambda: len(run_folder.checkpoints(folder)) >= 2)
    process.kill()
    process.wait()
    steps, latest = run_folder.latest_checkpoint(folder)
    with open(latest, "r+b") as file:  # cut short, as a full disk or a lost node leaves a copy
        file.truncate(os.path.getsize(latest) // 2)
    again = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"rl_model_{steps}_steps.zip damaged (renamed *.damaged); continuing from " in again.stdout
    assert os.path.isfile(latest + ".damaged")
    assert list(np.load(os.path.join(folder, "evaluations.npz"))["timesteps"]) == list(range(640, 3201, 640))


def test_a_resume_without_its_curve_or_any_whole_checkpoint_is_refused_in_one_line(tmp_path):
    folder = str(tmp_path / "run")
    command = train_command(folder, n=3200)
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for(lambda: run_folder.latest_checkpoint(folder) is not None and run_folder.latest_checkpoint(folder)[0] >= 640)
    process.kill()
    process.wait()
    os.rename(os.path.join(folder, "evaluations.npz"), os.path.join(folder, "kept.npz"))
    refused = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1
    assert "no evaluations.npz" in refused.stderr and "restore the file" in refused.stderr
    os.rename(os.path.join(folder, "kept.npz"), os.path.join(folder, "evaluations.npz"))
    for _, path in run_folder.checkpoints(folder):
        with open(path, "wb") as file:
            file.write(b"not a zip")
    refused = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1
    assert "every checkpoint is damaged" in refused.stderr


def test_an_interrupted_study_stops_in_one_line_and_keeps_its_trials(tmp_path):
    import optuna

    from bepal_zoo.study_storage import make_storage

    storage = str(tmp_path / "study.log")
    command = [sys.executable, "-m", "bepal_zoo.train", "--algo", "tarmac", "--env", "pp", "-optimize", "--n-trials", "20"]
    command += ["-n", "3200", "--n-evaluations", "2", "--storage", storage, "--study-name", "s", "-f", str(tmp_path), *TINY]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def trials():
        if not os.path.exists(storage):
            return []
        return optuna.load_study(study_name="s", storage=make_storage(storage)).trials

    wait_for(lambda: any(t.state == optuna.trial.TrialState.COMPLETE for t in trials()), timeout=300)
    wait_for(lambda: trials()[-1].state == optuna.trial.TrialState.RUNNING, timeout=120)  # in the middle of one
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith("Interrupted: study s stopped with ") and storage in err
    states = [t.state for t in trials()]
    assert states[-1] == optuna.trial.TrialState.FAIL and trials()[-1].user_attrs["interrupted"]
    assert optuna.trial.TrialState.COMPLETE in states  # what finished is kept
