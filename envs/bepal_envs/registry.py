"""Short environment ids and the settings behind them."""

from __future__ import annotations

from typing import Any, NamedTuple

from bepal_envs.core import BatchedGame, build_config, choice_error
from bepal_envs.predator_prey import PredatorPrey, PredatorPreyConfig
from bepal_envs.traffic_junction import TrafficJunction, TrafficJunctionConfig


class EnvSpec(NamedTuple):
    game: type[BatchedGame]
    config: type
    defaults: dict[str, Any]
    description: str


_PP_MOVING = {"n_obstacles": 10, "vision": 2, "moving_prey": True}

ENV_SPECS: dict[str, EnvSpec] = {
    "pp": EnvSpec(PredatorPrey, PredatorPreyConfig, {"vision": 1, "n_obstacles": 0}, "stationary prey, no obstacles"),
    "pp-obstacles": EnvSpec(
        PredatorPrey, PredatorPreyConfig, {"vision": 2, "n_obstacles": 10}, "stationary prey, 10 wall cells, vision 2"
    ),
    "pp-moving": EnvSpec(PredatorPrey, PredatorPreyConfig, _PP_MOVING, "escaping prey (mmss rule), 10 wall cells, vision 2"),
    "pp-large": EnvSpec(
        PredatorPrey,
        PredatorPreyConfig,
        {"grid_size": 20, "vision": 2, "n_obstacles": 20, "max_steps": 80},
        "20x20, 20 wall cells, stationary prey, T=80 (transfer study)",
    ),
    # IC3Net's "easy --dim 6" is a 7x7 grid with two one-way roads.
    "tj-easy": EnvSpec(
        TrafficJunction,
        TrafficJunctionConfig,
        {"layout": "easy", "grid_size": 7, "n_cars": 5, "add_rate": 0.3, "max_steps": 20},
        "7x7 (IC3Net dim 6), two one-way roads, 5 cars, add rate 0.3, T=20",
    ),
    "tj-medium": EnvSpec(
        TrafficJunction,
        TrafficJunctionConfig,
        {"layout": "medium", "grid_size": 14, "n_cars": 10, "add_rate": 0.2, "max_steps": 40},
        "14x14, two two-way roads, 10 cars, add rate 0.2, T=40",
    ),
    "tj-hard": EnvSpec(
        TrafficJunction,
        TrafficJunctionConfig,
        {"layout": "hard", "grid_size": 18, "n_cars": 20, "add_rate": 0.05, "max_steps": 80},
        "18x18, four two-way roads, 20 cars, add rate 0.05, T=80",
    ),
    "tj-hard-add0.1": EnvSpec(
        TrafficJunction,
        TrafficJunctionConfig,
        {"layout": "hard", "grid_size": 18, "n_cars": 20, "add_rate": 0.1, "max_steps": 80},
        "tj-hard with add rate 0.1",
    ),
}


def list_envs() -> list[str]:
    """The registered environment ids."""
    return list(ENV_SPECS)


def get_spec(env_id: str) -> EnvSpec:
    if env_id not in ENV_SPECS:
        raise choice_error("env id", env_id, ENV_SPECS)
    return ENV_SPECS[env_id]


def make_game(env_id: str, n_envs: int, seed: int | None = None, **overrides: Any) -> BatchedGame:
    """The batched simulator of ``env_id`` with ``n_envs`` games; ``overrides`` replace config fields."""
    spec = get_spec(env_id)
    config = build_config(spec.config, spec.defaults, overrides)
    return spec.game(config, n_envs, seed)
