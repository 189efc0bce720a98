"""Resumable run folders (``train --run-folder``): continuing after a kill, refusing changed runs, atomic files."""

import csv
import os
import re
import socket

import numpy as np
import pytest

from bepal_zoo import BEPAL
from bepal_zoo.common import callbacks, learning_code, run_folder
from bepal_zoo.train import train

TINY = ["--hyperparams", "n_envs:8", "batch_size:4", "--eval-episodes", "8", "--verbose", "0", "--num-threads", "1"]


def run(folder, *extra):
    argv = ["--algo", "tarmac", "--env", "pp", "--seed", "3", "-n", "3200", "--eval-freq", "640", "--save-freq", "960"]
    return train([*argv, "--run-folder", str(folder), *TINY, *extra])


def progress_steps(folder):
    with open(os.path.join(folder, "progress.csv")) as file:
        return [int(float(row["time/total_timesteps"])) for row in csv.DictReader(file) if row["time/total_timesteps"]]


def kill_after_checkpoint(folder, steps):
    """What ``kill -9`` leaves after the checkpoint at ``steps``: later evaluations and log rows, no final model."""
    for later, path in run_folder.checkpoints(folder):
        if later > steps:
            os.remove(path)
    os.remove(os.path.join(folder, "pp.zip"))
    run_folder.write_status(folder, timesteps=steps + 640, n_timesteps=3200, fps=1.0, finished=False)


def test_a_killed_run_continues_from_its_last_checkpoint_with_one_curve(tmp_path):
    folder = tmp_path / "run"
    run(folder)
    whole, whole_steps = run_folder.load_evaluations(str(folder)), progress_steps(folder)
    kill_after_checkpoint(str(folder), 960)
    assert max(progress_steps(folder)) > 960  # the lost steps' rows are still in the log

    run(folder)
    evaluations = np.load(folder / "evaluations.npz")
    assert list(evaluations["timesteps"]) == [640, 1280, 1920, 2560, 3200]  # one curve, each step once
    assert evaluations["results"].shape == (5, 8)
    assert list(evaluations["timesteps"][:1]) == list(whole["timesteps"][:1])
    np.testing.assert_array_equal(evaluations["results"][0], whole["r"][0])  # kept, not re-evaluated
    assert progress_steps(folder) == whole_steps  # the log's rows after 960 were dropped, then logged anew
    assert BEPAL.load(folder / "pp.zip").num_timesteps == 3200
    assert run_folder.read_status(str(folder))["finished"]
    with open(folder / "pp" / "command.txt") as file:
        assert len(file.readlines()) == 2  # both segments' commands


def test_a_finished_run_is_not_trained_again_and_can_be_extended(tmp_path, capsys):
    folder = tmp_path / "run"
    run(folder)
    stamp = os.path.getmtime(folder / "pp.zip")
    run(folder)
    assert "is finished" in capsys.readouterr().out and os.path.getmtime(folder / "pp.zip") == stamp
    argv = ["--algo", "tarmac", "--env", "pp", "--seed", "3", "-n", "4480", "--eval-freq", "640", "--save-freq", "960"]
    train([*argv, "--run-folder", str(folder), *TINY])  # a longer budget continues from the final step
    assert list(np.load(folder / "evaluations.npz")["timesteps"])[-3:] == [3200, 3840, 4480]


def test_a_run_started_otherwise_is_refused_naming_the_difference(tmp_path, monkeypatch):
    folder = tmp_path / "run"
    run(folder, "-n", "1280")
    os.remove(folder / "pp.zip")
    run_folder.write_status(str(folder), timesteps=960, finished=False)
    with pytest.raises(ValueError, match=r"setting learning_rate: 0.001 -> 0.0005"):
        run(folder, "--hyperparams", "n_envs:8", "batch_size:4", "learning_rate:0.0005")
    with pytest.raises(ValueError, match=r"setting seed: 3 -> 4"):
        run(folder, "--seed", "4")
    real = learning_code.code_fingerprint()
    changed = {**real, "bepal_zoo/bepal/bepal.py": "0" * 16}
    monkeypatch.setattr(learning_code, "code_fingerprint", lambda: changed)
    with pytest.raises(ValueError, match=r"code bepal_zoo/bepal/bepal.py changed"):
        run(folder)


def test_code_fingerprint_ignores_docstrings_and_comments_but_not_code(tmp_path):
    module = tmp_path / "m.py"
    module.write_text('def f():\n    """Doc."""\n    return 1\n')
    before = learning_code.code_fingerprint((module,))
    module.write_text('def f():\n    """Other doc."""\n    # a comment\n    return 1\n')
    assert learning_code.code_fingerprint((module,)) == before
    module.write_text("def f():\n    return 2\n")
    assert learning_code.code_fingerprint((module,)) != before


def test_atomic_open_leaves_nothing_under_the_final_name_when_writing_fails(tmp_path):
    path = tmp_path / "model.zip"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError), run_folder.atomic_open(str(path)) as file:
        file.write(b"half")
        raise RuntimeError("killed")
    assert path.read_bytes() == b"old" and os.listdir(tmp_path) == ["model.zip"]


def test_a_second_process_on_the_same_run_is_refused(tmp_path):
    with run_folder.run_lock(str(tmp_path)), pytest.raises(RuntimeError, match="being trained by another process"):
        with run_folder.run_lock(str(tmp_path)):
            pass


def test_a_compact_model_plays_as_the_full_one_and_can_train_on(tmp_path):
    folder = tmp_path / "run"
    run(folder, "-n", "640")
    run_folder.compact_model(str(folder / "pp.zip"), str(tmp_path / "compact.zip"))
    assert os.path.getsize(tmp_path / "compact.zip") < 0.5 * os.path.getsize(folder / "pp.zip")
    full, compact = BEPAL.load(folder / "pp.zip"), BEPAL.load(tmp_path / "compact.zip")
    for a, b in zip(full.policy.state_dict().values(), compact.policy.state_dict().values(), strict=True):
        np.testing.assert_array_equal(a.numpy(), b.numpy())
    argv = ["--algo", "tarmac", "--env", "pp", "-n", "320", "--eval-freq", "-1", "-f", str(tmp_path / "logs")]
    assert os.path.isfile(os.path.join(train([*argv, "-i", str(tmp_path / "compact.zip"), *TINY]), "pp.zip"))


def test_a_module_that_no_longer_counts_as_learning_code_does_not_block_a_resume(tmp_path):
    code = learning_code.code_fingerprint()
    run_folder.save_code_fingerprint(str(tmp_path), {**code, "bepal_zoo/utils.py": "0" * 16})
    run_folder.check_unchanged(str(tmp_path), str(tmp_path / "none.yml"), {}, code)  # no error
    with pytest.raises(ValueError, match=r"code bepal_zoo/common/policies\.py changed"):
        run_folder.check_unchanged(
            str(tmp_path), str(tmp_path / "none.yml"), {}, {**code, "bepal_zoo/common/policies.py": "1"}
        )


def test_a_module_listed_as_learning_the_same_continues_a_run_and_no_other_does(tmp_path):
    """EQUIVALENT_CODE: a run recorded under a module's earlier, equivalent version continues under this one
    (every listed module is equivalent to what this checkout has); any other version still blocks the resume."""
    code = learning_code.code_fingerprint()
    for name, groups in learning_code.EQUIVALENT_CODE.items():
        stale = f"{name}: this checkout's hash is in no group: add it where the change learns the same, else drop it"
        assert any(code[name] in group for group in groups), stale
        (earlier,) = [h for group in groups if code[name] in group for h in sorted(group) if h != code[name]][:1]
        run_folder.save_code_fingerprint(str(tmp_path), {**code, name: earlier})
        run_folder.check_unchanged(str(tmp_path), str(tmp_path / "none.yml"), {}, code)  # no error
        run_folder.save_code_fingerprint(str(tmp_path), {**code, name: "f" * 16})
        with pytest.raises(ValueError, match=rf"code {re.escape(name)} changed"):
            run_folder.check_unchanged(str(tmp_path), str(tmp_path / "none.yml"), {}, code)


def test_a_run_without_gradient_clipping_continues_from_its_checkpoint(tmp_path):
    """``max_grad_norm: null`` (the paper protocol) is no clipping when a run is continued too: loading a
    checkpoint sets the settings past ``__init__``, so the training step itself must read None as no clipping."""
    folder = tmp_path / "run"
    argv = ["--algo", "tarmac", "--env", "pp", "--seed", "3", "--eval-freq", "640", "--save-freq", "640"]
    argv += ["--run-folder", str(folder)]
    unclipped = ["--hyperparams", "n_envs:8", "batch_size:4", "max_grad_norm:null", *TINY[3:]]
    train([*argv, "-n", "640", *unclipped])
    train([*argv, "-n", "1280", *unclipped])  # continues from the 640 checkpoint, updates without clipping
    assert list(np.load(folder / "evaluations.npz")["timesteps"]) == [640, 1280]
    assert BEPAL.load(folder / "pp.zip").max_grad_norm is None  # saved as given: no clipping when trained on


def test_status_is_rewritten_at_most_every_few_seconds_between_checkpoints(tmp_path, monkeypatch):
    """A paper-protocol run ends a rollout every ~0.1 s: status.json (an fsync each) is not rewritten at each."""
    clock = [1000.0]
    monkeypatch.setattr(callbacks.time, "time", lambda: clock[0])
    callback = callbacks.RunCheckpointCallback(0, str(tmp_path), n_timesteps=3200)
    callback._on_training_start()
    assert run_folder.read_status(str(tmp_path))["timesteps"] == 0
    callback.num_timesteps, clock[0] = 640, clock[0] + 1.0
    callback._on_rollout_end()
    assert run_folder.read_status(str(tmp_path))["timesteps"] == 0  # 1 s after the last write: kept
    callback.num_timesteps, clock[0] = 1280, clock[0] + callbacks.STATUS_EVERY_S
    callback._on_rollout_end()
    status = run_folder.read_status(str(tmp_path))
    assert status["timesteps"] == 1280 and status["fps"] == round(1280 / (1.0 + callbacks.STATUS_EVERY_S), 1)
    callback.num_timesteps, clock[0] = 1920, clock[0] + 1.0
    callback.write_status(finished=True)  # the end of training writes at once
    assert run_folder.read_status(str(tmp_path)) | {"updated": None} == {
        "timesteps": 1920,
        "n_timesteps": 3200,
        "fps": round(1920 / (2.0 + callbacks.STATUS_EVERY_S), 1),
        "updated": None,
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "finished": True,
    }
