"""bepal_zoo: BEPAL and communicating recurrent actor-critics in the Stable-Baselines3 style.

The algorithm and its policies load on first use (``from bepal_zoo import BEPAL``), so the ``bepal_zoo``
command and the light modules (plots, campaign plans) start without importing torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what the names below load, for type checkers
    from bepal_zoo.bepal import BEPAL, CommActorCriticPolicy, CommNetPolicy, IC3NetPolicy, MAGICPolicy, TarMACPolicy

__version__ = "0.1.0"

__all__ = ["BEPAL", "CommActorCriticPolicy", "CommNetPolicy", "IC3NetPolicy", "MAGICPolicy", "TarMACPolicy"]


def __getattr__(name: str) -> Any:
    if name not in __all__:
        raise AttributeError(f"module 'bepal_zoo' has no attribute {name!r}")
    from bepal_envs.vec_env import register_with_sb3
    from bepal_zoo import bepal

    register_with_sb3()  # SB3 is loaded now: team envs made before it pass SB3's VecEnv checks
    return getattr(bepal, name)
