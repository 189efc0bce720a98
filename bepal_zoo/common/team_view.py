"""A team-reward view of a team env, for Stable-Baselines3's own evaluation and monitoring tools.

A :class:`~bepal_envs.vec_env.TeamVecEnv` returns per-agent rewards ``(B, N)``, which the team learner
needs; SB3's ``evaluate_policy``, ``EvalCallback``, ``VecMonitor``, ``VecNormalize`` and the callbacks
built on them add rewards per env slot and expect ``(B,)``. :class:`TeamRewardView` gives them the team
reward (the sum over agents, the ``r`` of ``info["episode"]``) and passes everything else through, so

>>> from stable_baselines3.common.callbacks import EvalCallback, StopTrainingOnRewardThreshold
>>> eval_env = TeamRewardView(make_vec_env("pp", n_envs=16))
>>> stop = StopTrainingOnRewardThreshold(reward_threshold=-1.0)
>>> model.learn(100_000, callback=EvalCallback(eval_env, callback_on_new_best=stop, eval_freq=5_000))

works with SB3's classes unchanged. Train on the TeamVecEnv itself: the learner needs each agent's reward.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn


class TeamRewardView(VecEnvWrapper):
    """The wrapped team env with ``(B,)`` team rewards (the sum over agents); observations, dones and infos as they are."""

    def __repr__(self) -> str:  # SB3's warnings name the env: the team env it views, not an object address
        return f"TeamRewardView({self.venv!r})"

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        rewards = np.asarray(rewards, dtype=np.float32)
        return obs, rewards.sum(axis=1) if rewards.ndim == 2 else rewards, dones, infos
