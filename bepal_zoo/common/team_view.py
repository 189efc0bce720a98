"""A team-reward view of a team env: kept for code written before ``TeamVecEnv.step`` gave the team reward.

:class:`~bepal_envs.vec_env.TeamVecEnv` now gives Stable-Baselines3's tools the team reward ``(B,)`` itself
(``step_team`` has each agent's); :class:`TeamRewardView` passes it through unchanged, and still sums a
wrapped env's ``(B, N)`` rewards where one gives them.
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
