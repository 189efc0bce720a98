"""bepal_zoo.analysis.imitation: the teacher alone, models alone against it, and the memoryless bound."""

import numpy as np
import pytest
import torch as th

from bepal_envs import make_vec_env
from bepal_zoo.analysis.imitation import agreement, main, memoryless_bound, play_teacher
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.evaluation import evaluate_team_policy

th.set_num_threads(1)
SMALL = {"max_steps": 60, "n_workers": 1}


def always(action: int, n_games: int = 4) -> BEPAL:
    """A warehouse model that (practically) always takes ``action``."""
    env = make_vec_env("rware", n_games, seed=3, **SMALL)
    model = BEPAL("TarMACPolicy", env, n_steps=10, policy_kwargs={"hidden_size": 8}, seed=3)
    with th.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.fill_(-50.0)
        model.policy.action_net.bias[action] = 50.0
    return model


def test_the_teacher_alone_delivers_and_a_model_that_only_waits_does_not():
    env = make_vec_env("rware", 4, seed=3, **SMALL)
    teacher = play_teacher(env, 8)["deliveries"]
    assert len(teacher) == 8 and teacher.mean() > 1.0
    waiting = evaluate_team_policy(always(0).policy, make_vec_env("rware", 4, seed=3, **SMALL), 8)["deliveries"]
    assert waiting.sum() == 0


def test_agreement_is_the_share_of_steps_where_the_teacher_would_do_the_same():
    forward = always(1)
    measured = agreement(forward, make_vec_env("rware", 4, seed=5, **SMALL), 30)
    env, same = make_vec_env("rware", 4, seed=5, **SMALL), []  # the same games, played by hand
    env.reset()
    for _ in range(30):
        same.append(env.get_extras(belief_grid=False, teacher=True)["teacher_action"] == 1)
        env.step(np.ones((4, env.n_agents), dtype=np.int64))
    assert measured == pytest.approx(float(np.mean(same)))
    assert 0.0 < measured < 1.0


def test_the_memoryless_bound_finds_a_rule_in_the_observation_and_none_in_noise():
    rng = np.random.default_rng(0)
    observations = rng.normal(size=(200, 8, 2, 6)).astype(np.float32)
    rule = observations[..., :3].argmax(-1)  # the action is written in the observation
    rate, nll = memoryless_bound(observations, rule, epochs=30, hidden=32)
    assert rate > 0.9 and nll < 0.4
    # the sign of a product needs a hidden layer: a linear model (hidden 0) is left at chance
    product = (observations[..., 0] * observations[..., 1] > 0).astype(np.int64)
    assert memoryless_bound(observations, product, epochs=30, hidden=0)[0] < 0.65
    assert memoryless_bound(observations, product, epochs=30, hidden=32)[0] > 0.8
    noise = rng.integers(0, 3, size=rule.shape)
    rate, _ = memoryless_bound(observations, noise, epochs=30, hidden=32)
    assert rate < 0.5


def test_the_command_rows_and_its_errors(tmp_path, capsys):
    path = str(tmp_path / "forward.zip")
    always(1).save(path)
    out = tmp_path / "imitation.md"
    sizes = ["--env-kwargs", "max_steps:60", "n_workers:1"]
    main(
        [
            "--env",
            "rware",
            *sizes,
            "--models",
            path,
            "--episodes",
            "4",
            "--games",
            "4",
            "--agreement-steps",
            "10",
            "-o",
            str(out),
        ]
    )
    lines = out.read_text().splitlines()
    assert lines[2].startswith("| the teacher |") and lines[3].startswith(f"| {path} | 0.00 | 0.00 | 0.00 | 0.00 |")
    with pytest.raises(SystemExit):
        main(["--env", "pp", "--models", path])
    assert "--env pp has no teacher" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--env", "rware", "--models", str(tmp_path / "missing.zip")])
    assert "no model file" in capsys.readouterr().err
