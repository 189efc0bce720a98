"""Bad input and faults: each case ends in one clear line naming the bad value, or in a safe outcome."""

import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
import warnings
import zipfile

import numpy as np
import optuna
import pytest
import yaml

from bepal_envs import make_env, make_game, make_vec_env
from bepal_zoo import BEPAL
from bepal_zoo import train as train_module
from bepal_zoo.common import run_folder
from bepal_zoo.exp_manager import ExperimentManager
from bepal_zoo.study_storage import fail_orphaned_trials
from bepal_zoo.tuning import TrialSeededSampler, make_sampler


def one_line(error: BaseException) -> str:
    message = str(error)
    assert "\n" not in message and "Traceback" not in message, message
    return message


# ------------------------------------------------------------------------------------------ env settings
@pytest.mark.parametrize(
    "env_id, field, value, expected",
    [
        ("pp", "grid_size", "12", "PredatorPreyConfig.grid_size must be an integer >= 3, got '12'"),
        ("pp", "grid_size", True, "PredatorPreyConfig.grid_size must be an integer >= 3, got True"),
        ("pp", "vision", 1.5, "PredatorPreyConfig.vision must be an integer >= 0, got 1.5"),
        ("pp", "n_obstacles", -3, "PredatorPreyConfig.n_obstacles must be an integer >= 0, got -3"),
        ("pp", "moving_prey", "no", "PredatorPreyConfig.moving_prey must be true or false, got 'no'"),
        ("pp", "belief_grid_size", 0, "PredatorPreyConfig.belief_grid_size must be an integer >= 1, got 0"),
        ("pp", "recency_decay", -1, "PredatorPreyConfig.recency_decay must be a finite number in [0.0, 1.0], got -1"),
        ("pp", "step_penalty", float("nan"), "PredatorPreyConfig.step_penalty must be a finite number, got nan"),
        ("pp", "prey_rule", "flee", "Unknown prey_rule 'flee'; valid choices: mmss, threatened"),
        ("tj-hard", "add_rate", 1.5, "TrafficJunctionConfig.add_rate must be a finite number in [0.0, 1.0], got 1.5"),
        ("tj-hard", "n_cars", 0, "TrafficJunctionConfig.n_cars must be an integer >= 1, got 0"),
        ("tj-hard", "grid_size", 10, "grid_size=10 does not fit layout 'hard'"),
        ("rware", "n_agents", 0, "WarehouseConfig.n_agents must be an integer >= 1, got 0"),
        ("rware", "sensor_range", -1, "WarehouseConfig.sensor_range must be an integer >= 0, got -1"),
        ("rware", "normalised_coordinates", 1, "WarehouseConfig.normalised_coordinates must be true or false, got 1"),
    ],
)
def test_an_env_setting_of_the_wrong_type_or_range_is_named(env_id, field, value, expected):
    with pytest.raises(ValueError) as error:
        make_game(env_id, 2, **{field: value})
    assert one_line(error.value).startswith(expected)


def test_set_param_runs_the_config_checks_and_keeps_the_old_value_on_error():
    game = make_game("tj-hard-add0.1", 2)
    with pytest.raises(ValueError, match=r"add_rate must be a finite number in \[0.0, 1.0\], got 5.0"):
        game.set_param("add_rate", 5.0)  # a curriculum overshooting its end
    assert game.config.add_rate == 0.1
    game.set_param("add_rate", 0.2)
    assert game.config.add_rate == 0.2


# ------------------------------------------------------------------------------------------ actions
BAD_ACTIONS = [(np.nan, "nan"), (np.inf, "inf"), (2.5, "2.5"), (True, "True")]


@pytest.mark.parametrize("env_id", ["pp", "tj-easy", "rware"])
@pytest.mark.parametrize("value, shown", BAD_ACTIONS)
def test_batched_games_refuse_non_integer_actions(env_id, value, shown):
    game = make_game(env_id, 2, seed=0, **({"n_workers": 1} if env_id == "rware" else {}))
    game.reset()
    actions = np.full((2, game.n_agents), value)
    with pytest.raises(ValueError) as error:
        game.step(actions)
    assert one_line(error.value).startswith(f"actions must be integers in [0, {game.n_actions}), got {shown}")
    game.step(np.ones((2, game.n_agents)))  # a float array of whole numbers is a valid action array


@pytest.mark.parametrize("value", [np.nan, 2.5, True, "1", 7, -1])
def test_the_parallel_env_refuses_bad_actions_naming_the_agent(value):
    env = make_env("pp")
    env.reset(seed=0)
    actions = {agent: 0 for agent in env.possible_agents}
    actions["predator_2"] = value
    with pytest.raises(ValueError) as error:
        env.step(actions)
    assert one_line(error.value) == f"the action of predator_2 must be an integer in [0, 5), got {value!r}"
    env.step({agent: a for agent, a in zip(env.possible_agents, [np.int64(1), 2.0, np.array(3), 4, 0], strict=True)})


# ------------------------------------------------------------------------------------------ learner settings
def test_a_batch_larger_than_the_rollout_or_an_uneven_one_is_warned():
    with pytest.warns(UserWarning, match="batch_size=16 exceeds n_envs=8: every epoch is one minibatch of all games"):
        BEPAL("TarMACPolicy", make_vec_env("pp", 8), batch_size=16)
    with pytest.warns(UserWarning, match="batch_size=3 does not divide n_envs=8: every epoch ends with a minibatch of 2"):
        BEPAL("TarMACPolicy", make_vec_env("pp", 8), batch_size=3)


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--hyperparams", "gamma:2"], "hyperparameter gamma must be a finite number in [0, 1], got 2"),
        (["--hyperparams", "n_envs:abc"], "hyperparameter n_envs must be an integer >= 1, got 'abc'"),
        (["--env-kwargs", "vision:1.5"], "PredatorPreyConfig.vision must be an integer >= 0, got 1.5"),
        (["--env-kwargs", "colour:red"], "Unknown override for PredatorPreyConfig: 'colour'"),
        (["-i", "missing.zip"], "--trained-agent 'missing.zip' is not a file"),
        (["--hyperparams", "curriculum:{vision: [1]}"], "curriculum vision: expected [start, end, fraction] numbers, got [1]"),
        (["--hyperparams", "oops"], "--hyperparams"),
        (
            ["--hyperparams", "policy_kwargs:{hidden_size:0}"],
            "Unknown policy_kwargs key 'hidden_size:0'; valid choices: comm_kwargs",
        ),
        (["--hyperparams", "policy_kwargs:{comm: magic}"], "Unknown policy_kwargs key 'comm'"),  # the algo's to choose
        (["--hyperparams", "policy_kwargs:{hidden_size: 0}"], "policy_kwargs hidden_size must be an integer >= 1, got 0"),
        (["--n-envs", "-3"], "n_envs must be an integer >= 1, got -3"),
        (["--num-threads", "-1"], "num_threads must be at least 1, got -1"),
    ],
)
def test_train_prints_a_bad_setting_as_one_error_line(tmp_path, monkeypatch, capsys, flags, message):
    argv = [train_module.__file__, "--algo", "tarmac", "--env", "pp", "-n", "640", "-f", str(tmp_path), "--seed", "1"]
    monkeypatch.setattr(sys, "argv", [*argv, "--n-envs", "8", *flags])
    with pytest.raises(SystemExit) as exit_:
        train_module.main()
    assert exit_.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bepal_zoo train: error: ") and message in lines[0], lines
    assert not list(tmp_path.rglob("*.zip"))


@pytest.mark.parametrize(
    "module, argv, message",
    [
        ("bepal_zoo.plots.summary", ["--algos", "bepal", "tarmac", "--env", "pp"], "No runs of bepal, tarmac on pp under"),
        ("bepal_zoo.plots.learning_curves", ["--algos", "bepal", "--env", "pp"], "No runs of bepal on pp under"),
        ("bepal_zoo.plots.summary", ["--algos", "bepal", "--env", "pp-nope"], "Unknown env id 'pp-nope'"),
        ("bepal_zoo.enjoy", ["--algo", "bepal", "--env", "pp", "--n-episodes", "0"], "--n-episodes: 0 is not >= 1"),
        ("bepal_zoo.enjoy", ["--algo", "bepal", "--env", "pp", "--device", "gpu"], "--device:"),
        ("bepal_zoo.speed", ["--envs", "pp-nope"], "Unknown env id 'pp-nope'"),
        ("bepal_zoo.speed", ["--envs", "pp", "--iterations", "0"], "--iterations: 0 is not >= 1"),
        ("bepal_envs.speed", ["--envs", "pp-nope"], "Unknown env id 'pp-nope'"),
    ],
)
def test_commands_end_bad_input_with_one_error_line_and_status_2(tmp_path, module, argv, message):
    """As a command is run (``python -m``): no traceback, the last line names the bad value, exit status 2."""
    code = f"import runpy, sys; sys.argv = ['x', *sys.argv[1:]]; runpy.run_module({module!r}, run_name='__main__')"
    result = subprocess.run(
        [sys.executable, "-c", code, *argv, *(["-f", str(tmp_path)] if "plots" in module else [])],
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "error: " in lines[-1] and message in lines[-1], lines[-1]


def test_a_teacher_warm_up_as_long_as_the_run_is_warned(tmp_path):
    argv = ["--algo", "bepal", "--env", "rware", "-n", "500", "-f", str(tmp_path), "--seed", "1"]
    args = train_module.build_parser().parse_args(argv)
    args.hyperparams = {"teacher_steps": 1000}
    with pytest.warns(UserWarning, match="teacher_steps=1000 >= n_timesteps=500: the whole run is teacher warm-up"):
        ExperimentManager(args, argv)
    # -i continues the model's step count: -n more env-steps after those it has trained
    for trained, warned in ((400, True), (600, False)):
        model = tmp_path / f"model_{trained}.zip"
        with zipfile.ZipFile(model, "w") as archive:
            archive.writestr("data", json.dumps({"num_timesteps": trained}))
        args = train_module.build_parser().parse_args([*argv, "-i", str(model)])
        args.hyperparams = {"teacher_steps": 1000}
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ExperimentManager(args, argv)
        messages = [str(w.message) for w in caught if "teacher warm-up" in str(w.message)]
        assert messages == ([f"teacher_steps=1000 >= {trained} + 500: the whole run is teacher warm-up"] if warned else [])


# ------------------------------------------------------------------------------------------ tuning
def test_workers_sharing_a_study_with_one_seed_draw_different_trials_and_a_trial_number_its_own(tmp_path):
    storage = f"sqlite:///{tmp_path}/study.db"

    def worker():
        sampler = TrialSeededSampler(lambda seed: make_sampler("random", 5, seed), seed=7)
        return optuna.create_study(study_name="s", storage=storage, sampler=sampler, load_if_exists=True)

    first, second = worker(), worker()  # two workers (or one restarted) started with --seed 7
    draws = {}
    for study in (first, second, first, second):
        trial = study.ask()
        draws[trial.number] = trial.suggest_float("x", 0.0, 1.0)
        study.tell(trial, 0.0)
    assert len(set(draws.values())) == 4
    replay = optuna.create_study(sampler=TrialSeededSampler(lambda seed: make_sampler("random", 5, seed), seed=7))
    assert replay.ask().suggest_float("x", 0.0, 1.0) == draws[0]  # trial 0 draws as trial 0 did


def test_workers_with_neighbouring_seeds_do_not_draw_the_same_trials(tmp_path):
    storage = f"sqlite:///{tmp_path}/study.db"
    studies = [
        optuna.create_study(
            study_name="s",
            storage=storage,
            load_if_exists=True,
            sampler=TrialSeededSampler(lambda seed: make_sampler("random", 5, seed), seed=seed),
        )
        for seed in (1, 2)
    ]
    draws = []
    for study in (studies[0], studies[1], studies[0], studies[1]):  # trials 0-3 alternate between the workers
        trial = study.ask()
        draws.append(trial.suggest_float("x", 0.0, 1.0))
        study.tell(trial, 0.0)
    assert len(set(draws)) == 4  # seed + n gave trial 1 of seed 2 the draws of trial 2 of seed 1


def test_a_killed_workers_running_trial_is_failed_at_the_next_start(tmp_path):
    study = optuna.create_study(storage=f"sqlite:///{tmp_path}/study.db")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    orphan, alive, foreign = study.ask(), study.ask(), study.ask()
    orphan.set_user_attr("worker", f"{socket.gethostname()}:{dead.pid}")
    alive.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
    foreign.set_user_attr("worker", f"another-host:{dead.pid}")
    assert fail_orphaned_trials(study) == [orphan.number]
    states = [trial.state.name for trial in study.trials]
    assert states == ["FAIL", "RUNNING", "RUNNING"]


# ------------------------------------------------------------------------------------------ kill -9
def files_under_final_names_load(folder: str) -> int:
    """Open every file a run keeps under a final name; return how many models loaded."""
    models = 0
    for name in os.listdir(folder):
        path = os.path.join(folder, name)
        if name.endswith(".zip"):
            BEPAL.load(path)
            models += 1
        elif name.endswith(".npz"):
            evaluations = np.load(path)
            steps = evaluations["timesteps"]
            assert np.all(np.diff(steps) > 0) and len(evaluations["results"]) == len(steps)
        elif name == "status.json":
            json.load(open(path))
    for _, path in run_folder.checkpoints(folder):
        BEPAL.load(path)
    return models


def checkpointed_steps(folder: str) -> int:
    latest = run_folder.latest_checkpoint(folder)
    return latest[0] if latest else 0


def test_kill_9_at_random_moments_never_leaves_a_broken_file_under_a_final_name(tmp_path):
    folder = str(tmp_path / "run")
    command = [
        sys.executable, "-m", "bepal_zoo.train", "--algo", "tarmac", "--env", "pp", "--seed", "1", "-n", "3840",
        "--run-folder", folder, "--save-freq", "320", "--eval-freq", "320", "--eval-episodes", "8", "--verbose", "0",
        "--num-threads", "1", "--hyperparams", "n_envs:8", "batch_size:4",
    ]  # fmt: skip
    delays = random.Random(0)
    kills = 0
    while kills < 4:
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # Kill at a random moment after the run has made progress (a new checkpoint) rather than after a fixed
        # wall time: a fast machine would otherwise finish the run before the second kill.
        reached = checkpointed_steps(folder)
        while process.poll() is None and checkpointed_steps(folder) <= reached:
            time.sleep(0.02)
        time.sleep(delays.uniform(0.0, 0.3))
        if process.poll() is not None:  # finished before this kill
            break
        process.send_signal(signal.SIGKILL)
        process.wait()
        kills += 1
        if os.path.isdir(folder):
            files_under_final_names_load(folder)
    assert subprocess.run(command, capture_output=True, timeout=300).returncode == 0
    assert kills >= 2  # the test did kill the run mid-way several times
    assert files_under_final_names_load(folder) >= 2  # pp.zip, best_model.zip (and the checkpoints)
    steps = np.load(os.path.join(folder, "evaluations.npz"))["timesteps"]
    assert list(steps) == list(range(320, 3841, 320))  # one curve, every evaluation once, whatever the kills


class Killed(BaseException):
    """The process dying: nothing catches it, nothing after it runs."""


def test_a_run_killed_while_it_evaluates_a_checkpoint_step_keeps_that_evaluation(tmp_path, monkeypatch):
    """Evaluations and checkpoints fall on the same steps; a kill during the evaluation of one of them must not
    leave a checkpoint of that step behind, or the resumed run would start after an evaluation it never wrote."""
    from bepal_zoo.common.callbacks import TeamEvalCallback

    folder = tmp_path / "run"
    argv = [
        "--algo", "tarmac", "--env", "pp", "--seed", "1", "-n", "1920", "--run-folder", str(folder), "--save-freq",
        "640", "--eval-freq", "640", "--eval-episodes", "4", "--verbose", "0", "--num-threads", "1",
        "--hyperparams", "n_envs:8", "batch_size:4",
    ]  # fmt: skip
    evaluate = TeamEvalCallback.evaluate

    def killed_at_1280(self):
        if self.num_timesteps >= 1280:
            raise Killed
        return evaluate(self)

    monkeypatch.setattr(TeamEvalCallback, "evaluate", killed_at_1280)
    with pytest.raises(Killed):
        train_module.train(argv)
    assert [step for step, _ in run_folder.checkpoints(str(folder))] == [640]  # not 1280: its evaluation is missing
    monkeypatch.setattr(TeamEvalCallback, "evaluate", evaluate)
    train_module.train(argv)
    assert list(np.load(folder / "evaluations.npz")["timesteps"]) == [640, 1280, 1920]


@pytest.mark.parametrize(
    "setting, message",
    [
        ("learning_rate:.inf", "hyperparameter learning_rate must be a finite number > 0 or a schedule, got inf"),
        ("imitation_coef:-.inf", "hyperparameter imitation_coef must be a finite number >= 0 or a schedule, got -inf"),
        (
            "clip_range:lin_-1",
            "hyperparameter clip_range must be a finite number > 0, a schedule or null (A2C) throughout training "
            "(it may end at 0), got 'lin_-1': -1.0 at 0% of training",
        ),
        (
            "teacher_prob:{linear: [1.0, 2.0]}",
            "hyperparameter teacher_prob must be a probability in [0, 1] or a schedule throughout training "
            "(it may end at 0), got {'linear': [1.0, 2.0]}: 1.05 at 5%",
        ),
        (
            "policy:MAGICPolicy",
            "hyperparameter policy must be TarMACPolicy (what --algo tarmac trains), got 'MAGICPolicy': "
            "train bepal_graph, magic",
        ),
    ],
)
def test_values_that_would_fail_later_or_silently_are_refused_where_they_enter(setting, message):
    from bepal_zoo.cli_args import parse_key_values
    from bepal_zoo.presets import split_hyperparams

    with pytest.raises(ValueError) as error:
        split_hyperparams("tarmac", parse_key_values([setting]), "pp")
    assert str(error.value).startswith(message), str(error.value)


def test_every_shipped_preset_passes_the_schedule_checks():
    from bepal_zoo.presets import ALGOS, hyperparams_dir, read_hyperparams, split_hyperparams

    for algo in ALGOS:
        with open(os.path.join(hyperparams_dir(), f"{algo}.yml")) as file:
            for env_id in yaml.safe_load(file):
                split_hyperparams(algo, read_hyperparams(algo, env_id), env_id)


def test_a_bad_study_name_or_storage_url_is_refused_before_any_trial(tmp_path):
    from bepal_zoo.train import SettingsError, train

    base = ["--algo", "tarmac", "--env", "pp", "-optimize", "--n-trials", "1", "-n", "640", "-f", str(tmp_path)]
    with pytest.raises(SettingsError, match=r"--study-name 'a/b': use letters"):
        train([*base, "--study-name", "a/b", "--storage", str(tmp_path / "journal.log")])
    with pytest.raises(SettingsError, match=r"--storage 'foo://bar': unknown database 'foo'"):
        train([*base, "--storage", "foo://bar"])
    assert not (tmp_path / "journal.log").exists()


@pytest.mark.parametrize("folder", ["/", "/usr", "~"])
def test_a_plan_cannot_write_its_run_folders_into_a_system_folder(tmp_path, folder):
    from bepal_zoo import campaign

    plan = tmp_path / "plan.yml"
    plan.write_text(yaml.safe_dump({"log_folder": folder, "runs": [{"algo": "tarmac", "env": "pp"}]}))
    with pytest.raises(ValueError, match="run folders go in a folder of their own"):
        campaign.read_plan(str(plan))


@pytest.mark.parametrize(
    "text, message",
    [
        ("runs: [\n  - {algo: tarmac", "is not valid YAML at line 2, column 3"),
        ("- a\n- b\n", "must be a YAML mapping (key: value lines), not a list"),
        ("x: !!python/object/apply:os.system ['true']\n", "is not valid YAML at line 1"),
    ],
)
def test_a_plan_or_conf_file_that_is_not_a_yaml_mapping_is_one_line(tmp_path, text, message):
    bad = tmp_path / "bad.yml"
    bad.write_text(text)
    for command in (
        ["bepal_zoo.campaign", str(bad), "--status"],
        ["bepal_zoo.train", "--algo", "tarmac", "--env", "pp", "-conf", str(bad), "-f", str(tmp_path / "logs")],
    ):
        result = subprocess.run([sys.executable, "-m", *command], capture_output=True, text=True, timeout=120)
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert message in result.stderr and str(bad) in result.stderr


def test_a_run_folder_with_a_garbled_settings_record_is_refused_in_one_line(tmp_path):
    folder = tmp_path / "run"
    command = [sys.executable, "-m", "bepal_zoo.train", "--algo", "tarmac", "--env", "pp", "--seed", "1", "-n", "640"]
    command += ["--run-folder", str(folder), "--eval-freq", "640", "--eval-episodes", "4", "--hyperparams", "n_envs:8"]
    assert subprocess.run(command, capture_output=True, timeout=300).returncode == 0
    (folder / "pp" / "config.yml").write_text("n_envs: [8\n")
    result = subprocess.run([*command[:-2], "-n", "1280"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "the run's settings" in result.stderr and "is not valid YAML" in result.stderr


def test_a_run_refused_for_its_env_settings_leaves_no_numbered_folder(tmp_path):
    from bepal_zoo.train import SettingsError, train

    with pytest.raises(SettingsError, match="vision must be an integer >= 0, got -1"):
        train(["--algo", "tarmac", "--env", "pp", "--env-kwargs", "vision:-1", "-f", str(tmp_path)])
    assert not (tmp_path / "tarmac" / "pp_1").exists()  # else enjoy's "latest run" would be this empty folder


def test_a_belief_search_on_a_preset_without_a_belief_loss_is_refused_before_any_trial(tmp_path):
    from bepal_zoo.train import SettingsError, train

    argv = ["--algo", "tarmac", "--env", "pp", "-optimize", "--search-space", "belief", "--n-trials", "1", "-n", "640"]
    with pytest.raises(SettingsError, match="--search-space belief: tarmac has no belief loss"):
        train([*argv, "-f", str(tmp_path)])
    assert not list(tmp_path.rglob("report_*.csv"))  # no study ran


@pytest.fixture
def mounted(tmp_path):
    """``mounted(options)``: a small tmpfs under tmp_path (read-only, or of a given size), where this
    machine lets the tests mount one; unmounted after the test."""
    folders = []

    def mount(options: str) -> str:
        folder = tmp_path / f"mount{len(folders)}"
        folder.mkdir()
        if subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True).returncode:
            pytest.skip("cannot mount a tmpfs here (needs root)")
        folders.append(folder)
        return str(folder)

    yield mount
    for folder in folders:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


TRAIN_TINY = [sys.executable, "-m", "bepal_zoo.train", "--algo", "tarmac", "--env", "pp", "--seed", "1", "--verbose", "0"]
TRAIN_TINY += ["--hyperparams", "n_envs:8", "batch_size:4", "--num-threads", "1", "--eval-episodes", "4"]


def test_a_read_only_or_full_folder_is_one_line_and_leaves_only_whole_files(mounted, tmp_path):
    read_only, full = mounted("ro,size=1m"), mounted("size=300k")
    for folder, reason in ((read_only, "Read-only file system"), (full, "No space left on device")):
        command = [*TRAIN_TINY, "-n", "1280", "--eval-freq", "640", "-f", folder]
        result = subprocess.run(command, capture_output=True, text=True)
        assert result.returncode == 2, result.stderr
        (line,) = result.stderr.strip().splitlines()
        assert line.startswith(f"bepal_zoo train: error: cannot write {folder}") and reason in line, line
        for path, _, files in os.walk(folder):
            assert not [f for f in files if f.endswith(".tmp")], (path, files)  # no half-written file is left
    plan = tmp_path / "plan.yml"
    runs = [{"algo": "tarmac", "env": "pp"}]
    plan.write_text(yaml.safe_dump({"name": "ro", "log_folder": f"{read_only}/runs", "runs": runs}))
    result = subprocess.run([sys.executable, "-m", "bepal_zoo.campaign", str(plan)], capture_output=True, text=True)
    assert result.returncode == 2 and result.stderr.strip() == (
        f"bepal_zoo campaign: error: {run_folder.unwritable(OSError(30, 'Read-only file system', f'{read_only}/runs'))}"
    )


def test_a_write_that_fails_names_the_file_it_was_for(tmp_path, monkeypatch):
    def full(_fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError) as error:
        with run_folder.atomic_open(str(tmp_path / "evaluations.npz")) as file:
            file.write(b"x")
    assert error.value.filename == str(tmp_path / "evaluations.npz") and os.listdir(tmp_path) == []
    assert "cannot write " + str(tmp_path / "evaluations.npz") in run_folder.unwritable(error.value)
    assert run_folder.unwritable(OSError(2, "No such file or directory")) is None  # not a folder that is full
