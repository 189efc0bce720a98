"""BEPAL: an on-policy actor-critic for communicating recurrent teams, with belief auxiliary losses.

Loss (all terms mean-reduced over the valid agent-steps)::

    policy + vf_coef * value - ent_coef * entropy
        + aux_coef * (vector_coef * L_vec + grid_coef * L_grid)          # lambda * (mu * L_vec + nu * L_grid)
        + imitation_coef(progress) * KL(teacher || pi)

``n_epochs=1`` and ``clip_range=None`` is A2C (with ``gamma=1, gae_lambda=1`` the authors' REINFORCE with a
learned baseline); ``clip_range`` set and ``n_epochs > 1`` is PPO.

One module past ~450 lines on purpose: it is learning code (``learning_code.LEARNING_CODE``), and moving code
between learning modules changes the fingerprint every run in progress checks; the update is one loss, read
top to bottom.
"""

from __future__ import annotations

import warnings
from collections import deque
from typing import Any, ClassVar, TypeVar, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import FloatSchedule, explained_variance

from bepal_envs.vec_env import TeamVecEnv
from bepal_zoo.bepal.policies import CommActorCriticPolicy, CommNetPolicy, IC3NetPolicy, MAGICPolicy, TarMACPolicy
from bepal_zoo.common.type_aliases import TeamState
from bepal_zoo.common.belief import decoder_shapes, masked_mse, vector_belief_loss, vector_targets
from bepal_zoo.common.buffers import TeamRolloutBuffer
from bepal_zoo.common.comm import MAGICComm
from bepal_zoo.common.distributed import average_gradients, broadcast_parameters, world_size

SelfBEPAL = TypeVar("SelfBEPAL", bound="BEPAL")


def _constant_or_schedule(value: float | Schedule) -> Schedule:
    return value if callable(value) else FloatSchedule(float(value))


def teacher_kl(action_log_probs: th.Tensor, teacher_actions: th.Tensor, taught: th.Tensor) -> th.Tensor:
    """KL(teacher || pi) of a deterministic teacher, ``-log pi(teacher action)``, averaged where ``taught``.

    Only the movement head's log-probabilities enter: the gate stays the policy's own.
    """
    nll = -action_log_probs.gather(-1, teacher_actions.unsqueeze(-1)).squeeze(-1)
    return (nll * taught).sum() / taught.sum().clamp(min=1.0)


def graph_edges(adjacency: th.Tensor, alive: np.ndarray) -> tuple[int, int]:
    """Edges of a drawn graph ``(B, N, N)`` between two different living agents, and how many such pairs exist."""
    n_agents = alive.shape[1]
    pairs = alive[:, :, None] & alive[:, None, :] & ~np.eye(n_agents, dtype=bool)
    return int((adjacency.cpu().numpy() > 0.5)[pairs].sum()), int(pairs.sum())


def gradient_norm(parameters: list[th.Tensor]) -> th.Tensor:
    """The 2-norm of the gradients of ``parameters`` (those that have one) taken together."""
    grads = [p.grad for p in parameters if p.grad is not None]
    return th.linalg.vector_norm(th.stack([th.linalg.vector_norm(g) for g in grads])) if grads else th.zeros(())


class BEPAL(OnPolicyAlgorithm):
    """Belief-based predictive auxiliary learning for communicating teams (SB3 ``OnPolicyAlgorithm``).

    :param policy: ``"TarMACPolicy"``, ``"MAGICPolicy"``, ``"IC3NetPolicy"``, ``"CommNetPolicy"`` or a class
    :param env: a team-batched ``TeamVecEnv`` (``bepal_envs.make_vec_env``)
    :param learning_rate: learning rate, constant or a schedule of the remaining progress
    :param n_steps: steps per game and rollout (whole games are kept together)
    :param batch_size: games per minibatch (None: all games of the rollout)
    :param n_epochs: passes over each rollout
    :param gamma: discount factor
    :param gae_lambda: GAE lambda (1: Monte-Carlo return minus baseline, 0: TD(0))
    :param clip_range: PPO clipping (None: no clipping, the A2C/REINFORCE gradient)
    :param normalize_advantage: standardise advantages per minibatch
    :param ent_coef: entropy coefficient
    :param vf_coef: value-loss coefficient
    :param max_grad_norm: gradient clipping norm (None: no clipping)
    :param bptt_len: truncated back-propagation length
    :param aux_coef: lambda, the weight of the belief losses (0 turns the decoders off)
    :param vector_coef: mu, the weight of the vector belief loss
    :param grid_coef: nu, the weight of the grid belief loss (needs ``belief_grid=True`` in the env)
    :param grid_every: compute the grid loss on every ``grid_every``-th step only (random phase per rollout)
    :param motion_horizon: k of the k-step future displacement target
    :param imitation_coef: weight (or schedule of the remaining progress) of KL(teacher || pi)
    :param teacher_prob: probability (or schedule) that the env's teacher acts in a game at a step, where the
        env has a teacher (``teacher_action`` in its extras); the policy's log-probabilities are of the executed
        (teacher) actions, the gate stays the policy's
    :param teacher_steps: the teacher acts only during the first ``teacher_steps`` env steps (the warm-up),
        then it is removed and RL goes on alone (None: ``teacher_prob`` alone decides)
    :param imitate_own_steps: imitate the teacher's label on every step of a warm-up rollout, also where the
        policy acted (DAgger: the states the policy itself reaches), not only where the teacher acted
    :param teacher_policy_gradient: let the steps the teacher acted on enter the policy-gradient and entropy
        terms. Their actions are not the policy's, so the PPO ratio is off-policy there; with False they train
        only the imitation, value and belief losses
    :param bootstrap_time_limits: add ``gamma * V(terminal observation)`` at time limits. Turn it off for the
        authors' ``gamma=1`` Monte-Carlo form: the episodes have a fixed length the recurrent agents can count,
        and with ``gamma=1`` bootstrapping would chain episodes into an unbounded return
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "TarMACPolicy": TarMACPolicy,
        "MAGICPolicy": MAGICPolicy,
        "IC3NetPolicy": IC3NetPolicy,
        "CommNetPolicy": CommNetPolicy,
    }
    policy: CommActorCriticPolicy  # type: ignore[assignment]

    def __init__(
        self,
        policy: str | type[CommActorCriticPolicy],
        env: TeamVecEnv | GymEnv | str | None,
        learning_rate: float | Schedule = 1e-3,
        n_steps: int = 40,
        batch_size: int | None = None,
        n_epochs: int = 1,
        gamma: float = 1.0,
        gae_lambda: float = 1.0,
        clip_range: float | Schedule | None = None,
        normalize_advantage: bool = True,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float | None = 0.5,
        bptt_len: int = 10,
        aux_coef: float = 0.0,
        vector_coef: float = 1.0,
        grid_coef: float = 0.0,
        grid_every: int = 8,
        motion_horizon: int = 5,
        imitation_coef: float | Schedule = 0.0,
        teacher_prob: float | Schedule = 0.0,
        teacher_steps: int | None = None,
        imitate_own_steps: bool = False,
        teacher_policy_gradient: bool = True,
        bootstrap_time_limits: bool = True,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "cpu",
        _init_setup_model: bool = True,
    ) -> None:
        if env is not None and (isinstance(env, str) or not hasattr(type(env), "step_team")):
            raise ValueError(  # a wrapper would pass step_team through to the env under it, skipping itself
                f"BEPAL needs a team-batched env from bepal_envs.make_vec_env(...), not wrapped, got {env!r}"
            )
        super().__init__(
            policy,  # type: ignore[arg-type]
            env,  # type: ignore[arg-type]
            learning_rate=learning_rate,
            n_steps=n_steps,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,  # type: ignore[arg-type]  # None: no clipping (train)
            use_sde=False,
            sde_sample_freq=-1,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
            supported_action_spaces=(spaces.MultiDiscrete,),
        )
        self.batch_size, self.n_epochs, self.clip_range = batch_size, n_epochs, clip_range
        self.normalize_advantage, self.bptt_len = normalize_advantage, bptt_len
        self.aux_coef, self.vector_coef, self.grid_coef = aux_coef, vector_coef, grid_coef
        self.grid_every, self.motion_horizon = grid_every, motion_horizon
        self.imitation_coef, self.teacher_prob, self.teacher_steps = imitation_coef, teacher_prob, teacher_steps
        self.imitate_own_steps, self.teacher_policy_gradient = imitate_own_steps, teacher_policy_gradient
        self.bootstrap_time_limits = bootstrap_time_limits
        self._last_state: TeamState | None = None
        self._last_agent_starts: np.ndarray | None = None
        self.ep_metric_buffer: dict[str, deque] = {}
        if env is not None:
            self._check_batch_size()
        if _init_setup_model:
            self._setup_model()

    # -------------------------------------------------------------------------------------------- setup
    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self.clip_range_schedule = None if self.clip_range is None else _constant_or_schedule(self.clip_range)
        self.imitation_schedule = _constant_or_schedule(self.imitation_coef)
        self.teacher_schedule = _constant_or_schedule(self.teacher_prob)
        n_agents, obs_dim = self.observation_space.shape  # type: ignore[misc]
        policy_kwargs = dict(self.policy_kwargs)
        # Decoders are built from the env's targets; a model loaded without an env plays without them.
        extras = None if self.env is None else self.env.get_extras()  # type: ignore[attr-defined]
        if self.env is not None:
            self.vector_target = self.env.get_attr("vector_target")[0]
        if extras is not None:
            vector, grid = self.aux_coef > 0 and self.vector_coef > 0, self.aux_coef > 0 and self.grid_coef > 0
            for key, shape in decoder_shapes(self.vector_target, extras, n_agents, vector, grid).items():
                policy_kwargs.setdefault(key, shape)
        self.rollout_buffer = TeamRolloutBuffer(  # type: ignore[assignment]
            self.n_steps, self.n_envs, n_agents, obs_dim, self.device, self.gamma, self.gae_lambda, self.grid_every
        )
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space, self.action_space, self.lr_schedule, **policy_kwargs
        )
        self.policy = self.policy.to(self.device)
        broadcast_parameters(self.policy)  # data-parallel workers start from rank 0's initialisation

    def _excluded_save_params(self) -> list[str]:
        # the rollout position is not saved: a loaded model starts fresh episodes in whatever env it gets
        rollout = ["_last_obs", "_last_episode_starts", "_last_state", "_last_agent_starts", "ep_metric_buffer"]
        schedules = ["clip_range_schedule", "imitation_schedule", "teacher_schedule"]
        return [*super()._excluded_save_params(), *rollout, *schedules, "_batch_size_warning"]

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        self._check_batch_size()  # again: a loaded model may learn on fewer games than it was built for
        env_reset = reset_num_timesteps or self._last_obs is None  # SB3 resets the env in these cases
        fresh = env_reset or self._last_state is None
        out = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        if fresh:
            if not env_reset:
                self._last_obs = self.env.reset()  # type: ignore[union-attr,assignment]
                self._last_episode_starts = np.ones(self.n_envs, dtype=bool)
            self._last_state = self.policy.initial_state(self.n_envs)
            self._last_agent_starts = np.zeros((self.n_envs, self.policy.n_agents), dtype=bool)
        return out

    def _check_batch_size(self) -> None:
        """Warn where minibatches (groups of games) do not split the rollout's games as ``batch_size`` says."""
        if self.batch_size is None or self.n_envs % self.batch_size == 0:
            return
        if self.batch_size > self.n_envs:
            message = f"batch_size={self.batch_size} exceeds n_envs={self.n_envs}: every epoch is one minibatch of all games"
        else:  # as SB3's PPO: allowed, but the last minibatch is smaller
            message = (
                f"batch_size={self.batch_size} does not divide n_envs={self.n_envs}: every epoch ends with a "
                f"minibatch of {self.n_envs % self.batch_size} games"
            )
        if getattr(self, "_batch_size_warning", None) != message:  # checked at build and at learn: warned once
            warnings.warn(message, stacklevel=3)
            self._batch_size_warning = message

    # ------------------------------------------------------------------------------------------ rollouts
    def _to_tensor(self, array: np.ndarray, dtype: th.dtype = th.float32) -> th.Tensor:
        return th.as_tensor(array, dtype=dtype, device=self.device)

    def collect_rollouts(  # type: ignore[override]
        self, env: TeamVecEnv, callback: BaseCallback, rollout_buffer: TeamRolloutBuffer, n_rollout_steps: int
    ) -> bool:
        assert self._last_state is not None and self._last_agent_starts is not None
        obs = cast(np.ndarray, self._last_obs)
        state, episode_starts, agent_starts = (
            self._last_state,
            cast(np.ndarray, self._last_episode_starts),
            self._last_agent_starts,
        )
        self.policy.set_training_mode(False)
        rollout_buffer.reset(state, grid_phase=int(np.random.randint(self.grid_every)))
        callback.on_rollout_start()
        wants_grid = rollout_buffer.grid_steps & (self.policy.grid_decoder is not None)
        teacher_p = self.teacher_schedule(self._current_progress_remaining)
        if self.teacher_steps is not None and self.num_timesteps >= self.teacher_steps:
            teacher_p = 0.0
        wants_teacher = teacher_p > 0
        extras = env.get_extras(belief_grid=bool(wants_grid[0]), teacher=wants_teacher)
        graph = self.policy.comm if isinstance(self.policy.comm, MAGICComm) else None
        edges = pairs = 0
        for step in range(n_rollout_steps):
            alive = extras["alive"]
            starts = episode_starts[:, None] | agent_starts
            teacher = None
            if "teacher_action" in extras:
                teacher = (extras["teacher_action"], np.random.random(self.n_envs) < teacher_p)
            out = self.policy.act(
                self._to_tensor(obs),
                state,
                self._to_tensor(starts, th.bool),
                self._to_tensor(alive, th.bool),
                forced=None
                if teacher is None
                else (self._to_tensor(teacher[0], th.long), self._to_tensor(teacher[1], th.bool)),
            )
            actions, gates = out.actions.cpu().numpy(), out.gates.cpu().numpy()
            if graph is not None and graph.last_adjacency is not None:  # the graph this step's actions heard
                step_edges, step_pairs = graph_edges(graph.last_adjacency, alive)
                edges, pairs = edges + step_edges, pairs + step_pairs
            new_obs, rewards, dones, infos = env.step_team(actions)  # each agent's reward (B, N)
            self.num_timesteps += env.num_envs * world_size()  # global: every worker steps as many games
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            rewards = self._bootstrap_time_limits(rewards, dones, infos, out.state)
            rollout_buffer.add(
                obs,
                actions,
                gates,
                rewards,
                out.values.cpu().numpy(),
                out.log_probs.cpu().numpy(),
                alive,
                starts,
                episode_starts,
                dones,
                extras,
                noise=None if out.noise is None else out.noise.cpu().numpy(),
                teacher=teacher,
            )
            extras = env.get_extras(
                belief_grid=step + 1 < n_rollout_steps and bool(wants_grid[step + 1]), teacher=wants_teacher
            )
            obs, state, episode_starts = new_obs, out.state, dones
            agent_starts = extras.get("agent_starts", np.zeros_like(extras["alive"]))
            self._last_obs, self._last_state, self._last_episode_starts = obs, state, episode_starts
            self._last_agent_starts = agent_starts

        starts = episode_starts[:, None] | agent_starts
        next_state = self.policy.reset_state(state, self._to_tensor(starts, th.bool))
        last_values = self.policy.value_of(self._to_tensor(obs), next_state, self._to_tensor(extras["alive"], th.bool))
        rollout_buffer.compute_returns_and_advantage(last_values.cpu().numpy(), extras["alive"], starts)
        self._build_targets(rollout_buffer)
        if graph is not None:
            self.logger.record("rollout/edge_density", edges / max(pairs, 1))
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def _bootstrap_time_limits(
        self, rewards: np.ndarray, dones: np.ndarray, infos: list[dict], state: TeamState
    ) -> np.ndarray:
        """Add ``gamma * V(terminal observation)`` to the rewards of games cut by a time limit."""
        cut = [i for i, done in enumerate(dones) if done and infos[i].get("TimeLimit.truncated", False)]
        if not cut or self.gamma == 0 or not self.bootstrap_time_limits:
            return rewards
        idx = th.as_tensor(cut, device=self.device)
        obs = self._to_tensor(np.stack([infos[i]["terminal_observation"] for i in cut]))
        alive = np.stack([infos[i].get("terminal_alive", np.ones(self.policy.n_agents, dtype=bool)) for i in cut])
        values = self.policy.value_of(obs, TeamState(*(s[idx] for s in state)), self._to_tensor(alive, th.bool))
        rewards = rewards.copy()
        rewards[cut] += self.gamma * values.cpu().numpy() * alive
        return rewards

    def _build_targets(self, buffer: TeamRolloutBuffer) -> None:
        if self.policy.vector_decoder is None or buffer.positions is None:
            buffer.vector_targets = None
            return
        buffer.vector_targets = vector_targets(
            self.vector_target,
            buffer.positions,
            buffer.episode_starts,
            buffer.actions,
            buffer.alive,
            self.motion_horizon,
            buffer.entity_features,
        )

    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: np.ndarray | None = None) -> None:
        super()._update_info_buffer(infos, dones)
        for info in infos:
            episode = info.get("episode")
            if episode:
                for key, value in episode.items():
                    if key not in ("r", "l", "t"):
                        self.ep_metric_buffer.setdefault(key, deque(maxlen=self._stats_window_size)).append(value)

    def dump_logs(self, iteration: int = 0) -> None:
        for key, values in self.ep_metric_buffer.items():
            if values:
                self.logger.record(f"rollout/ep_{key}_mean", float(np.mean(values)))
        super().dump_logs(iteration)

    # -------------------------------------------------------------------------------------------- update
    def _policy_loss(
        self,
        log_probs: th.Tensor,
        old_log_probs: th.Tensor,
        advantages: th.Tensor,
        own: th.Tensor,
        n_own: th.Tensor,
        clip_range: float | None,
    ) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """The policy-gradient loss over the steps ``own`` (PPO's clipped surrogate, or A2C's without
        ``clip_range``) and, with clipping, its clip fraction and approximate KL."""
        if self.normalize_advantage:
            mean = (advantages * own).sum() / n_own
            std = (((advantages - mean) * own).pow(2).sum() / n_own).sqrt()
            advantages = (advantages - mean) / (std + 1e-8)
        if clip_range is None:
            return -(advantages * log_probs * own).sum() / n_own, {}
        ratio = th.exp(log_probs - old_log_probs)
        surrogate = th.min(advantages * ratio, advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range))
        stats = {
            "clip_fraction": ((th.abs(ratio - 1) > clip_range).float() * own).sum() / n_own,
            "approx_kl": (((ratio - 1) - th.log(ratio)) * own).sum() / n_own,
        }
        return -(surrogate * own).sum() / n_own, stats

    def train(self) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        progress = self._current_progress_remaining
        clip_range = None if self.clip_range_schedule is None else self.clip_range_schedule(progress)
        imitation_coef = self.imitation_schedule(progress)
        buffer: TeamRolloutBuffer = self.rollout_buffer  # type: ignore[assignment]
        batch_size = self.batch_size or self.n_envs
        decode = self.aux_coef > 0
        logs: dict[str, list[float]] = {}
        comm = self.policy.comm
        # the scheduler's share of the gradient: does any learning signal reach MAGIC's learned graph?
        scheduler = comm.scheduler_parameters() if isinstance(comm, MAGICComm) and comm.graph == "learned" else []

        def log(key: str, value: th.Tensor | float) -> None:
            logs.setdefault(key, []).append(value.item() if isinstance(value, th.Tensor) else float(value))

        for _ in range(self.n_epochs):
            order = np.random.permutation(self.n_envs)
            for start in range(0, self.n_envs, batch_size):
                data = buffer.samples(order[start : start + batch_size])
                out = self.policy.evaluate_sequence(
                    data.observations,
                    data.init_state,
                    data.starts,
                    data.alive,
                    data.actions,
                    data.gates,
                    noise=data.noise,
                    bptt_len=self.bptt_len,
                )
                mask = data.alive.float()
                n_valid = mask.sum().clamp(min=1.0)
                # the steps whose actions are the policy's own (all of them unless teacher steps are left out)
                own, n_own = mask, n_valid
                if not self.teacher_policy_gradient and data.teacher_mask is not None:
                    own = mask * (~data.teacher_mask).unsqueeze(-1).float()
                    n_own = own.sum().clamp(min=1.0)
                policy_loss, ratio_stats = self._policy_loss(
                    out.log_probs, data.old_log_probs, data.advantages, own, n_own, clip_range
                )
                for key, value in ratio_stats.items():
                    log(key, value)
                value_loss = ((data.returns - out.values).pow(2) * mask).sum() / n_valid
                entropy = (out.entropy * own).sum() / n_own
                loss = policy_loss + self.vf_coef * value_loss - self.ent_coef * entropy
                decoder = self.policy.vector_decoder
                if decode:
                    features, cells = out.features, out.cells
                    assert features is not None and cells is not None  # evaluate_sequence returns them when decoding
                    if decoder is not None and data.vector_targets is not None:
                        vector_loss = vector_belief_loss(decoder, features, data.vector_targets, mask, out.living)
                        loss = loss + self.aux_coef * self.vector_coef * vector_loss
                        log("vector_loss", vector_loss)
                    if data.grid_targets is not None:
                        grid = self.policy.decode_grid(features, cells, buffer.grid_steps, out.living, data.alive.shape)
                        if grid is not None:  # None: no grid decoder, or no step of this rollout decodes the grid
                            grid_mask = mask[th.as_tensor(np.flatnonzero(buffer.grid_steps))]
                            grid_loss = masked_mse(grid, data.grid_targets, grid_mask)
                            loss = loss + self.aux_coef * self.grid_coef * grid_loss
                            log("grid_loss", grid_loss)
                if imitation_coef > 0 and data.teacher_actions is not None and data.teacher_mask is not None:
                    taught = mask if self.imitate_own_steps else mask * data.teacher_mask.unsqueeze(-1).float()
                    imitation_loss = teacher_kl(out.action_log_probs, data.teacher_actions, taught)
                    loss = loss + imitation_coef * imitation_loss
                    log("imitation_loss", imitation_loss)
                self.policy.optimizer.zero_grad()
                loss.backward()
                average_gradients(self.policy.parameters())  # no-op in a single process
                if scheduler:
                    log("scheduler_grad_norm", gradient_norm(scheduler))  # type: ignore[arg-type]
                if self.max_grad_norm is not None:  # None (the paper protocol): no clipping
                    log("grad_norm", th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm))
                self.policy.optimizer.step()
                log("policy_gradient_loss", policy_loss)
                log("value_loss", value_loss)
                log("entropy_loss", -entropy)
                log("loss", loss)
        self._n_updates += self.n_epochs
        for key, values in logs.items():
            self.logger.record(f"train/{key}", float(np.mean(values)))
        alive = buffer.alive
        self.logger.record("train/explained_variance", explained_variance(buffer.values[alive], buffer.returns[alive]))
        self.logger.record("train/talk_rate", float(buffer.gates[alive].mean()) if alive.any() else 0.0)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if clip_range is not None:
            self.logger.record("train/clip_range", clip_range)

    def learn(  # type: ignore[override]
        self: SelfBEPAL,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "BEPAL",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfBEPAL:
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)

    def set_parameters(self, load_path_or_dict: Any, exact_match: bool = True, device: th.device | str = "auto") -> None:
        """Load parameters; belief-decoder weights are dropped when this policy was built without decoders."""
        if isinstance(load_path_or_dict, dict) and "policy" in load_path_or_dict:
            policy_params = load_path_or_dict["policy"]
            own = set(self.policy.state_dict())
            dropped = [k for k in policy_params if k.split(".")[0] in ("vector_decoder", "grid_decoder") and k not in own]
            for key in dropped:
                del policy_params[key]
            if dropped or "policy.optimizer" not in load_path_or_dict:
                # the saved optimizer state covers the dropped parameters too, or a compact zip (a shipped
                # agent, run_folder.compact_model) has none: start it afresh
                load_path_or_dict["policy.optimizer"] = self.policy.optimizer.state_dict()
        BaseAlgorithm.set_parameters(self, load_path_or_dict, exact_match=exact_match, device=device)

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfBEPAL],
        path: Any,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfBEPAL:
        """SB3's ``load`` without unpickling anything from the file (``bepal_zoo.common.safe_load``): every
        pickled setting is rebuilt from plain data; ``custom_objects`` still replaces any key."""
        import pickle

        from bepal_zoo.common.safe_load import read_data, safe_custom_objects

        data, path = read_data(path)
        objects = {**safe_custom_objects(data, cls.policy_aliases), **(custom_objects or {})}
        try:
            return super().load(path, env, device, objects, print_system_info, force_reset, **kwargs)
        except pickle.UnpicklingError as error:  # torch.load(weights_only=True) met something other than tensors
            name = path if isinstance(path, str) else "the model file"
            raise ValueError(
                f"{name}: its weights hold Python objects, which loading does not unpickle "
                f"({str(error).splitlines()[0][:120]}); not a model this code saved"
            ) from None
