import os
import re
import shlex
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch as th
import yaml
from threadpoolctl import threadpool_info, threadpool_limits

from bepal_envs import ENV_SPECS, make_vec_env
from bepal_zoo import BEPAL
from bepal_zoo.cli_args import parse_key_values
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.train import train
from bepal_zoo.presets import ALGOS, belief_env_kwargs, hyperparams_dir, parse_schedule, read_hyperparams, split_hyperparams


def run(tmp_path, *extra, algo="bepal", env="pp"):
    argv = ["--algo", algo, "--env", env, "-f", str(tmp_path), "--seed", "0", "--verbose", "0", "--hyperparams", "n_envs:8"]
    return train([*argv, *extra])


def test_cli_trains_and_writes_the_run_folder(tmp_path):
    folder = run(tmp_path, "-n", "3200", "--eval-freq", "1600", "--eval-episodes", "8", "--save-freq", "1600")
    assert folder == os.path.join(str(tmp_path), "bepal", "pp_1")
    names = set(os.listdir(folder))
    assert {"pp.zip", "best_model.zip", "evaluations.npz", "progress.csv", "rl_model_1600_steps.zip", "pp"} <= names
    assert {"config.yml", "args.yml", "command.txt"} <= set(os.listdir(os.path.join(folder, "pp")))
    evaluations = np.load(os.path.join(folder, "evaluations.npz"))
    assert evaluations["results"].shape == (2, 8) and evaluations["steps_to_capture"].shape == (2, 8)
    config = yaml.safe_load(open(os.path.join(folder, "pp", "config.yml")))
    assert config["n_envs"] == 8 and config["aux_coef"] > 0
    assert "--algo bepal" in open(os.path.join(folder, "pp", "command.txt")).read()
    model = BEPAL.load(os.path.join(folder, "pp.zip"))
    assert model.num_timesteps >= 3200
    # a second run gets the next id; --trained-agent continues training
    again = run(tmp_path, "-n", "640", "--eval-freq", "-1", "--trained-agent", os.path.join(folder, "pp.zip"))
    assert again.endswith("pp_2") and BEPAL.load(os.path.join(again, "pp.zip")).num_timesteps >= 3200 + 640
    model_path = os.path.join(folder, "pp.zip")
    # another preset's or env's model is refused before it is loaded, naming both
    with pytest.raises(ValueError, match=r"is a bepal model \(TarMACPolicy, belief loss on\), not one of --algo magic"):
        run(tmp_path, "-n", "320", "--eval-freq", "-1", "--trained-agent", model_path, algo="magic")
    with pytest.raises(ValueError, match=r"is a bepal model .*, not one of --algo tarmac: pass --algo bepal"):
        run(tmp_path, "-n", "320", "--eval-freq", "-1", "--trained-agent", model_path, algo="tarmac")
    with pytest.raises(ValueError, match=r"trained on pp \(observations \(5, 38\)\); --env pp-obstacles has observations"):
        run(tmp_path, "-n", "320", "--eval-freq", "-1", "--trained-agent", model_path, env="pp-obstacles")
    checkpoint = os.path.join(folder, "rl_model_1600_steps.zip")  # the env of a checkpoint: its run's config
    with pytest.raises(ValueError, match=r"trained on pp \(observations"):
        run(tmp_path, "-n", "320", "--eval-freq", "-1", "--trained-agent", checkpoint, env="tj-easy")


def test_tensorboard_and_progress_bar(tmp_path, monkeypatch):
    bars = []
    learn = BEPAL.learn
    monkeypatch.setattr(BEPAL, "learn", lambda self, *a, **k: bars.append(k.get("progress_bar")) or learn(self, *a, **k))
    folder = run(tmp_path, "-n", "320", "--eval-freq", "-1", "-tb", str(tmp_path / "tb"), "--progress", env="tj-easy")
    assert bars == [True]
    events = [f for _, _, files in os.walk(tmp_path / "tb") for f in files if f.startswith("events.out.tfevents")]
    assert events and os.path.isfile(os.path.join(folder, "tj-easy.zip"))


def test_baseline_preset_has_no_belief_loss(tmp_path):
    folder = run(tmp_path, "-n", "320", "--eval-freq", "-1", algo="tarmac", env="tj-easy")
    model = BEPAL.load(os.path.join(folder, "tj-easy.zip"))
    assert model.aux_coef == 0 and model.policy.comm_type == "tarmac"


@pytest.mark.parametrize("algo", list(ALGOS))
def test_every_algo_has_hyperparams_for_every_env_id(algo):
    table = yaml.safe_load(open(os.path.join(hyperparams_dir(), f"{algo}.yml")))
    for env_id in ENV_SPECS:
        zoo, kwargs = split_hyperparams(algo, dict(table[env_id]))
        assert zoo["n_timesteps"] > 0 and (kwargs["aux_coef"] > 0) == ALGOS[algo]["aux"]
    # the parametric warehouse ids share the rware settings
    assert read_hyperparams(algo, "rware-small-6ag") == table["rware"]


def test_bad_names_list_the_valid_ones(tmp_path, capsys):
    with pytest.raises(ValueError, match="n_epoch") as err:
        split_hyperparams("bepal", {"n_epoch": 3})
    assert "n_epochs" in str(err.value)
    with pytest.raises(ValueError, match="tarmac"):
        read_hyperparams("tarmc", "pp")
    with pytest.raises(SystemExit):
        train(["--algo", "bepal", "--env", "pp-movin"])
    error = capsys.readouterr().err.splitlines()[-1]
    assert "'pp-movin'" in error and "pp-moving" in error  # the bad id and the valid ones
    with pytest.raises(SystemExit):
        train(["--algo", "bepal", "--env", "rware-huge-4ag"])
    error = capsys.readouterr().err.splitlines()[-1]
    assert "'rware-huge-4ag'" in error and "tiny" in error  # the sizes rware has
    with pytest.raises(ValueError, match="aux_coef must be > 0"):
        split_hyperparams("bepal", {"aux_coef": 0})


def test_a_grid_loss_without_a_grid_target_is_refused_when_settings_are_read(tmp_path):
    pp = read_hyperparams("bepal", "pp")
    assert pp["grid_coef"] > 0 and split_hyperparams("bepal", pp, "pp")
    with pytest.raises(ValueError, match=r"needs the grid target, which env_kwargs belief_grid: False turns off; leave"):
        split_hyperparams("bepal", {**pp, "env_kwargs": {"belief_grid": False}}, "pp")
    with pytest.raises(ValueError, match=r"which tj-hard has not; set grid_coef: 0\.0, or use one of pp, "):
        split_hyperparams("bepal", {**read_hyperparams("bepal", "tj-hard"), "grid_coef": 0.1}, "tj-hard")
    # a baseline never decodes, whatever its grid_coef says
    split_hyperparams("tarmac", {"grid_coef": 0.1}, "tj-hard")
    with pytest.raises(ValueError, match=r"grid_coef 0\.5 needs a grid belief target"):  # before any env is made
        train(["--algo", "bepal", "--env", "tj-easy", "--hyperparams", "grid_coef:0.5", "-n", "64", "-f", str(tmp_path)])


def test_schedules_are_parsed_without_eval():
    assert parse_schedule("learning_rate", 3e-4) == 3e-4
    linear = parse_schedule("learning_rate", "lin_1e-3")
    assert linear(1.0) == pytest.approx(1e-3) and linear(0.0) == 0.0
    step = parse_schedule("teacher_prob", {"step": [1.0, 0.25]})
    assert step(0.9) == 1.0 and step(0.5) == 0.0
    between = parse_schedule("learning_rate", {"linear": [1e-3, 1e-4]})
    assert (
        between(1.0) == pytest.approx(1e-3) and between(0.5) == pytest.approx(5.5e-4) and between(0.0) == pytest.approx(1e-4)
    )
    # the authors' teacher probability 1 / (1 + exp(epoch - 6000)) over 8001 epochs (0.75 of them: 6000.75)
    sigmoid = parse_schedule("teacher_prob", {"sigmoid": [0.75, 1 / 8001]})
    for epoch in (0, 5990, 6000, 6010, 8000):
        assert sigmoid(1.0 - epoch / 8001) == pytest.approx(1 / (1 + np.exp(epoch - 6000.75)), abs=1e-9)
    assert sigmoid(1.0) == pytest.approx(1.0) and sigmoid(0.25) == pytest.approx(0.5) and sigmoid(0.0) == 0.0
    with pytest.raises(ValueError, match="Bad schedule"):
        parse_schedule("learning_rate", "__import__('os')")


def test_curriculum_moves_env_parameters_during_training(tmp_path):
    folder = run(
        tmp_path,
        "-n",
        "1600",
        "--eval-freq",
        "-1",
        "--hyperparams",
        "n_envs:8",
        "curriculum:{add_rate: [0.1, 0.3, 0.5]}",
        env="tj-easy",
    )
    import csv

    rows = list(csv.DictReader(open(os.path.join(folder, "progress.csv"))))
    rates = [float(r["curriculum/add_rate"]) for r in rows if r.get("curriculum/add_rate")]
    assert rates[0] == pytest.approx(0.1) and rates[-1] == pytest.approx(0.3) and rates == sorted(rates)


def test_set_param_rejects_unknown_fields():
    from bepal_envs import make_game

    game = make_game("tj-easy", 1)
    game.set_param("add_rate", 0.5)
    assert game.config.add_rate == 0.5
    with pytest.raises(ValueError, match="add_rate"):
        game.set_param("addrate", 0.5)


def test_benchmark_runs(capsys):
    from bepal_zoo.speed import main as benchmark

    benchmark(["--envs", "tj-easy", "--n-envs", "4", "--iterations", "1", "--num-threads", "1", "--n-epochs", "2"])
    row = re.search(r"^tj-easy\s+([\d,]+)\s+([\d,]+)\s+([\d,]+)\s+([\d.]+)", capsys.readouterr().out, re.M)
    assert row, "no speed row for tj-easy"
    env_only, rollout, training, ratio = (float(x.replace(",", "")) for x in row.groups())
    assert env_only > rollout > training > 0 and 0 < ratio < 1  # each stage adds work


def test_benchmark_profiles_one_update_by_op_kind(capsys):
    from bepal_zoo.speed import main as benchmark

    # a short rollout: building torch.profiler's table from the recorded ops took most of the test's time
    argv = ["--envs", "pp", "--n-envs", "4", "--n-steps", "10", "--iterations", "1", "--num-threads", "1", "--n-epochs", "2"]
    benchmark([*argv, "--profile-update", "5"])
    out = capsys.readouterr().out
    assert re.search(r"one update \(40 env-steps, 2 epochs\): [\d.]+ s profiled", out)
    table = out[out.index("Self CPU %") :]
    assert "aten::mm" in table or "aten::addmm" in table  # the linear layers' products
    rows = table.split("\n")[2:]  # after the header and its rule, up to the closing rule
    assert len(rows[: next(i for i, line in enumerate(rows) if line.startswith("---"))]) == 5


def test_benchmark_passes_env_kwargs_to_the_games():
    from bepal_zoo.speed import make_model

    model = make_model("tj-easy", 4, None, 8, "tarmac", env_kwargs={"add_rate": 0.05})
    assert model.get_env().game.config.add_rate == 0.05
    model.get_env().close()
    graph = make_model("pp", 4, None, 8, "magic", comm_kwargs={"graph": "complete"})  # --comm-kwargs graph:complete
    assert graph.policy.comm.graph == "complete"
    graph.get_env().close()


def test_env_benchmark_runs(capsys):
    from bepal_envs.speed import main as benchmark

    benchmark(["--envs", "pp", "tj-easy", "--n-envs", "4", "--steps", "45", "--single-steps", "45"])
    out = capsys.readouterr().out
    assert "pp " in out and "steps_to_capture=40" in out and "collisions=" in out


def test_run_folders_are_reserved_atomically(tmp_path):
    from bepal_zoo.runs import reserve_run_folder

    first, second = reserve_run_folder(str(tmp_path), "pp"), reserve_run_folder(str(tmp_path), "pp")
    assert first.endswith("pp_1") and second.endswith("pp_2")  # reserved at once, before anything is written
    os.makedirs(tmp_path / "pp_3")  # a folder another process just created
    assert reserve_run_folder(str(tmp_path), "pp").endswith("pp_4")


def test_rware_trains_end_to_end_with_the_teacher_warm_up(tmp_path):
    folder = run(
        tmp_path,
        *("env_kwargs:{max_steps: 20}", "n_steps:10", "batch_size:4", "teacher_steps:160"),  # more --hyperparams
        *("-n", "320", "--eval-freq", "160", "--eval-episodes", "2", "--progress"),
        env="rware-tiny-2ag",
    )
    evaluations = np.load(os.path.join(folder, "evaluations.npz"))
    assert evaluations["deliveries_per_agent"].shape == (2, 2)
    model = BEPAL.load(os.path.join(folder, "rware-tiny-2ag.zip"))
    assert model.teacher_steps == 160 and model.imitation_coef == 5.0  # the preset's DAgger warm-up, saved with it
    assert model.imitate_own_steps and not model.teacher_policy_gradient and model.teacher_prob == 0.5


def test_set_num_threads_limits_torch_and_numpy_blas():
    before = th.get_num_threads()
    with threadpool_limits(limits=None, user_api="blas"):  # restores the BLAS pools' sizes on exit
        try:
            set_num_threads(1)
            assert th.get_num_threads() == 1
            blas = [pool for pool in threadpool_info() if pool["user_api"] == "blas"]
            assert blas and all(pool["num_threads"] == 1 for pool in blas)
            with pytest.raises(ValueError, match="num_threads must be at least 1, got 0"):
                set_num_threads(0)
        finally:
            th.set_num_threads(before)


def test_key_value_options_name_the_bad_item_and_option():
    from bepal_zoo.cli_args import parse_key_values

    assert parse_key_values(["n_workers:1", "env_kwargs:{a: 2}"]) == {"n_workers": 1, "env_kwargs": {"a": 2}}
    with pytest.raises(ValueError, match="Bad --env-kwargs item 'bogus': expected key:value"):
        parse_key_values(["bogus"], "--env-kwargs")


def test_protocol_paper_and_greedy_evaluations_from_the_command_line(tmp_path, monkeypatch):
    from bepal_zoo.common import callbacks

    greedy = []
    evaluate = callbacks.evaluate_team_policy
    monkeypatch.setattr(callbacks, "evaluate_team_policy", lambda *a, **k: greedy.append(a[3]) or evaluate(*a, **k))
    argv = ["--algo", "tarmac", "--env", "pp", "--protocol", "paper", "-n", "640", "--seed", "1", "-f", str(tmp_path)]
    run = train(
        [*argv, "-params", "n_envs:8", "--eval-freq", "320", "--eval-episodes", "4", "--deterministic-eval", "--verbose", "0"]
    )
    with open(os.path.join(run, "pp", "config.yml")) as file:
        config = yaml.safe_load(file)
    assert config["gamma"] == 1.0 and config["n_epochs"] == 1 and config["clip_range"] is None
    assert (
        config["policy_kwargs"]["optimizer_class"] == "rmsprop" and config["policy_kwargs"]["comm_kwargs"]["authors_masking"]
    )
    model = BEPAL.load(os.path.join(run, "pp.zip"))
    assert model.policy.comm.authors_masking and model.n_epochs == 1
    assert greedy == [True, True]  # both evaluations played greedy actions


def preset_model(algo, env, protocol="zoo"):
    """A model of ``algo``'s preset on 2 games of ``env``, made as train makes it (the grid target where its loss is on)."""
    zoo, kwargs = split_hyperparams(algo, read_hyperparams(algo, env, protocol=protocol), env)
    env_kwargs = belief_env_kwargs(env, zoo.get("env_kwargs", {}), kwargs)
    return BEPAL(zoo["policy"], make_vec_env(env, 2, seed=0, **env_kwargs), **kwargs)


@pytest.mark.parametrize("algo", list(ALGOS))
def test_every_paper_protocol_entry_builds_the_authors_training(algo):
    """hyperparams/paper/<algo>.yml: REINFORCE-style updates with RMSprop, on every env id it lists."""
    with open(os.path.join(hyperparams_dir(), "paper", f"{algo}.yml")) as file:
        envs = list(yaml.safe_load(file))
    assert {"pp", "pp-obstacles", "pp-moving", "tj-hard", "tj-hard-add0.1", "rware"} <= set(envs)
    for env in envs:
        model = preset_model(algo, env, "paper")
        assert model.n_epochs == 1 and model.clip_range is None and model.gamma == (0.99 if env == "rware" else 1.0)
        optimizer = model.policy.optimizer
        assert isinstance(optimizer, th.optim.RMSprop) and optimizer.defaults["alpha"] == 0.97
        assert (model.aux_coef > 0) == ALGOS[algo]["aux"]
        if model.policy.comm_type == "tarmac":
            assert model.policy.comm.authors_masking
    with pytest.raises(ValueError, match="Unknown protocol 'authors'; valid choices: paper, zoo"):
        read_hyperparams(algo, "pp", protocol="authors")


# the authors' belief weights per element of their summed squared errors (their code's
# loss: PP 0.5 * vector +
# 0.01 / N * grid, TJ vector / (N (N + 2)), RWARE 0.01 * vector)
AUTHORS_VECTOR_WEIGHT = {"pp": lambda n: 0.5, "tj-hard": lambda n: 1 / (n * (n + 2)), "rware": lambda n: 0.01}


@pytest.mark.parametrize("algo", ["bepal", "bepal_graph"])
@pytest.mark.parametrize("env", list(AUTHORS_VECTOR_WEIGHT))
def test_paper_protocol_belief_weights_are_the_authors_per_element_on_our_targets(algo, env):
    """Our belief losses are means over the target's elements, theirs sums: a weight is theirs times our count."""
    model = preset_model(algo, env, "paper")
    n_agents, policy = model.env.n_agents, model.policy
    elements = int(np.prod(policy.vector_decoder.shape))
    assert model.vector_coef == pytest.approx(AUTHORS_VECTOR_WEIGHT[env](n_agents) * elements, rel=0.01)
    if policy.grid_decoder is not None:  # Predator-Prey
        channels, size = policy.grid_shape
        assert model.grid_coef == pytest.approx(0.01 / n_agents * channels * size * size) and model.grid_every == 1


@pytest.mark.parametrize("algo", ["bepal", "tarmac", "ic3net"])
def test_paper_protocol_learns_the_gate_on_traffic_junction(algo):
    """As the authors' TJ branch, whose belief targets and weights the protocol takes (the zoo forces it open)."""
    model = preset_model(algo, "tj-hard", "paper")
    assert model.policy.gated
    assert not preset_model(algo, "tj-hard").policy.gated


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("max_grad_norm:-1", "max_grad_norm must be a finite number > 0 or null (no clipping), got -1"),
        ("batch_size:-4", "batch_size must be an integer >= 1 (games per minibatch) or null, got -4"),
        ("n_epochs:0", "n_epochs must be an integer >= 1, got 0"),
        ("gamma:2", "gamma must be a finite number in [0, 1], got 2"),
        ("gae_lambda:1.5", "gae_lambda must be a finite number in [0, 1], got 1.5"),
        ("clip_range:-0.2", "clip_range must be a finite number > 0, a schedule or null (A2C), got -0.2"),
        ("n_envs:8.7", "n_envs must be an integer >= 1, got 8.7"),
        ("n_envs:abc", "n_envs must be an integer >= 1, got 'abc'"),
        ("n_steps:0", "n_steps must be an integer >= 1, got 0"),
        ("bptt_len:0", "bptt_len must be an integer >= 1, got 0"),
        ("grid_every:0", "grid_every must be an integer >= 1, got 0"),
        ("teacher_prob:1.5", "teacher_prob must be a probability in [0, 1] or a schedule, got 1.5"),
        ("imitate_own_steps:2", "imitate_own_steps must be true or false, got 2"),
        ("teacher_policy_gradient:never", "teacher_policy_gradient must be true or false, got 'never'"),
    ],
)
def test_a_setting_outside_its_valid_values_is_refused_naming_it(tmp_path, item, message):
    with pytest.raises(ValueError, match=re.escape(f"hyperparameter {message}")):
        run(tmp_path, "-n", "320", "--eval-freq", "-1", "--hyperparams", item)
    assert not os.path.exists(tmp_path / "bepal")  # nothing trained, no run folder


@pytest.mark.parametrize("flags", [["-n", "0"], ["-n", "-5"], ["--eval-episodes", "0"]])
def test_counts_below_one_are_argparse_errors(tmp_path, flags, capsys):
    with pytest.raises(SystemExit):
        run(tmp_path, *flags)
    assert "is not >= 1" in capsys.readouterr().err


def test_a_run_without_seed_draws_one_and_saves_it(tmp_path, capsys):
    argv = ["--algo", "tarmac", "--env", "pp", "-f", str(tmp_path), "--verbose", "0", "-n", "320", "--eval-freq", "-1"]
    folder = train([*argv, "--hyperparams", "n_envs:8"])
    seed = yaml.safe_load(open(os.path.join(folder, "pp", "config.yml")))["seed"]
    assert isinstance(seed, int) and f"--seed {seed} repeats this run" in capsys.readouterr().out
    assert yaml.safe_load(open(os.path.join(folder, "pp", "args.yml")))["seed"] == seed


def test_env_kwargs_merge_over_the_yaml_and_eval_env_kwargs_leave_the_training_env_alone(tmp_path):
    folder = run(
        tmp_path,
        "-n",
        "320",
        "--eval-freq",
        "320",
        "--eval-episodes",
        "2",
        "--hyperparams",
        "n_envs:8",
        "env_kwargs:{n_obstacles: 3}",
        "--eval-env-kwargs",
        "moving_prey:true",
    )
    config = yaml.safe_load(open(os.path.join(folder, "pp", "config.yml")))
    # the grid loss's target is recorded with the env settings it was made with; no moving_prey
    assert config["env_kwargs"] == {"belief_grid": True, "n_obstacles": 3}
    folder = run(tmp_path, "-n", "320", "--eval-freq", "-1", "--env-kwargs", "n_obstacles:2")
    assert yaml.safe_load(open(os.path.join(folder, "pp", "config.yml")))["env_kwargs"]["n_obstacles"] == 2


def manager_for(argv):
    from bepal_zoo.exp_manager import ExperimentManager
    from bepal_zoo.train import build_parser

    args = build_parser().parse_args(argv)
    args.hyperparams = parse_key_values(args.hyperparams)
    args.env_kwargs = parse_key_values(args.env_kwargs, "--env-kwargs")
    args.eval_env_kwargs = parse_key_values(args.eval_env_kwargs, "--eval-env-kwargs")
    return ExperimentManager(args, argv)


@pytest.mark.parametrize("protocol", ["zoo", "paper"])
@pytest.mark.parametrize("algo", ["bepal", "bepal_graph"])
def test_the_grid_loss_asks_the_env_for_its_grid_target(algo, protocol):
    assert "belief_grid" not in read_hyperparams(algo, "pp", protocol=protocol).get("env_kwargs", {})  # no YAML flag
    manager = manager_for(["--algo", algo, "--env", "pp", "--seed", "1", "--protocol", protocol])
    assert manager.model_kwargs["grid_coef"] > 0
    for eval_env in (False, True):
        assert "belief_grid" in manager.create_envs(2, eval_env=eval_env).get_extras()
    assert manager.saved_config["env_kwargs"] == {"belief_grid": True}  # what enjoy and the tables make the env with


def test_an_env_without_the_grid_loss_is_made_without_the_grid():
    for argv in (["--algo", "tarmac"], ["--algo", "bepal", "--hyperparams", "grid_coef:0.0"]):
        manager = manager_for([*argv, "--env", "pp", "--seed", "1"])
        assert "belief_grid" not in manager.create_envs(2).get_extras()
        assert "env_kwargs" not in manager.saved_config
    # a tuning trial whose belief weights turn the grid loss on gets the target for its own model
    trial = {**manager.model_kwargs, "grid_coef": 0.01}
    assert "belief_grid" in manager.create_envs(2, model_kwargs=trial).get_extras()


def test_an_explicit_belief_grid_is_kept_and_one_turned_off_is_refused():
    manager = manager_for(["--algo", "bepal", "--env", "pp", "--env-kwargs", "belief_grid:true", "belief_grid_size:6"])
    assert manager.saved_config["env_kwargs"] == {"belief_grid": True, "belief_grid_size": 6}
    assert manager.create_envs(2).get_extras()["belief_grid"].shape[-1] == 6
    with pytest.raises(ValueError, match=r"^grid_coef 0\.0012 needs the grid target, which env_kwargs belief_grid: False"):
        manager_for(["--algo", "bepal", "--env", "pp", "--env-kwargs", "belief_grid:false"])


def test_the_speed_model_gets_the_grid_target_where_its_env_has_one():
    from bepal_zoo.speed import make_model

    pp, tj = make_model("pp", 2, 16, 8, "tarmac"), make_model("tj-easy", 2, 16, 8, "tarmac")
    assert "belief_grid" in pp.get_env().get_extras() and pp.policy.grid_decoder is not None
    assert "belief_grid" not in tj.get_env().get_extras() and tj.policy.grid_decoder is None


def test_a_run_folder_that_recorded_the_grid_target_resumes_and_loads_with_its_decoders(tmp_path):
    """Run folders written when the YAML set ``env_kwargs: {belief_grid: true}`` record it: the settings a
    resume compares are still theirs, and the checkpoint loads its grid decoder from the env made for it."""
    packed = os.path.join(os.path.dirname(__file__), "..", "docs", "results", "pp-zoo", "runs", "bepal_graph", "pp_1")
    folder = tmp_path / "pp_1"
    shutil.copytree(packed, folder, ignore=shutil.ignore_patterns("code.yml"))  # the settings, not the code, are tested
    assert yaml.safe_load(open(folder / "pp" / "config.yml"))["env_kwargs"] == {"belief_grid": True}
    shutil.copy(folder / "pp.zip", folder / "rl_model_2001920_steps.zip")  # a checkpoint to continue from
    recorded = shlex.split(open(folder / "pp" / "command.txt").read().splitlines()[-1])[3:]  # after "python -m ..."
    recorded[recorded.index("--run-folder") + 1] = str(folder)
    manager = manager_for([*recorded[: recorded.index("-n")], "-n", "2100000"])
    assert manager.resume_checkpoint() == (2001920, str(folder / "rl_model_2001920_steps.zip"))  # not refused
    model = manager.setup_experiment()
    assert model.num_timesteps == 2001920 and model.policy.grid_decoder is not None
    model.get_env().close()


def test_eval_env_kwargs_reach_the_evaluation_env_only():
    from bepal_zoo.exp_manager import ExperimentManager
    from bepal_zoo.train import build_parser

    argv = ["--algo", "tarmac", "--env", "pp", "--seed", "1", "--eval-env-kwargs", "moving_prey:true"]
    args = build_parser().parse_args(argv)
    args.hyperparams, args.env_kwargs, args.eval_env_kwargs = {}, {}, {"moving_prey": True}
    manager = ExperimentManager(args, argv)
    assert manager.create_envs(2, eval_env=True).game.config.moving_prey
    assert not manager.create_envs(2).game.config.moving_prey


def test_a_run_shorter_than_its_evaluation_interval_is_evaluated_at_its_end(tmp_path):
    folder = train(
        ["--algo", "tarmac", "--env", "pp", "--seed", "1", "-n", "640", "--eval-freq", "25000", "--eval-episodes", "4",
         "-f", str(tmp_path), "--num-threads", "1", "--hyperparams", "n_envs:8", "batch_size:4"]
    )  # fmt: skip
    assert list(np.load(os.path.join(folder, "evaluations.npz"))["timesteps"]) == [640]


@pytest.mark.skipif(th.cuda.is_available(), reason="this machine has a CUDA device")
def test_a_cuda_device_on_a_machine_without_one_is_refused_in_one_line(tmp_path):
    command = [sys.executable, "-m", "bepal_zoo.train", "--algo", "tarmac", "--env", "pp", "--device", "cuda"]
    refused = subprocess.run([*command, "-f", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2
    last = refused.stderr.strip().splitlines()[-1]  # argparse: its usage, then the one error line
    assert "argument --device: device 'cuda': this machine has no CUDA device" in last and last.endswith("use cpu or auto")
    assert not os.listdir(tmp_path)  # nothing trained, no run folder
