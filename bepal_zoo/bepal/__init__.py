from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.bepal.policies import CommActorCriticPolicy, CommNetPolicy, IC3NetPolicy, MAGICPolicy, TarMACPolicy

__all__ = ["BEPAL", "CommActorCriticPolicy", "CommNetPolicy", "IC3NetPolicy", "MAGICPolicy", "TarMACPolicy"]
