"""BEPAL's policies: the shared communicating actor-critic of :mod:`bepal_zoo.common.policies`, by name.

As in sb3-contrib, the algorithm package only names the policies; their code lives in ``common`` so that
callbacks, buffers and evaluation can use them without importing an algorithm.
"""

from bepal_zoo.common.policies import CommActorCriticPolicy, CommNetPolicy, IC3NetPolicy, MAGICPolicy, TarMACPolicy
from bepal_zoo.common.type_aliases import TeamState

__all__ = ["CommActorCriticPolicy", "CommNetPolicy", "IC3NetPolicy", "MAGICPolicy", "TarMACPolicy", "TeamState"]
