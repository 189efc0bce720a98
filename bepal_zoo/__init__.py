"""bepal_zoo: BEPAL and communicating recurrent actor-critics in the Stable-Baselines3 style."""

import stable_baselines3  # noqa: F401  (loads SB3's VecEnv so TeamVecEnv registers as its subclass)

from bepal_envs.vec_env import register_with_sb3
from bepal_zoo.bepal import BEPAL, CommActorCriticPolicy, CommNetPolicy, IC3NetPolicy, MAGICPolicy, TarMACPolicy

__version__ = "0.1.0"

__all__ = ["BEPAL", "CommActorCriticPolicy", "CommNetPolicy", "IC3NetPolicy", "MAGICPolicy", "TarMACPolicy"]

register_with_sb3()
