"""Damaged run folders, hostile files and values that used to fail late: each is one line naming the file or
value and what to do, or a safe outcome (a resume that recovers, a run that is skipped), never a traceback."""

from __future__ import annotations

import io
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest
import yaml

from bepal_zoo import train as train_module
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.campaign_plan import read_plan
from bepal_zoo.common import run_folder
from bepal_zoo.common.safe_load import read_data
from bepal_zoo.enjoy import enjoy
from bepal_zoo.runs import find_runs, run_env_kwargs
from bepal_zoo.train import SettingsError, train

TINY = ["--seed", "1", "--num-threads", "1", "--verbose", "0", "--eval-episodes", "4"]
TINY += ["--hyperparams", "n_envs:4", "batch_size:4"]


def tiny_run(folder, n=960, *extra):
    steps = ["-n", str(n), "--eval-freq", "320", "--save-freq", "320", "--run-folder", str(folder)]
    return train(["--algo", "tarmac", "--env", "pp", *steps, *TINY, *extra])


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished resumable run (checkpoints at 320, 640, 960) to copy and damage."""
    folder = tmp_path_factory.mktemp("runs") / "tarmac" / "pp_1"
    tiny_run(folder)
    return folder


def damaged_copy(finished, tmp_path, n=None):
    """A copy of the run, unfinished again (as if it had been killed after its 960 checkpoint)."""
    folder = tmp_path / "tarmac" / "pp_1"
    shutil.copytree(finished, folder)
    os.remove(folder / "pp.zip")
    status = json.loads((folder / "status.json").read_text())
    (folder / "status.json").write_text(json.dumps({**status, "finished": False}))
    return folder


def test_a_resume_with_a_cut_short_log_row_continues(finished, tmp_path):
    folder = damaged_copy(finished, tmp_path)
    with open(folder / "progress.csv", "a") as file:
        file.write("1,2\n")  # the row a kill cut short
    tiny_run(folder, 1280)
    rows = (folder / "progress.csv").read_text().splitlines()
    assert all(len(row.split(",")) == len(rows[0].split(",")) for row in rows)


def test_a_resume_without_its_settings_record_is_refused_and_without_its_log_said(finished, tmp_path, capsys):
    folder = damaged_copy(finished, tmp_path)
    os.remove(folder / "pp" / "config.yml")
    with pytest.raises(SettingsError, match=r"has a checkpoint at 960 env-steps but no .*config.yml: the settings"):
        tiny_run(folder, 1280, "ent_coef:0.5")
    folder = damaged_copy(finished, tmp_path / "b")
    os.remove(folder / "progress.csv")
    tiny_run(folder, 1280)
    assert "no progress.csv; its training log starts again at 960 env-steps" in capsys.readouterr().out


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda path: path.write_bytes(path.read_bytes()[:700]), "evaluations.npz cannot be read"),
        (lambda path: path.write_text("not an array file"), "evaluations.npz cannot be read"),
        (lambda path: np.savez(path, results=np.zeros((1, 2))), "it has no 'timesteps' array"),
    ],
)
def test_a_damaged_curve_is_one_line_naming_it(finished, tmp_path, damage, message):
    folder = damaged_copy(finished, tmp_path)
    damage(folder / "evaluations.npz")
    with pytest.raises(SettingsError, match=message):
        tiny_run(folder, 1280)


def _pickled_weights(path):
    """``path`` with its policy weights replaced by a pickle that is not plain tensors."""
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members["policy.pth"] = pickle.dumps(io.StringIO("payload"))
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)


def test_a_checkpoint_whose_weights_are_a_pickle_is_passed_over_and_refused_as_a_model(finished, tmp_path, capsys):
    folder = damaged_copy(finished, tmp_path)
    _pickled_weights(folder / "rl_model_960_steps.zip")
    tiny_run(folder, 1280)
    assert "rl_model_960_steps.zip damaged (renamed *.damaged); continuing from" in capsys.readouterr().out
    bad = tmp_path / "bad.zip"
    shutil.copy(finished / "pp.zip", bad)
    _pickled_weights(bad)
    with pytest.raises(ValueError, match=r"bad.zip: its weights hold Python objects, which loading does not unpickle"):
        BEPAL.load(str(bad))


def test_model_files_of_the_wrong_shape_are_one_line(finished, tmp_path):
    def rewritten(name, data):
        path = tmp_path / name
        with zipfile.ZipFile(finished / "pp.zip") as source, zipfile.ZipFile(path, "w") as target:
            for member in source.namelist():
                target.writestr(member, data if member == "data" else source.read(member))
        return str(path)

    with pytest.raises(ValueError, match=r"its 'data' member is a JSON list, not the mapping"):
        read_data(rewritten("list.zip", b"[1, 2]"))
    with pytest.raises(ValueError, match=r"garbage.zip: its 'data' member is not JSON"):
        read_data(rewritten("garbage.zip", bytes(range(256))))


def test_a_zip_whose_header_understates_a_member_is_refused_without_inflating_it(tmp_path):
    import tracemalloc

    path = tmp_path / "lying.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("data", b"{}")
        archive.writestr("policy.pth", bytes(64 * 2**20))  # 64 MiB of zeros, a few kB compressed
    raw = bytearray(path.read_bytes())
    entry = raw.index(b"PK\x01\x02", raw.index(b"PK\x01\x02") + 4)  # the central record of policy.pth
    raw[entry + 24 : entry + 28] = (1000).to_bytes(4, "little")  # its size, as the header tells it
    path.write_bytes(bytes(raw))
    tracemalloc.start()
    with pytest.raises(ValueError, match=r"lying.zip is not a zip file \(Bad CRC-32 for file 'policy.pth'\)"):
        read_data(str(path))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 16 * 2**20, peak  # read in steps: never the 64 MiB


def test_a_model_of_another_env_with_the_same_observations_is_refused_for_i(finished, tmp_path):
    with pytest.raises(SettingsError, match=r"was trained on pp, not --env pp-moving: pass --env pp"):
        train(
            [
                "--algo",
                "tarmac",
                "--env",
                "pp-moving",
                "-n",
                "320",
                "-f",
                str(tmp_path),
                "-i",
                str(finished / "pp.zip"),
                "--env-kwargs",
                "vision:1",
                "n_obstacles:0",
                "moving_prey:false",
                *TINY,
            ]
        )


def test_run_records_that_are_not_mappings_are_one_line(finished, tmp_path):
    folder = tmp_path / "tarmac" / "pp_1"
    shutil.copytree(finished, folder)
    (folder / "pp" / "config.yml").write_text("- a list\n")
    with pytest.raises(ValueError, match=r"the run's settings .*config.yml must be a YAML mapping"):
        run_env_kwargs(str(folder), "pp")
    with pytest.raises(ValueError, match=r"config.yml must be a YAML mapping"):
        enjoy(["--algo", "tarmac", "--env", "pp", "-f", str(tmp_path), "--no-render"])
    (folder / "pp" / "config.yml").write_text((finished / "pp" / "config.yml").read_text())
    (folder / "pp" / "args.yml").write_text("[1, 2]\n")
    with pytest.raises(ValueError, match=r"the run's record .*args.yml must be a YAML mapping"):
        find_runs([str(tmp_path)])


def test_an_unreadable_status_is_no_finished_run(finished, tmp_path, capsys):
    folder = tmp_path / "tarmac" / "pp_1"
    shutil.copytree(finished, folder)
    (folder / "status.json").write_text("{garb")
    assert find_runs([str(tmp_path)]) == []
    assert "its status.json cannot be read" in capsys.readouterr().err


def test_an_evaluation_cache_of_the_wrong_shape_is_one_line(finished, tmp_path):
    from bepal_zoo.analysis.fresh_evaluation import fresh_evaluation

    folder = tmp_path / "tarmac" / "pp_1"
    shutil.copytree(finished, folder)
    (folder / "fresh_evaluations.json").write_text("[1, 2]")
    (run,) = find_runs([str(tmp_path)])
    with pytest.raises(ValueError, match=r"fresh_evaluations.json is not an evaluation cache"):
        fresh_evaluation(run, "pp", 4, False)


# ------------------------------------------------------------------------------------------ settings
@pytest.mark.parametrize(
    "flags, message",
    [
        (["--hyperparams", "teacher_prob:{sigmoid: [0.5, 0]}"], "Bad schedule for teacher_prob"),
        (["--hyperparams", "learning_rate:{step: [1, 2, 3]}"], "Bad schedule for learning_rate"),
        (["--hyperparams", "policy_kwargs:{hidden_size: [1"], "its value is not YAML"),
        (["--hyperparams", "n_envs:!!python/object/apply:os.system [echo]"], "its value is not YAML"),
        (["--hyperparams", "curriculum:{vision: [0, 2, 0.5]}"], "curriculum vision (moves through fractional values)"),
        (["--hyperparams", "curriculum:{nosuch: [0, 2, 0.5]}"], "curriculum nosuch"),
        (["--hyperparams", "curriculum:{vision: abc}"], "curriculum vision: expected [start, end, fraction] numbers"),
        (["--eval-env-kwargs", "vision:2"], "the model reads (5, 38)"),
        (["-optimize", "--hyperparams", "curriculum:{vision: [0, 2, 0.5]}"], "curriculum vision"),
        (["-optimize", "--n-jobs", "0"], "argument --n-jobs: 0 is not >= 1"),
        (["-optimize", "--n-trials", "-1"], "argument --n-trials: -1 is not >= 1"),
        (["-optimize", "--storage", "sqlite:////nonexistent/folder/x.db"], "cannot be opened"),
        (["-optimize", "--storage", "TMP"], "is a folder; a journal storage is a file path"),
        (["--trial-id", "0", "--storage", "TMP/journal.log", "--study-name", "nope"], "no such study"),
        (["-conf", "TMP"], "is a folder, not a YAML file"),
        (["-f", "TMP/afile"], "cannot write"),
        (["--run-folder", "TMP/afile"], "cannot write"),
        (["-optimize", "-f", "TMP/afile"], "cannot write"),  # before the trials, not after them
        (["--env-packages", "os.path.nope"], "--env-packages os.path.nope"),
    ],
)
def test_train_ends_these_in_one_error_line(tmp_path, monkeypatch, capsys, flags, message):
    (tmp_path / "afile").write_text("a file where a folder should be")
    flags = [flag.replace("TMP", str(tmp_path)) for flag in flags]
    argv = [train_module.__file__, "--algo", "tarmac", "--env", "pp", "-n", "640", "-f", str(tmp_path / "logs"), "--seed", "1"]
    monkeypatch.setattr(sys, "argv", [*argv, "--n-envs", "4", "--eval-freq", "320", "--eval-episodes", "4", *flags])
    with pytest.raises(SystemExit) as exit_:
        train_module.main()
    lines = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2, lines
    assert lines and lines[-1].startswith("bepal_zoo train: error: ") and message in lines[-1], lines
    assert not list(tmp_path.rglob("*.zip"))


def test_a_study_whose_trials_all_fail_exits_non_zero(tmp_path, capsys, monkeypatch):
    from bepal_zoo import tuning

    def diverges(self, raw, trial):
        raise FloatingPointError("r is nan: the trial diverged")

    monkeypatch.setattr(tuning.Tuner, "run_trial", diverges)
    argv = ["--algo", "tarmac", "--env", "pp", "-optimize", "--n-trials", "2", "-n", "640", "-f", str(tmp_path), *TINY]
    with pytest.raises(SystemExit) as exit_:
        train(argv)
    assert exit_.value.code == 1
    assert "error: no trial of study tarmac_pp completed (2 failed" in capsys.readouterr().err


@pytest.mark.parametrize(
    "run, message",
    [
        ({"seeds": [True]}, "seeds of run 0 .* must be a non-empty list of integers"),
        ({"save_freq": -3}, "save_freq of run 0 .* must be an integer >= 1"),
        ({"n_timesteps": True}, "n_timesteps of run 0 .* must be an integer >= 1 or null"),
        ({"eval_freq": 0}, "eval_freq of run 0 .* must be an integer >= 1"),
    ],
)
def test_a_plan_value_a_run_would_refuse_is_refused_in_the_plan(tmp_path, run, message):
    plan = tmp_path / "plan.yml"
    plan.write_text(yaml.safe_dump({"log_folder": str(tmp_path), "runs": [{"algo": "tarmac", "env": "pp", **run}]}))
    with pytest.raises(ValueError, match=message):
        read_plan(str(plan))


@pytest.mark.parametrize("folder", ["//", "/etc/bepal", "/proc/self", "//etc", "/usr/../usr/lib"])
def test_a_plan_cannot_write_into_a_system_tree(tmp_path, folder):
    plan = tmp_path / "plan.yml"
    plan.write_text(yaml.safe_dump({"log_folder": folder, "runs": [{"algo": "tarmac", "env": "pp"}]}))
    with pytest.raises(ValueError, match="run folders go in a folder of their own"):
        read_plan(str(plan))
    plan.write_text(yaml.safe_dump({"log_folder": str(tmp_path / "ok"), "runs": 5}))
    with pytest.raises(ValueError, match=r"runs of plan .* must be a list"):
        read_plan(str(plan))


def test_a_plan_path_that_is_a_folder_is_one_line(tmp_path, capsys):
    from bepal_zoo import campaign

    assert campaign.main([str(tmp_path), "--dry-run"]) == 2
    assert "is a folder, not a YAML file" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------ playing
@pytest.mark.parametrize(
    "flags, message",
    [
        (["--fps", "0"], "--fps: 0.0 is not a finite number > 0"),
        (["-n", "-5"], "-n/--n-timesteps: -5 is not >= 0"),
        (["--num-threads", "-4"], "--num-threads: -4 is not >= 0"),
    ],
)
def test_enjoy_refuses_values_it_would_misread(flags, message, capsys):
    with pytest.raises(SystemExit):
        enjoy(["--algo", "tarmac", "--env", "pp", *flags])
    assert message in capsys.readouterr().err


def test_curves_with_values_that_are_not_finite_are_one_line(finished, tmp_path):
    from bepal_zoo.plots import curves

    folder = tmp_path / "tarmac" / "pp_1"
    shutil.copytree(finished, folder)
    data = dict(np.load(folder / "evaluations.npz"))
    data["results"][1] = np.nan
    np.savez(folder / "evaluations.npz", **data)
    with pytest.raises(ValueError, match=r"evaluations.npz: r is not finite at steps \[640\]"):
        curves.main(["-f", str(tmp_path), "--algos", "tarmac", "--envs", "pp", "-o", str(tmp_path / "c.png"), "--key", "r"])


# ------------------------------------------------------------------------------------------ interrupts
def test_signals_that_come_while_an_evaluation_is_written_land_after_it():
    landed = []
    previous = signal.signal(signal.SIGINT, lambda *_: landed.append(time.monotonic()))
    try:
        with run_folder.signals_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            written = time.monotonic()
            assert not landed  # held back
        time.sleep(0.05)
        assert landed and landed[0] >= written
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_second_sigterm_does_not_cut_the_interrupt_checkpoint(tmp_path):
    folder = tmp_path / "run"
    command = [sys.executable, "-m", "bepal_zoo.train", "--algo", "tarmac", "--env", "pp", "-n", "400000"]
    command += ["--eval-freq", "-1", "--save-freq", "100000", "--run-folder", str(folder), *TINY]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 240
    while not (folder / "status.json").exists() and time.time() < deadline:
        time.sleep(0.5)
    time.sleep(2)
    process.send_signal(signal.SIGTERM)
    time.sleep(0.02)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=240)
    assert process.returncode == 143 and "Traceback" not in err, err
    assert "Interrupted at " in err and run_folder.checkpoints(str(folder))
    assert run_folder.read_status(str(folder))["finished"] is False
