"""A trained team playing a PettingZoo ``ParallelEnv``: a dict of observations in, a dict of actions out.

>>> from bepal_envs import make_env
>>> from bepal_zoo import BEPAL
>>> from bepal_zoo.common.parallel_player import ParallelPlayer
>>> env = make_env("pp")
>>> player = ParallelPlayer(BEPAL.load("bepal-trained-agents/bepal/pp_1/pp.zip"), env.possible_agents)
>>> observations, infos = env.reset(seed=0)
>>> while env.agents:
...     observations, rewards, terminations, truncations, infos = env.step(player(observations, infos))

The recurrent policies keep a hidden state (and messages) per agent between steps: the player holds it, so
call it once per step of one episode, in order, and :meth:`ParallelPlayer.reset` it with the env. Where
``infos`` say so, agents out of play (``alive`` false: Traffic Junction cars outside the system) are left out
of the messages, and an agent that enters (``agent_start``) starts from a fresh state; an agent missing from
``observations`` (an env that drops agents once they are done) observes zeros and is out of play.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th

from bepal_zoo.common.policies import CommActorCriticPolicy


class ParallelPlayer:
    """Acts for every agent of ``agents`` (the env's ``possible_agents``, in order) with ``model``'s policy.

    :param model: a ``BEPAL`` model (or its policy)
    :param agents: the agent names, in the order the model was trained on (``env.possible_agents``)
    :param deterministic: the most likely actions instead of sampled ones
    """

    def __init__(self, model: Any, agents: list[str], deterministic: bool = False) -> None:
        self.policy: CommActorCriticPolicy = getattr(model, "policy", model)
        if len(agents) != self.policy.n_agents:
            raise ValueError(f"the model plays teams of {self.policy.n_agents} agents, not {len(agents)} ({agents})")
        self.agents = list(agents)
        self.deterministic = deterministic
        self.reset()

    def reset(self) -> None:
        """Forget the episode: the next call starts a new one."""
        self.state = self.policy.initial_state(1)
        self.starting = True

    def __call__(self, observations: dict[str, np.ndarray], infos: dict[str, dict] | None = None) -> dict[str, int]:
        """The actions for one step, given what ``env.reset`` or the previous ``env.step`` returned."""
        shape = self.policy.observation_space.shape  # (N, obs_dim)
        assert shape is not None
        obs = np.zeros((1, *shape), dtype=np.float32)
        for i, agent in enumerate(self.agents):
            if agent in observations:
                obs[0, i] = observations[agent]
        infos = infos or {}
        alive = np.array([[infos.get(a, {}).get("alive", a in observations) for a in self.agents]], dtype=bool)
        starts = np.array([[bool(infos.get(a, {}).get("agent_start", False)) for a in self.agents]]) | self.starting
        device = self.policy.device
        self.policy.set_training_mode(False)
        with th.no_grad():
            out = self.policy.act(
                th.as_tensor(obs, device=device),
                self.state,
                th.as_tensor(starts, device=device),
                th.as_tensor(alive, device=device),
                deterministic=self.deterministic,
            )
        self.state, self.starting = out.state, False
        actions = out.actions.cpu().numpy()[0]
        return {agent: int(actions[i]) for i, agent in enumerate(self.agents) if agent in observations}
