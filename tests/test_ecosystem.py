"""rl-baselines3-zoo habits: its flags, a console command, extra env packages, a wheel that trains outside a checkout."""

import csv
import importlib
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap

import numpy as np
import pytest
import yaml

from bepal_envs import ENV_SPECS, make_game, register_env
from bepal_envs.predator_prey import PredatorPrey, PredatorPreyConfig
from bepal_zoo import BEPAL, cli
from bepal_zoo.train import train

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = ["--seed", "1", "--verbose", "1", "--num-threads", "1", "--eval-freq", "-1"]


def logged_steps(run):
    with open(os.path.join(run, "progress.csv")) as file:
        return [int(float(row["time/total_timesteps"])) for row in csv.DictReader(file) if row["time/total_timesteps"]]


def test_rl_zoo_flags_params_progress_device_and_log_interval(tmp_path, capsys):
    argv = ["--algo", "tarmac", "--env", "pp", "-n", "1280", "-f", str(tmp_path), *TINY]
    run = train([*argv, "-params", "n_envs:8", "batch_size:4", "-P", "--device", "cpu", "--log-interval", "2"])
    out = capsys.readouterr().out
    assert "Hyperparameters of tarmac on pp:" in out and "batch_size: 4" in out and "n_timesteps: 1280" in out
    assert f"Seed: 1; run folder: {run}" in out
    assert logged_steps(run) == [640, 1280]  # 4 rollouts of 8 games x 40 steps, logged every 2nd
    assert str(BEPAL.load(os.path.join(run, "pp.zip")).device) == "cpu"
    with pytest.raises(SystemExit):  # an argparse error naming torch's device types
        train([*argv, "--device", "tpu"])
    error = capsys.readouterr().err.splitlines()[-1]
    assert "--device" in error and "cuda" in error and "tpu" in error, error


def test_env_packages_register_an_env_id_for_the_commands(tmp_path, monkeypatch, request, capsys):
    package = tmp_path / "my_envs.py"
    package.write_text(
        textwrap.dedent(
            """
            from bepal_envs import register_env
            from bepal_envs.predator_prey import PredatorPrey, PredatorPreyConfig

            register_env("pp-5x5", PredatorPrey, PredatorPreyConfig, {"grid_size": 5, "n_predators": 2, "max_steps": 10})
            """
        )
    )
    conf = tmp_path / "tarmac.yml"
    conf.write_text(
        yaml.safe_dump({"pp-5x5": {"n_envs": 4, "n_steps": 10, "n_timesteps": 80, "policy_kwargs": {"hidden_size": 8}}})
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    request.addfinalizer(lambda: (ENV_SPECS.pop("pp-5x5", None), sys.modules.pop("my_envs", None)))
    argv = ["--algo", "tarmac", "--env", "pp-5x5", "-conf", str(conf), "-f", str(tmp_path / "logs"), *TINY]
    with pytest.raises(SystemExit):  # unknown without the package
        train(argv)
    assert "'pp-5x5'" in capsys.readouterr().err.splitlines()[-1]
    run = train([*argv, "--env-packages", "my_envs"])
    assert BEPAL.load(os.path.join(run, "pp-5x5.zip")).observation_space.shape[0] == 2
    assert make_game("pp-5x5", 1).config.grid_size == 5
    register_env("pp-5x5", PredatorPrey, PredatorPreyConfig, {"grid_size": 5, "n_predators": 2, "max_steps": 10})  # same
    with pytest.raises(ValueError, match="env id 'pp' is taken by PredatorPrey; choose another id"):
        register_env("pp", PredatorPrey, PredatorPreyConfig, {"grid_size": 7})
    ENV_SPECS.pop("pp-5x5")
    with pytest.raises(SystemExit) as exit_:
        train([*argv, "--env-packages", "no_such_module"])
    assert exit_.value.code == 2  # as argparse's own errors
    assert "error: --env-packages no_such_module: No module named 'no_such_module'" in capsys.readouterr().err


def test_every_command_that_takes_an_env_id_takes_env_packages():
    """An env id of one's own must be usable wherever an id is: each command's ``--env`` comes with ``--env-packages``."""
    lacking = []
    for command, (module, _) in cli.COMMANDS.items():
        build_parser = getattr(importlib.import_module(module), "build_parser", None)
        options = {option for action in build_parser()._actions for option in action.option_strings} if build_parser else set()
        if "--env" in options and "--env-packages" not in options:
            lacking.append(command)
    assert not lacking


def test_a_model_of_an_env_of_ones_own_is_played_back_with_the_same_env_packages(tmp_path):
    (tmp_path / "my_envs2.py").write_text(
        "from bepal_envs import register_env\n"
        "from bepal_envs.predator_prey import PredatorPrey, PredatorPreyConfig\n"
        "register_env('pp-6x6', PredatorPrey, PredatorPreyConfig, {'grid_size': 6, 'n_predators': 2, 'max_steps': 10})\n"
    )
    conf = tmp_path / "tarmac.yml"
    conf.write_text(yaml.safe_dump({"pp-6x6": {"n_envs": 4, "n_steps": 10, "n_timesteps": 80}}))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    logs = str(tmp_path / "logs")
    common = ["--algo", "tarmac", "--env", "pp-6x6", "-f", logs]

    def run(module, *argv):
        return subprocess.run([sys.executable, "-m", module, *argv], capture_output=True, text=True, env=env, timeout=300)

    trained = run("bepal_zoo.train", *common, "-conf", str(conf), "--env-packages", "my_envs2", "--eval-freq", "-1")
    assert trained.returncode == 0, trained.stderr
    played = run("bepal_zoo.enjoy", *common, "--no-render", "--n-episodes", "2", "--env-packages", "my_envs2")
    assert played.returncode == 0, played.stderr
    refused = run("bepal_zoo.enjoy", *common, "--no-render", "--n-episodes", "2")
    assert refused.returncode == 2 and "'pp-6x6'" in refused.stderr.strip().splitlines()[-1]


@pytest.mark.filterwarnings("ignore:'bepal_zoo:RuntimeWarning")  # runpy, on modules this test process imported
def test_the_console_command_runs_each_module_as_python_dash_m(capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", list(sys.argv))
    cli.main(["--help"])
    assert "train" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_:
        cli.main(["trian"])
    assert exit_.value.code == 2 and "unknown command 'trian'; valid choices: train, enjoy" in capsys.readouterr().err
    for command, (module, _) in cli.COMMANDS.items():
        with pytest.raises(SystemExit) as exit_:
            cli.main([command, "--help"])
        assert exit_.value.code == 0, command
        assert f"usage: bepal_zoo {command}" in capsys.readouterr().out, module
    script = os.path.join(sysconfig.get_path("scripts"), "bepal_zoo")
    assert os.path.isfile(script) or shutil.which("bepal_zoo"), "pip install -e . installs the bepal_zoo script"


def test_every_command_names_itself_one_way_however_it_was_started():
    import importlib.util

    for name, (module, _) in cli.COMMANDS.items():
        path = importlib.util.find_spec(module).origin  # sys.argv[0] under python -m <module>
        assert cli.command_name(path) == f"bepal_zoo {name}"
        assert cli.command_name(f"bepal_zoo {name}") == f"bepal_zoo {name}"  # through the console command
    assert cli.command_name("/usr/bin/pytest") == "bepal_zoo"


@pytest.mark.parametrize(
    "argv, prefix",
    [
        (["-m", "bepal_zoo.train", "--algo", "nope", "--env", "pp"], "bepal_zoo train: error: argument --algo"),
        (["-m", "bepal_zoo.train", "--algo", "bepal", "--env", "pp", "--hyperparams", "gamma:2"], "bepal_zoo train: error: "),
        (["-m", "bepal_zoo.campaign", "no-such-plan.yml"], "bepal_zoo campaign: error: "),
        (["-m", "bepal_zoo.cli", "enjoy", "--algo", "bepal", "--env", "pp", "-f", "nowhere"], "bepal_zoo enjoy: error: "),
    ],
)
def test_an_error_is_one_line_with_one_prefix(tmp_path, argv, prefix):
    result = subprocess.run([sys.executable, *argv], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].startswith(prefix), result.stderr


def test_the_console_command_lists_its_commands_without_loading_torch():
    code = "import sys; from bepal_zoo import cli; cli.main(['--help']); print('torch' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.stdout.strip().splitlines()[-1] == "False" and "commands:" in result.stdout


def test_enjoy_finds_the_zoo_of_the_checkout_from_another_directory(tmp_path):
    command = [sys.executable, "-m", "bepal_zoo.cli", "enjoy", "--algo", "bepal", "--env", "pp", "--no-render"]
    command += ["--n-episodes", "2", "--n-envs", "2"]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "steps_to_capture" in result.stdout


def test_a_wheel_installed_outside_the_checkout_trains_with_its_hyperparams(tmp_path):
    wheels, target = tmp_path / "wheels", tmp_path / "site"
    build = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(wheels), ROOT]
    subprocess.run(build, check=True, capture_output=True, timeout=300)
    wheel = next(wheels.glob("bepal_zoo-*.whl"))
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)], check=True
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    code = "import bepal_zoo, sys; from bepal_zoo.train import train; print(bepal_zoo.__file__); train(sys.argv[1:])"
    argv = ["--algo", "tarmac", "--env", "pp", "-n", "320", "-f", str(tmp_path / "logs"), *TINY, "-params", "n_envs:8"]
    result = subprocess.run([sys.executable, "-c", code, *argv], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.splitlines()[0].startswith(str(target))  # the wheel's package, not the checkout's
    assert os.path.isfile(tmp_path / "logs" / "tarmac" / "pp_1" / "pp.zip")


# ------------------------------------------------------------------------------------------ SB3's tools
def test_sb3_tools_called_the_plain_way_on_a_team_env(recwarn):
    """SB3's evaluate_policy, VecMonitor, VecNormalize and EvalCallback on the team env itself, as SB3 users
    call them: its step gives the team reward (B,); BEPAL trains on step_team's per-agent rewards."""
    from stable_baselines3.common.callbacks import EvalCallback, StopTrainingOnRewardThreshold
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from bepal_envs import make_vec_env
    from bepal_zoo.common.callbacks import TeamEvalCallback
    from bepal_zoo.common.team_view import TeamRewardView

    model = BEPAL("TarMACPolicy", make_vec_env("pp", 4, seed=0), n_steps=10, seed=0)
    returns, lengths = evaluate_policy(model, make_vec_env("pp", 4, seed=1), n_eval_episodes=8, return_episode_rewards=True)
    assert len(returns) == 8 and lengths == [40] * 8 and all(-10.1 < r < 0.6 for r in returns)  # 5 x 40 x -0.05 ..
    monitored = VecMonitor(make_vec_env("pp", 4, seed=1))
    monitored_returns = evaluate_policy(model, monitored, n_eval_episodes=8, return_episode_rewards=True)[0]
    np.testing.assert_allclose(sorted(monitored_returns), sorted(returns), rtol=1e-5)  # VecMonitor's own sums
    normalized = VecNormalize(make_vec_env("pp", 4, seed=1), norm_obs=False)
    assert normalized.step(np.zeros((4, 5), dtype=np.int64))[1].shape == (4,)
    view = TeamRewardView(make_vec_env("pp", 4, seed=1))  # the former adapter still works, as a pass-through
    assert evaluate_policy(model, view, n_eval_episodes=8, return_episode_rewards=True)[0] == returns
    assert repr(view) == "TeamRewardView(TeamVecEnv('pp', n_envs=4, n_agents=5))"
    with pytest.raises(ValueError, match=r"not wrapped"):  # a wrapper would not see the per-agent rewards
        BEPAL("TarMACPolicy", VecNormalize(make_vec_env("pp", 4)), n_steps=10)

    for callback in (
        # SB3 counts eval_freq in steps of the vector env (4 games each), ours in env-steps
        EvalCallback(make_vec_env("pp", 4, seed=1), eval_freq=10, n_eval_episodes=4,
                     callback_on_new_best=StopTrainingOnRewardThreshold(-1e9)),
        TeamEvalCallback(make_vec_env("pp", 4, seed=1), eval_freq=40, n_eval_episodes=4, verbose=0,
                         callback_on_new_best=StopTrainingOnRewardThreshold(-1e9)),
    ):  # fmt: skip
        model.learn(4000, callback=callback)
        assert model.num_timesteps == 40, type(callback).__name__  # stopped at the first evaluation: a new best
    assert not [w for w in recwarn if "object at 0x" in str(w.message)], [str(w.message) for w in recwarn]


def test_supersuit_path_to_sb3_trains_ppo_on_the_parallel_env():
    import supersuit as ss
    from stable_baselines3 import PPO

    from bepal_envs import make_env

    env = make_env("pp")
    assert env.state_space.shape == env.state().shape == (12,)  # 5 predators and the prey, (row, col)
    venv = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 1, num_cpus=0, base_class="stable_baselines3")
    model = PPO("MlpPolicy", venv, n_steps=80, batch_size=80, n_epochs=1)  # seed=: SuperSuit's wrapper has no seed()
    model.learn(400)
    assert model.ep_info_buffer and {"r", "l"} <= set(model.ep_info_buffer[0])
    assert model.ep_info_buffer[0]["l"] == 40
