import numpy as np
import pytest
import torch as th

from bepal_envs import make_vec_env
from bepal_zoo import BEPAL
from bepal_zoo.bepal.bepal import teacher_kl
from bepal_zoo.common.belief import GridDecoder, motion_targets, vector_targets
from bepal_zoo.common.buffers import TeamRolloutBuffer
from bepal_zoo.common.evaluation import evaluate_team_policy

PPO = {"n_epochs": 2, "batch_size": 4, "clip_range": 0.2, "gamma": 0.99, "gae_lambda": 0.95}


def make_model(env_id="pp", n_envs=8, seed=0, **kwargs):
    env = make_vec_env(env_id, n_envs, seed=seed, **kwargs.pop("env_kwargs", {}))
    kwargs.setdefault("n_steps", env.game.max_steps)
    kwargs.setdefault("policy_kwargs", {"hidden_size": 16})
    return BEPAL(kwargs.pop("policy", "TarMACPolicy"), env, seed=seed, **kwargs)


def test_gae_against_a_hand_computed_example():
    buffer = TeamRolloutBuffer(3, 1, 2, 1, th.device("cpu"), gamma=0.5, gae_lambda=0.5)
    buffer.rewards[:, 0, :] = [[1.0, 0.0], [2.0, 0.0], [3.0, 1.0]]
    buffer.values[:, 0, :] = [[0.5, 0.0], [1.0, 0.0], [2.0, 0.0]]
    buffer.alive[:] = True
    buffer.dones[:] = False
    buffer.alive[1:, 0, 1] = [False, True]  # agent 1 leaves after step 0 and a new agent enters at step 2
    buffer.starts[2, 0, 1] = True
    buffer.compute_returns_and_advantage(np.array([[4.0, 9.0]]), np.array([[True, True]]), np.array([[False, False]]))
    # agent 0: deltas d2 = 3 + .5*4 - 2 = 3, d1 = 2 + .5*2 - 1 = 2, d0 = 1 + .5*1 - .5 = 1
    # A2 = 3, A1 = 2 + .25*3 = 2.75, A0 = 1 + .25*2.75 = 1.6875
    assert np.allclose(buffer.advantages[:, 0, 0], [1.6875, 2.75, 3.0])
    # agent 1: leaves after step 0 (no bootstrap), absent at 1, new at 2 with a bootstrap of 9
    assert np.allclose(buffer.advantages[:, 0, 1], [0.0, 0.0, 1.0 + 0.5 * 9.0])
    assert np.allclose(buffer.returns, buffer.advantages + buffer.values)


def test_gae_lambda_one_gamma_one_is_monte_carlo():
    buffer = TeamRolloutBuffer(4, 1, 1, 1, th.device("cpu"), gamma=1.0, gae_lambda=1.0)
    buffer.rewards[:, 0, 0] = [1.0, 2.0, 3.0, 4.0]
    buffer.values[:, 0, 0] = [0.3, 0.1, 0.2, 0.4]
    buffer.alive[:] = True
    buffer.dones[1, 0] = True  # episode ends after step 1
    buffer.compute_returns_and_advantage(np.zeros((1, 1)), np.ones((1, 1), bool), np.ones((1, 1), bool))
    assert np.allclose(buffer.returns[:, 0, 0], [3.0, 2.0, 7.0, 4.0])


def test_motion_targets_look_ahead_and_stop_at_the_episode_end():
    T = 8
    positions = np.arange(T, dtype=np.float32)[:, None, None, None] * np.ones((T, 1, 1, 2), dtype=np.float32)
    starts = np.zeros((T, 1), dtype=bool)
    starts[0] = starts[6] = True
    motion = motion_targets(positions, starts, horizon=5)[:, 0, 0, 0]
    # episode 0..5: t' = min(t+5, 5); episode 6..7: t' = 7 (buffer end)
    assert np.allclose(motion, [1.0, 0.8, 0.6, 0.4, 0.2, 0.0, 0.2, 0.0])


def test_car_targets_carry_identity_action_and_presence():
    T, N = 2, 3
    targets = vector_targets(
        "cars",
        np.zeros((T, 1, N, 2), np.float32),
        np.ones((T, 1), bool),
        np.array([[[1, 0, 1]]] * T),
        np.array([[[True, False, True]]] * T),
    )
    assert targets.shape == (T, 1, N, N + 4)
    assert np.array_equal(targets[0, 0, :, 2 : 2 + N], np.eye(N))
    assert targets[0, 0, :, -2].tolist() == [1, 0, 1] and targets[0, 0, :, -1].tolist() == [1, 0, 1]


def test_learn_logs_and_builds_decoders_only_with_aux():
    model = make_model(aux_coef=1.0, grid_coef=1.0, grid_every=4, env_kwargs={"belief_grid": True}, **PPO)
    assert model.policy.vector_decoder is not None and model.policy.grid_decoder is not None
    model.learn(8 * 40 * 2)
    logged = model.logger.name_to_value
    assert {"train/vector_loss", "train/grid_loss", "train/value_loss", "train/approx_kl"} <= set(logged)
    assert make_model().policy.vector_decoder is None


def test_grid_decoder_computes_its_layers_as_written_and_returns_a_plain_tensor():
    """The channels_last convolutions give the layers' values (to float rounding), in a contiguous tensor."""
    th.manual_seed(0)
    decoder, features = GridDecoder(24, channels=3, grid_size=10), th.randn(2, 5, 3, 24)
    out = decoder(features)
    plain = decoder.cnn(decoder.fc(features.reshape(-1, 24)).view(-1, 32, 5, 5)).view(2, 5, 3, 3, 10, 10)
    assert out.shape == (2, 5, 3, 3, 10, 10) and out.is_contiguous() and th.allclose(out, plain, atol=1e-6)
    out.sum().backward()  # and it trains through the same layers
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in decoder.parameters())


def test_grid_loss_needs_belief_grid_env():
    with pytest.raises(ValueError, match="belief_grid=True"):
        make_model(aux_coef=1.0, grid_coef=1.0)


def test_actions_do_not_depend_on_belief_targets_or_teacher_data():
    def rollout(perturb):
        model = make_model(aux_coef=1.0, grid_coef=1.0, env_kwargs={"belief_grid": True})
        env = model.env
        original = env.get_extras

        def extras(**kwargs):
            out = original(**kwargs)
            if perturb:
                out["positions"] = np.random.rand(*out["positions"].shape).astype(np.float32)
                if "belief_grid" in out:
                    out["belief_grid"] = np.random.rand(*out["belief_grid"].shape).astype(np.float32)
                out["teacher_action"] = np.random.randint(0, 5, out["alive"].shape)
            return out

        env.get_extras = extras
        model.learn(8 * 40)
        return model.rollout_buffer.actions.copy(), model.rollout_buffer.observations.copy()

    actions, obs = rollout(False)
    perturbed_actions, perturbed_obs = rollout(True)
    assert np.array_equal(obs, perturbed_obs) and np.array_equal(actions, perturbed_actions)


def test_same_seed_same_run_and_different_seed_differs():
    def params(seed):
        # with the grid decoder (its channels_last convolutions must be as reproducible as the rest)
        model = make_model(seed=seed, aux_coef=1.0, grid_coef=1.0, env_kwargs={"belief_grid": True}, **PPO)
        model.learn(8 * 40 * 2)
        return th.cat([p.detach().flatten() for p in model.policy.parameters()])

    assert th.equal(params(3), params(3))
    assert not th.equal(params(3), params(4))


def test_save_load_same_actions_and_continue_training(tmp_path):
    model = make_model(aux_coef=1.0, **PPO)
    model.learn(8 * 40)
    model.save(tmp_path / "model")
    loaded = BEPAL.load(tmp_path / "model", env=make_vec_env("pp", 8, seed=1))
    obs = make_vec_env("pp", 8, seed=5).reset()
    a1, s1 = model.policy.predict(obs, deterministic=True)
    a2, s2 = loaded.policy.predict(obs, deterministic=True)
    assert np.array_equal(a1, a2) and all(np.allclose(x, y) for x, y in zip(s1, s2, strict=True))
    steps = loaded.num_timesteps
    loaded.learn(8 * 40, reset_num_timesteps=False)
    assert loaded.num_timesteps == steps + 8 * 40


def test_zoo_agent_loads_without_decoders(tmp_path):
    model = make_model(aux_coef=1.0, grid_coef=1.0, env_kwargs={"belief_grid": True}, **PPO)
    model.save(tmp_path / "model")
    plain = BEPAL.load(tmp_path / "model")  # no env: nothing to decode, so no decoders
    assert plain.policy.vector_decoder is None and plain.policy.grid_decoder is None
    with_env = BEPAL.load(tmp_path / "model", env=make_vec_env("pp", 8, belief_grid=True))
    assert with_env.policy.grid_decoder is not None
    obs = make_vec_env("pp", 8, seed=5).reset()
    expected = model.policy.predict(obs, deterministic=True)[0]
    assert np.array_equal(expected, plain.policy.predict(obs, deterministic=True)[0])
    assert np.array_equal(expected, with_env.policy.predict(obs, deterministic=True)[0])


@pytest.mark.parametrize("policy, env_id", [("MAGICPolicy", "pp"), ("IC3NetPolicy", "tj-easy"), ("CommNetPolicy", "tj-easy")])
def test_every_policy_trains(policy, env_id):
    model = make_model(env_id, policy=policy, aux_coef=1.0, **PPO)
    before = {name: p.detach().clone() for name, p in model.policy.named_parameters()}
    model.learn(8 * model.n_steps * 2)
    assert model._n_updates == 4
    after = dict(model.policy.named_parameters())
    assert all(th.isfinite(p).all() for p in after.values())
    for part in ("encoder", "lstm", "action_net", "value_net", "vector_decoder"):  # every part the losses reach
        assert any(not th.equal(before[n], p) for n, p in after.items() if n.startswith(part)), part
    assert np.isfinite(model.logger.name_to_value["train/vector_loss"])


def test_evaluate_team_policy_reports_metrics():
    model = make_model("tj-easy")
    results = evaluate_team_policy(model.policy, make_vec_env("tj-easy", 4, seed=0), n_eval_episodes=6)
    assert set(results) == {"r", "l", "success", "collisions"} and len(results["r"]) == 6


def test_non_team_env_is_rejected():
    import gymnasium as gym

    with pytest.raises(ValueError, match="make_vec_env"):
        BEPAL("TarMACPolicy", gym.make("CartPole-v1"))


def test_imitation_hook_executes_the_teacher_and_learns_from_it():
    obs = make_vec_env("pp", 8, seed=9).reset()

    def train_with_teacher(imitation_coef):
        model = make_model(
            teacher_prob=1.0,
            imitation_coef=imitation_coef,
            learning_rate=1e-2,
            n_epochs=4,
            batch_size=2,
            clip_range=0.2,
            env_kwargs={"max_steps": 10},
        )
        original = model.env.get_extras

        def with_teacher(**kwargs):
            out = original(**kwargs)
            out["teacher_action"] = np.full(out["alive"].shape, 4)  # the teacher always stays
            return out

        model.env.get_extras = with_teacher
        model.learn(8 * 10 * 4)
        assert (model.rollout_buffer.actions == 4).all()  # the teacher acted at every step
        actions = [model.policy.predict(obs, deterministic=False)[0] for _ in range(20)]
        return model, float((np.stack(actions) == 4).mean())

    imitating, p_stay = train_with_teacher(5.0)
    assert imitating.logger.name_to_value["train/imitation_loss"] > 0
    _, p_stay_without = train_with_teacher(0.0)
    assert p_stay > 0.9 and p_stay > p_stay_without + 0.3


def test_model_predict_uses_the_recurrent_signature():
    model = make_model()
    obs = make_vec_env("pp", 8, seed=2).reset()
    actions, state = model.predict(obs, state=None, episode_start=np.ones(8, dtype=bool), deterministic=True)
    again, _ = model.predict(obs, state=state, episode_start=np.zeros(8, dtype=bool), deterministic=True)
    assert actions.shape == again.shape == (8, 5)
    assert any(th.as_tensor(s).abs().sum() > 0 for s in state)  # the memory after a step
    expected, _ = model.policy.predict(obs, state, np.zeros(8, dtype=bool), deterministic=True)
    assert np.array_equal(again, expected)  # the state given is the state used
    restarted, _ = model.predict(obs, state=state, episode_start=np.ones(8, dtype=bool), deterministic=True)
    assert np.array_equal(restarted, actions)  # a start discards it


def test_teacher_warm_up_acts_before_the_switch_and_never_after():
    model = make_model(n_envs=4, teacher_prob=1.0, teacher_steps=40, imitation_coef=1.0, env_kwargs={"max_steps": 10})
    original, asked = model.env.get_extras, []

    def with_teacher(belief_grid=True, teacher=False):
        asked.append(teacher)
        out = original(belief_grid=belief_grid, teacher=teacher)
        if teacher:
            out["teacher_action"] = np.full(out["alive"].shape, 4)
        return out

    model.env.get_extras = with_teacher
    model.learn(40)  # the warm-up: one rollout of 4 games x 10 steps
    assert (model.rollout_buffer.actions == 4).all() and model.rollout_buffer.teacher_mask.all()
    assert model.logger.name_to_value["train/imitation_loss"] > 0
    asked.clear()
    model.learn(80, reset_num_timesteps=False)
    assert not any(asked) and model.rollout_buffer.teacher_mask is None
    assert not (model.rollout_buffer.actions == 4).all()


def _with_teacher_labels(model, action=4):
    """The env's extras with a teacher that always answers ``action``."""
    original = model.env.get_extras

    def with_teacher(belief_grid=True, teacher=False):
        out = original(belief_grid=belief_grid, teacher=teacher)
        if teacher:
            out["teacher_action"] = np.full(out["alive"].shape, action)
        return out

    model.env.get_extras = with_teacher


@pytest.mark.parametrize("imitate_own_steps", [False, True])
def test_imitate_own_steps_labels_the_steps_the_policy_acted_on(imitate_own_steps):
    # a teacher that is asked for its labels at every step but never acts (DAgger's states are the policy's)
    model = make_model(n_envs=4, teacher_prob=1e-9, imitation_coef=1.0, imitate_own_steps=imitate_own_steps)
    _with_teacher_labels(model)
    model.learn(4 * model.n_steps)
    assert not model.rollout_buffer.teacher_mask.any()  # the policy acted at every step
    imitation = model.logger.name_to_value["train/imitation_loss"]
    assert imitation > 0 if imitate_own_steps else imitation == 0


@pytest.mark.parametrize("teacher_policy_gradient", [False, True])
def test_teacher_steps_leave_the_policy_gradient_when_asked(teacher_policy_gradient):
    # the teacher acts everywhere and is not imitated: only the policy-gradient and entropy terms reach the
    # action head, and without the teacher's steps there is nothing left for them
    model = make_model(
        n_envs=4, teacher_prob=1.0, imitation_coef=0.0, ent_coef=0.01, teacher_policy_gradient=teacher_policy_gradient, **PPO
    )
    _with_teacher_labels(model)
    before = model.policy.action_net.weight.detach().clone()
    model.learn(4 * model.n_steps)
    assert model.rollout_buffer.teacher_mask.all()
    moved = not th.equal(before, model.policy.action_net.weight)
    assert moved == teacher_policy_gradient


def test_teacher_kl_gradient_reaches_the_action_head_only():
    model = make_model(n_envs=2, env_kwargs={"max_steps": 5})
    model.learn(10)
    data = model.rollout_buffer.samples(np.arange(2))
    out = model.policy.evaluate_sequence(data.observations, data.init_state, data.starts, data.alive, data.actions, data.gates)
    teacher = th.zeros_like(data.actions)
    model.policy.zero_grad()
    teacher_kl(out.action_log_probs, teacher, data.alive.float()).backward()
    assert model.policy.action_net.weight.grad.abs().sum() > 0
    assert model.policy.gate_net.weight.grad is None or model.policy.gate_net.weight.grad.abs().sum() == 0
    assert model.policy.value_net.weight.grad is None or model.policy.value_net.weight.grad.abs().sum() == 0


def test_teacher_actions_are_executed_with_their_log_probs():
    model = make_model(n_envs=2, teacher_prob=1.0, learning_rate=0.0, env_kwargs={"max_steps": 5})
    original = model.env.get_extras

    def with_teacher(belief_grid=True, teacher=False):
        out = original(belief_grid=belief_grid, teacher=teacher)
        out["teacher_action"] = np.full(out["alive"].shape, 2)
        return out

    model.env.get_extras = with_teacher
    model.learn(10)
    buffer = model.rollout_buffer
    data = buffer.samples(np.arange(2))
    with th.no_grad():
        out = model.policy.evaluate_sequence(
            data.observations, data.init_state, data.starts, data.alive, data.actions, data.gates, noise=data.noise
        )
    # PPO's ratio starts at 1: the stored log-probs are those of the executed (teacher) actions
    assert (buffer.actions == 2).all()
    assert np.allclose(out.log_probs.numpy(), buffer.log_probs, atol=1e-5)
