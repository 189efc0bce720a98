"""The algorithm presets and their hyperparameters: reading ``hyperparams/<algo>.yml``, schedules, and the
checks every setting passes before a model is built (one clear error naming the setting and its valid values)."""

from __future__ import annotations

import inspect
import math
import os
import re
from collections.abc import Callable
from typing import Any

import torch as th

from bepal_envs import ENV_SPECS, get_spec
from bepal_envs.validation import ANYTHING, FLAG, NULL, Rule, choice_error, integer, number, one_of
from bepal_envs.registry import env_family
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common import safe_load
from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.yaml_files import read_yaml_mapping

ALGOS: dict[str, dict[str, Any]] = {
    "bepal": {"policy": "TarMACPolicy", "aux": True},
    "tarmac": {"policy": "TarMACPolicy", "aux": False},
    "bepal_graph": {"policy": "MAGICPolicy", "aux": True},
    "magic": {"policy": "MAGICPolicy", "aux": False},
    "ic3net": {"policy": "IC3NetPolicy", "aux": False},
    "commnet": {"policy": "CommNetPolicy", "aux": False},
}

# YAML names of the optimizers a model may use (the classes a saved model may name: safe_load.OPTIMIZERS)
OPTIMIZERS: dict[str, type[th.optim.Optimizer]] = {name.lower(): cls for name, cls in safe_load.OPTIMIZERS.items()}

# Keys the experiment manager consumes itself; every other key goes to BEPAL(...).
ZOO_KEYS = ("n_timesteps", "n_envs", "n_eval_envs", "env_kwargs", "policy", "num_threads", "curriculum")
ALGO_KEYS = tuple(
    p for p in inspect.signature(BEPAL.__init__).parameters if p not in ("self", "policy", "env", "_init_setup_model")
)
SCHEDULE_KEYS = ("learning_rate", "clip_range", "imitation_coef", "teacher_prob")


def linear_schedule(initial: float, final: float = 0.0) -> Any:
    """Linear from ``initial`` (start of training) to ``final`` (end); SB3 passes the remaining progress."""

    def schedule(progress_remaining: float) -> float:
        return final + (initial - final) * progress_remaining

    schedule.__name__ = f"linear_{initial}_{final}"
    return schedule


def step_schedule(value: float, until: float) -> Any:
    """``value`` during the first ``until`` fraction of training, then 0 (a teacher warm-up)."""

    def schedule(progress_remaining: float) -> float:
        return value if 1.0 - progress_remaining < until else 0.0

    return schedule


def sigmoid_schedule(center: float, width: float) -> Any:
    """``1 / (1 + exp((f - center) / width))`` of the trained fraction f: the authors' teacher probability
    ``1 / (1 + exp(epoch - 6000))`` of 8001 epochs is ``center=0.75, width=1/8001``."""

    def schedule(progress_remaining: float) -> float:
        z = (1.0 - progress_remaining - center) / width
        return 0.0 if z > 50 else 1.0 / (1.0 + math.exp(z))

    return schedule


def parse_schedule(key: str, value: Any) -> Any:
    """Schedules from YAML values: a number, ``"lin_<x>"`` (x to 0), or ``{"linear": [start, end]}`` /
    ``{"step": [value, until_fraction]}`` / ``{"sigmoid": [center_fraction, width]}``."""
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, str):
        match = re.fullmatch(r"lin_([0-9.eE+-]+)", value)
        if match:
            return linear_schedule(float(match.group(1)))
    if isinstance(value, dict) and len(value) == 1:
        ((kind, args),) = value.items()
        builders: dict[str, Callable[..., Any]] = {
            "linear": linear_schedule,
            "step": step_schedule,
            "sigmoid": sigmoid_schedule,
        }
        if kind in builders and isinstance(args, list) and len(args) == 2:
            try:
                numbers = [float(a) for a in args]
            except (TypeError, ValueError):
                numbers = []
            if len(numbers) == 2 and all(map(math.isfinite, numbers)) and not (kind == "sigmoid" and numbers[1] <= 0):
                return builders[kind](*numbers)
    raise ValueError(
        f"Bad schedule for {key}: {value!r}; use a number, 'lin_<x>', "
        "{linear: [a, b]}, {step: [v, until]} or {sigmoid: [center, width > 0]} (two finite numbers)"
    )


# what policy_kwargs may hold: the policy's own arguments (spaces and the schedule come from the algorithm)
POLICY_KWARGS = tuple(
    name
    for name in inspect.signature(CommActorCriticPolicy.__init__).parameters
    if name not in ("self", "observation_space", "action_space", "lr_schedule", "use_sde", "comm")  # comm: the --algo
)


def parse_policy_kwargs(policy_kwargs: dict[str, Any]) -> dict[str, Any]:
    if not isinstance(policy_kwargs, dict):
        raise ValueError(f"policy_kwargs must be a mapping such as {{hidden_size: 128, gate: false}}, got {policy_kwargs!r}")
    kwargs = dict(policy_kwargs)
    for key in kwargs:
        if key not in POLICY_KWARGS:  # "{hidden_size:0}" (no space) is YAML for the key "hidden_size:0"
            raise choice_error("policy_kwargs key", key, POLICY_KWARGS)
    COUNT.check("policy_kwargs hidden_size", kwargs.get("hidden_size", 1))
    if "optimizer_class" in kwargs:
        name = kwargs["optimizer_class"]
        if name not in OPTIMIZERS:
            raise choice_error("optimizer_class", name, OPTIMIZERS)
        kwargs["optimizer_class"] = OPTIMIZERS[name]
    return kwargs


# Where a protocol's YAML lives under hyperparams/: the zoo's own settings, or the authors' training.
PROTOCOLS = {"zoo": "", "paper": "paper"}


def read_hyperparams(algo: str, env_id: str, path: str | None = None, protocol: str = "zoo") -> dict[str, Any]:
    """The YAML entry of ``env_id`` in ``hyperparams/<algo>.yml`` (``protocol`` "paper":
    ``hyperparams/paper/<algo>.yml``; or ``path``), read with ``yaml.safe_load``."""
    if algo not in ALGOS:
        raise choice_error("algo", algo, ALGOS)
    if protocol not in PROTOCOLS:
        raise choice_error("protocol", protocol, PROTOCOLS)
    path = path or os.path.join(hyperparams_dir(), PROTOCOLS[protocol], f"{algo}.yml")
    table = read_yaml_mapping(path, "hyperparameter file")
    if env_id not in table and env_family(env_id) in table:
        env_id = env_family(env_id)
    if env_id not in table:
        raise ValueError(f"No hyperparameters for {env_id!r} in {path}; it has: {', '.join(map(str, table))}")
    if not isinstance(table[env_id], dict):
        raise ValueError(f"The entry {env_id!r} of {path} must be a mapping of hyperparameters, got {table[env_id]!r}")
    return dict(table[env_id])


def check_hyperparams(hyperparams: dict[str, Any]) -> None:
    for key in hyperparams:
        if key not in ZOO_KEYS and key not in ALGO_KEYS:
            raise choice_error("hyperparameter", key, sorted(ZOO_KEYS + ALGO_KEYS))


def _is_schedule(value: Any) -> bool:
    """A schedule's spelling (``"lin_<x>"``, ``{linear: [a, b]}``, ...): its values are checked once parsed."""
    return isinstance(value, str | dict)


SCHEDULE = Rule(_is_schedule, "a schedule")
COUNT = integer(at_least=1)

# What each numeric setting may be (bepal_envs.validation: the rules env settings and campaign plans pass
# too). Schedules (strings or mappings) are checked by parse_schedule; null is allowed only where it has a meaning.
VALUE_RULES: dict[str, Rule] = {
    "n_timesteps": COUNT,
    "n_envs": COUNT,
    "n_eval_envs": one_of(COUNT, NULL),
    "num_threads": one_of(integer(at_least=0).noting("0: the library default"), NULL),
    "n_steps": COUNT,
    "batch_size": one_of(COUNT.noting("games per minibatch"), NULL),
    "n_epochs": COUNT,
    "bptt_len": COUNT,
    "grid_every": COUNT,
    "motion_horizon": COUNT,
    "teacher_steps": one_of(integer(at_least=0), NULL),
    "gamma": number(0, 1),
    "gae_lambda": number(0, 1),
    "max_grad_norm": one_of(number(above=0), NULL).noting("no clipping"),
    "ent_coef": number(at_least=0),
    "vf_coef": number(at_least=0),
    "aux_coef": number(at_least=0),
    "vector_coef": number(at_least=0),
    "grid_coef": number(at_least=0),
    "learning_rate": one_of(number(above=0), SCHEDULE),
    "clip_range": one_of(number(above=0), SCHEDULE, NULL).noting("A2C"),
    "imitation_coef": one_of(number(at_least=0), SCHEDULE),
    "teacher_prob": one_of(number(0, 1, kind="a probability"), SCHEDULE),
    "imitate_own_steps": FLAG,
    "teacher_policy_gradient": FLAG,
    "normalize_advantage": FLAG,
    "bootstrap_time_limits": FLAG,
}
# The values a schedule may take over training (its start must also pass the rule above; a schedule may end at 0)
SCHEDULE_RANGES: dict[str, tuple[float, float]] = {
    "learning_rate": (0.0, math.inf),
    "clip_range": (0.0, math.inf),
    "imitation_coef": (0.0, math.inf),
    "teacher_prob": (0.0, 1.0),
}


def check_schedule(key: str, raw: Any, schedule: Callable[[float], float]) -> None:
    """Raise unless ``schedule`` (parsed from ``raw``) stays finite and in its key's range over training and
    starts at a valid value."""
    low, high = SCHEDULE_RANGES.get(key, (-math.inf, math.inf))
    rule = VALUE_RULES.get(key, ANYTHING)
    for progress_remaining in [i / 20 for i in range(20, -1, -1)]:  # from the start of training
        value = schedule(progress_remaining)
        if not (math.isfinite(value) and low <= value <= high) or (progress_remaining == 1.0 and not rule.accepts(value)):
            raise ValueError(
                f"hyperparameter {key} must be {rule.expected} throughout training (it may end at {low:g}), "
                f"got {raw!r}: {value} at {1 - progress_remaining:.0%} of training"
            )


def check_values(hyperparams: dict[str, Any]) -> None:
    """Raise on the first setting outside its valid values, naming it, its value and what it may be."""
    for key, rule in VALUE_RULES.items():
        if key in hyperparams:
            rule.check(f"hyperparameter {key}", hyperparams[key])


def grid_loss_on(model_kwargs: dict[str, Any]) -> bool:
    """Whether ``BEPAL(**model_kwargs)`` trains the grid belief loss (lambda > 0 and nu > 0; both default to 0)."""
    return model_kwargs.get("aux_coef", 0.0) > 0 and model_kwargs.get("grid_coef", 0.0) > 0


def belief_env_kwargs(env_id: str, env_kwargs: dict[str, Any], model_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` with the belief targets ``BEPAL(**model_kwargs)`` trains on switched on: ``belief_grid``
    where its grid loss is on and the game keeps a grid (``has_belief_grid``).

    The algorithm asks the env for its grid target, so no YAML flag has to be kept in step with ``grid_coef``
    (a setting given explicitly is kept; :func:`check_belief_targets` refuses one that turns the target off).
    The grid costs a recency map per agent, so an env without the grid loss is made without it.
    """
    if grid_loss_on(model_kwargs) and get_spec(env_id).game.has_belief_grid:
        return {"belief_grid": True, **env_kwargs}
    return dict(env_kwargs)


def check_belief_targets(env_id: str, hyperparams: dict[str, Any]) -> None:
    """Raise if a belief loss is asked for that ``env_id`` (with its ``env_kwargs``) gives no target for.

    Caught here, when settings are read, rather than when the model is built after the envs have started.
    """
    if not grid_loss_on({"aux_coef": 1.0, **hyperparams}):  # a belief preset's aux_coef defaults to 1
        return
    if not get_spec(env_id).game.has_belief_grid:
        with_grid = [e for e, spec in ENV_SPECS.items() if spec.game.has_belief_grid]
        raise ValueError(
            f"grid_coef {hyperparams['grid_coef']} needs a grid belief target, which {env_id} has not; "
            f"set grid_coef: 0.0, or use one of {', '.join(with_grid)}"
        )
    asked = (hyperparams.get("env_kwargs") or {}).get("belief_grid", True)
    if not asked:
        raise ValueError(
            f"grid_coef {hyperparams['grid_coef']} needs the grid target, which env_kwargs belief_grid: {asked!r} "
            "turns off; leave belief_grid out (the grid loss turns it on) or set grid_coef: 0.0"
        )


def split_hyperparams(
    algo: str, hyperparams: dict[str, Any], env_id: str | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Validate and convert YAML hyperparameters into (zoo settings, BEPAL keyword arguments).

    :param env_id: the env they train on, to check that it gives the belief targets they ask for
    """
    check_hyperparams(hyperparams)
    check_values(hyperparams)
    if env_id is not None and ALGOS[algo]["aux"]:
        check_belief_targets(env_id, hyperparams)
    zoo = {k: hyperparams[k] for k in ZOO_KEYS if k in hyperparams}
    kwargs = {k: v for k, v in hyperparams.items() if k not in ZOO_KEYS}
    for key in SCHEDULE_KEYS:
        if key in kwargs and kwargs[key] is not None:
            raw = kwargs[key]
            kwargs[key] = parse_schedule(key, raw)
            if callable(kwargs[key]):
                check_schedule(key, raw, kwargs[key])
    if "policy_kwargs" in kwargs:
        kwargs["policy_kwargs"] = parse_policy_kwargs(kwargs["policy_kwargs"])
    preset = ALGOS[algo]
    if zoo.get("policy", preset["policy"]) != preset["policy"]:  # a model saved under --algo must be that algo's
        others = [name for name, p in ALGOS.items() if p["policy"] == zoo["policy"]]
        hint = f"train {', '.join(others)} with --algo instead" if others else f"policies: {preset['policy']}"
        raise ValueError(
            f"hyperparameter policy must be {preset['policy']} (what --algo {algo} trains), got {zoo['policy']!r}: {hint}"
        )
    zoo.setdefault("policy", preset["policy"])
    if not preset["aux"]:
        kwargs["aux_coef"] = 0.0
    elif kwargs.get("aux_coef", 1.0) <= 0:
        raise ValueError(f"{algo} is a belief-auxiliary preset: aux_coef must be > 0, got {kwargs['aux_coef']}")
    else:
        kwargs.setdefault("aux_coef", 1.0)
    return zoo, kwargs


def hyperparams_dir() -> str:
    """The zoo's ``hyperparams/`` folder: package data in a wheel, a link to the repository's in a checkout."""
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "hyperparams")
