"""Short environment ids and the settings behind them."""

from __future__ import annotations


import re
from typing import Any, NamedTuple

from bepal_envs.core import BatchedGame, build_config, choice_error
from bepal_envs.football import Football, FootballConfig
from bepal_envs.predator_prey import PredatorPrey, PredatorPreyConfig
from bepal_envs.subproc import SubprocGame
from bepal_envs.traffic_junction import TrafficJunction, TrafficJunctionConfig
from bepal_envs.validation import integer
from bepal_envs.warehouse import SIZES, RoboticWarehouse, WarehouseConfig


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


# rware's standard maps, like its own ids "rware-<size>-<n>ag-v2" (request queue = robots, sensor range 1)
_RWARE_ID = re.compile(r"rware-(" + "|".join(SIZES) + r")-(\d+)ag")


def _rware_spec(env_id: str) -> EnvSpec | None:
    match = _RWARE_ID.fullmatch(env_id)
    if not match or not 1 <= int(match.group(2)) <= 19:
        return None
    size, n = match.group(1), int(match.group(2))
    return EnvSpec(
        RoboticWarehouse,
        WarehouseConfig,
        {"size": size, "n_agents": n, "request_queue_size": n, "n_workers": 2},
        f"rware {size} map, {n} robots, {n} requests, sensor range 1, T=500",
    )


ENV_SPECS["rware"] = _rware_spec("rware-tiny-4ag")._replace(  # type: ignore[union-attr]
    description="rware tiny map, 4 robots, 4 requests, sensor range 1, T=500 (the paper's setting)"
)


ENV_SPECS["grf-3v1"] = EnvSpec(
    Football,
    FootballConfig,
    {"scenario": "academy_3_vs_1_with_keeper", "n_workers": 2},
    "Google Research Football academy 3 vs 1 with keeper, 3 attackers, vision radius 0.5, T=80",
)


def register_env(
    env_id: str, game: type[BatchedGame], config: type, defaults: dict[str, Any] | None = None, description: str = ""
) -> None:
    """Make a batched game available under ``env_id`` to ``make_game``, ``make_vec_env`` and the commands.

    A module that calls this at import is named to the commands with ``--env-packages MODULE``. Registering
    the same spec again is a no-op; another spec under a taken id is refused.
    """
    spec = EnvSpec(game, config, dict(defaults or {}), description or env_id)
    taken = ENV_SPECS.get(env_id) or _rware_spec(env_id)
    if taken is not None and taken != spec:
        raise ValueError(f"env id {env_id!r} is taken by {taken.game.__name__}; choose another id")
    ENV_SPECS[env_id] = spec


def env_family(env_id: str) -> str:
    """The id whose settings a parametric id shares (``rware-small-6ag`` -> ``rware``); others are their own."""
    return "rware" if _RWARE_ID.fullmatch(env_id) else env_id


def list_envs() -> list[str]:
    """The registered environment ids (``rware-<size>-<n>ag`` stands for every size and 1 to 19 robots)."""
    return [*ENV_SPECS, "rware-<size>-<n>ag"]


def get_spec(env_id: str) -> EnvSpec:
    spec = ENV_SPECS.get(env_id) or _rware_spec(env_id)
    if spec is None:
        choices = [*ENV_SPECS, f"rware-{{{','.join(SIZES)}}}-<1..19>ag"]
        raise choice_error("env id", env_id, choices)
    return spec


def make_game(env_id: str, n_envs: int, seed: int | None = None, **overrides: Any) -> BatchedGame:
    """The batched simulator of ``env_id`` with ``n_envs`` games; ``overrides`` replace config fields."""
    spec = get_spec(env_id)
    integer(at_least=1).check("n_envs", n_envs)
    config = build_config(spec.config, spec.defaults, overrides)
    if getattr(config, "n_workers", 1) > 1 and n_envs > 1:
        return SubprocGame(spec.game, config, n_envs, seed)
    return spec.game(config, n_envs, seed)
