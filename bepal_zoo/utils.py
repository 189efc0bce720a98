"""Zoo plumbing: algorithm presets, hyperparameter parsing (no eval), schedules, run folders."""

from __future__ import annotations

import argparse
import glob
import importlib
import inspect
import math
import os
import re
import sys
from collections.abc import Callable
from typing import Any, NoReturn

import numpy as np
import torch as th
import yaml

from bepal_envs import ENV_SPECS, get_spec, list_envs
from bepal_envs.core import choice_error
from bepal_envs.registry import env_family
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.cli import command_name
from bepal_zoo.common.extras import require_simulator
from bepal_zoo.common import run_folder, safe_load
from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.yaml_files import read_yaml_mapping

# CLI algorithms are presets of one class: a baseline and its BEPAL twin differ only in the belief loss.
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
        if kind in builders and isinstance(args, list):
            return builders[kind](*map(float, args))
    raise ValueError(
        f"Bad schedule for {key}: {value!r}; use a number, 'lin_<x>', "
        "{linear: [a, b]}, {step: [v, until]} or {sigmoid: [center, width]}"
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
    hidden = kwargs.get("hidden_size", 1)
    if not _is_int(hidden) or hidden < 1:
        raise ValueError(f"Bad policy_kwargs hidden_size: {hidden!r}; it must be an integer >= 1")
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


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _is_schedule(value: Any) -> bool:
    """A schedule's spelling (``"lin_<x>"``, ``{linear: [a, b]}``, ...): its values are checked once parsed."""
    return isinstance(value, str | dict)


# What each numeric setting may be: a check and how the error names the valid values. Schedules (strings or
# mappings) are checked by parse_schedule; None is allowed only where it has a meaning.
VALUE_RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "n_timesteps": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "n_envs": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "n_eval_envs": (lambda v: v is None or (_is_int(v) and v >= 1), "an integer >= 1 or null"),
    "num_threads": (lambda v: v is None or (_is_int(v) and v >= 0), "an integer >= 0 (0: the library default)"),
    "n_steps": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "batch_size": (lambda v: v is None or (_is_int(v) and v >= 1), "an integer >= 1 (games per minibatch) or null"),
    "n_epochs": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "bptt_len": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "grid_every": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "motion_horizon": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "teacher_steps": (lambda v: v is None or (_is_int(v) and v >= 0), "an integer >= 0 or null"),
    "gamma": (lambda v: _is_number(v) and 0 <= v <= 1, "a number in [0, 1]"),
    "gae_lambda": (lambda v: _is_number(v) and 0 <= v <= 1, "a number in [0, 1]"),
    "max_grad_norm": (lambda v: v is None or (_is_number(v) and v > 0), "a number > 0 or null (no clipping)"),
    "ent_coef": (lambda v: _is_number(v) and v >= 0, "a number >= 0"),
    "vf_coef": (lambda v: _is_number(v) and v >= 0, "a number >= 0"),
    "aux_coef": (lambda v: _is_number(v) and v >= 0, "a number >= 0"),
    "vector_coef": (lambda v: _is_number(v) and v >= 0, "a number >= 0"),
    "grid_coef": (lambda v: _is_number(v) and v >= 0, "a number >= 0"),
    "learning_rate": (lambda v: _is_schedule(v) or (_is_number(v) and v > 0), "a number > 0 or a schedule"),
    "clip_range": (
        lambda v: v is None or _is_schedule(v) or (_is_number(v) and v > 0),
        "a number > 0, a schedule or null (A2C)",
    ),
    "imitation_coef": (lambda v: _is_schedule(v) or (_is_number(v) and v >= 0), "a number >= 0 or a schedule"),
    "teacher_prob": (lambda v: _is_schedule(v) or (_is_number(v) and 0 <= v <= 1), "a probability in [0, 1] or a schedule"),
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
    valid, expected = VALUE_RULES.get(key, (lambda v: True, "valid"))
    for progress_remaining in [i / 20 for i in range(20, -1, -1)]:  # from the start of training
        value = schedule(progress_remaining)
        if not (math.isfinite(value) and low <= value <= high) or (progress_remaining == 1.0 and not valid(value)):
            raise ValueError(
                f"Bad hyperparameter {key}: {raw!r} is {value} at {1 - progress_remaining:.0%} of training; "
                f"it must be {expected} throughout (it may end at {low:g})"
            )


def check_values(hyperparams: dict[str, Any]) -> None:
    """Raise on the first setting outside its valid values, naming it, its value and what it may be."""
    for key, (valid, expected) in VALUE_RULES.items():
        if key in hyperparams and not valid(hyperparams[key]):
            raise ValueError(f"Bad hyperparameter {key}: {hyperparams[key]!r}; it must be {expected}")


def check_belief_targets(env_id: str, hyperparams: dict[str, Any]) -> None:
    """Raise if a belief loss is asked for that ``env_id`` (with its ``env_kwargs``) gives no target for.

    Caught here, when settings are read, rather than when the model is built after the envs have started.
    """
    if hyperparams.get("aux_coef", 1.0) <= 0 or hyperparams.get("grid_coef", 0.0) <= 0:
        return
    if not get_spec(env_id).game.has_belief_grid:
        with_grid = [e for e, spec in ENV_SPECS.items() if spec.game.has_belief_grid]
        raise ValueError(
            f"grid_coef {hyperparams['grid_coef']} needs a grid belief target, which {env_id} has not; "
            f"set grid_coef: 0.0, or use one of {', '.join(with_grid)}"
        )
    if not (hyperparams.get("env_kwargs") or {}).get("belief_grid", False):
        raise ValueError(f"grid_coef {hyperparams['grid_coef']} needs env_kwargs belief_grid: true (the grid target)")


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
        raise ValueError(f"Bad hyperparameter policy: {zoo['policy']!r}; --algo {algo} trains a {preset['policy']} ({hint})")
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


def get_latest_run_id(log_path: str, env_id: str) -> int:
    """Highest ``N`` among ``<log_path>/<env_id>_N`` folders (0 if none), as rl-zoo3 numbers runs."""
    best = 0
    for path in glob.glob(os.path.join(glob.escape(log_path), f"{glob.escape(env_id)}_[0-9]*")):
        suffix = path.rsplit("_", 1)[-1]
        if suffix.isdigit():
            best = max(best, int(suffix))
    return best


def reserve_run_folder(log_path: str, env_id: str) -> str:
    """Create and return the next free ``<log_path>/<env_id>_<N>``.

    ``os.makedirs(exist_ok=False)`` makes the reservation atomic, so runs started at the same moment get
    different folders.
    """
    run_id = get_latest_run_id(log_path, env_id) + 1
    while True:
        path = os.path.join(log_path, f"{env_id}_{run_id}")
        try:
            os.makedirs(path)
            return path
        except FileExistsError:
            run_id += 1


def add_env_packages_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--env-packages",
        nargs="+",
        default=[],
        metavar="MODULE",
        help="modules to import first, which register extra env ids (bepal_envs.register_env), as rl-zoo's --gym-packages",
    )


def import_env_packages(argv: list[str]) -> None:
    """Import the modules named by ``--env-packages`` in ``argv``, before the parser checks ``--env``."""
    pre = argparse.ArgumentParser(add_help=False, allow_abbrev=False)  # --env is not --env-packages
    add_env_packages_argument(pre)
    known, _ = pre.parse_known_args(argv)
    for module in known.env_packages:
        try:
            importlib.import_module(module)
        except ImportError as error:
            raise SystemExit(f"{command_name()}: error: --env-packages {module}: {error}") from None


def parse_command_line(build_parser: Callable[[], argparse.ArgumentParser], argv: list[str] | None) -> argparse.Namespace:
    """A command's arguments (``sys.argv[1:]`` where ``argv`` is None), after importing its ``--env-packages``:
    they register the env ids that ``--env`` is checked against."""
    argv = list(sys.argv[1:] if argv is None else argv)
    import_env_packages(argv)
    return build_parser().parse_args(argv)


def parse_key_values(items: list[str], option: str = "--hyperparams") -> dict[str, Any]:
    """``["n_envs:32", "policy_kwargs:{hidden_size: 128}"]`` -> dict, values read with ``yaml.safe_load``.

    :param option: the command-line option the items came from, for the error message
    """
    out = {}
    for item in items:
        if ":" not in item:
            raise ValueError(f"Bad {option} item {item!r}: expected key:value")
        key, value = item.split(":", 1)
        out[key.strip()] = yaml.safe_load(value)
    return out


# ----------------------------------------------------------------------------------- command-line types
def exit_with_error(error: object) -> NoReturn:
    """End a command as argparse ends one on a bad argument: one ``bepal_zoo <command>: error:`` line on
    stderr, exit status 2."""
    print(f"{command_name()}: error: {error}", file=sys.stderr)
    raise SystemExit(2)


def env_id_type(value: str) -> str:
    """An argparse type: a registered id (or a parametric one such as ``rware-small-6ag``) whose simulator is
    installed."""
    try:
        get_spec(value)
        require_simulator(value)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from error
    return value


def positive_int(value: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        number = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not an integer") from None
    if number < 1:
        raise argparse.ArgumentTypeError(f"{number} is not >= 1")
    return number


def torch_device(value: str) -> str:
    """An argparse type: a device torch knows (``cpu``, ``cuda``, ``cuda:1``, ...) or ``auto``, that this
    machine has (SB3 would quietly fall back to the CPU for a CUDA device it cannot find)."""
    try:
        check_device(value)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return value


def check_device(value: str) -> None:
    """Raise a one-line ``ValueError`` unless ``value`` is ``auto`` or a device of this machine."""
    if value == "auto":
        return
    try:
        device = th.device(value)
    except RuntimeError as error:
        raise ValueError(str(error).split("\n")[0]) from None
    if device.type == "cuda" and not th.cuda.is_available():
        build = "a CPU-only build" if th.version.cuda is None else f"CUDA {th.version.cuda}, no GPU found"
        raise ValueError(
            f"device {value!r}: this machine has no CUDA device (torch {th.__version__}, {build}); use cpu or auto"
        )
    if device.type == "cuda" and device.index is not None and device.index >= th.cuda.device_count():
        raise ValueError(f"device {value!r}: this machine has {th.cuda.device_count()} CUDA devices")


def label_pair(text: str) -> tuple[str, str]:
    """An argparse type: ``"bepal:tarmac"`` -> ``("bepal", "tarmac")`` (a method and its baseline)."""
    first, sep, second = text.partition(":")
    if not (sep and first and second):
        raise argparse.ArgumentTypeError(f"expected FIRST:SECOND such as bepal:tarmac, got {text!r}")
    return first, second


# ------------------------------------------------------------------------ run folders and their models
DEFAULT_FOLDER = "bepal-trained-agents"

# the zoo of the checkout this package runs from (an editable install), found from any working directory
CHECKOUT_ZOO = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), DEFAULT_FOLDER)


def run_folders(log_folder: str, algo: str, env_id: str) -> list[str]:
    pattern = os.path.join(glob.escape(log_folder), algo, f"{glob.escape(env_id)}_[0-9]*")
    return sorted(p for p in glob.glob(pattern) if os.path.isdir(p))


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags that pick a run's model and play it (shared by enjoy and the belief analyses)."""
    parser.add_argument("--algo", required=True, choices=list(ALGOS), help="algorithm preset")
    parser.add_argument("--env", required=True, type=env_id_type, metavar="ENV", help=f"one of {', '.join(list_envs())}")
    add_model_arguments(parser)
    add_play_arguments(parser)


def add_model_arguments(parser: argparse.ArgumentParser, run_name: str = "<env>_<N>") -> None:
    """The flags that pick the run folder and the model in it (:func:`find_run`, :func:`model_path`)."""
    parser.add_argument("-f", "--folder", default=DEFAULT_FOLDER, help="root of the run folders (bepal_zoo.train: logs)")
    parser.add_argument("--exp-id", type=int, default=0, help=f"N of the run folder {run_name} (0: the latest)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--load-best", action="store_true", help="load best_model.zip instead of the final model")
    which.add_argument("--load-checkpoint", type=int, metavar="STEPS", help="load rl_model_<STEPS>_steps.zip")


def add_play_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of how a loaded model plays: seed, greedy or sampled actions, device and threads."""
    parser.add_argument("--seed", type=int, default=0, help="seed of the games and of the sampled actions")
    parser.add_argument("--deterministic", action="store_true", help="greedy actions (default: sampled)")
    parser.add_argument("--device", type=torch_device, default="cpu", help="torch device of the policy (cpu, cuda, auto)")
    parser.add_argument("--num-threads", type=int, default=1, help="torch and BLAS threads (0: their defaults)")


def find_run(folder: str, algo: str, env_id: str, exp_id: int = 0) -> str:
    """The run folder ``<folder>/<algo>/<env_id>_<exp_id>`` (``exp_id`` 0: the latest), or an error naming what exists.

    The default folder, ``bepal-trained-agents``, is looked for in the working directory, then in the checkout
    the package runs from.
    """
    if folder == DEFAULT_FOLDER and not os.path.isdir(folder) and os.path.isdir(CHECKOUT_ZOO):
        folder = CHECKOUT_ZOO
    if not os.path.isdir(folder):
        hint = (
            f"download an agent with python -m bepal_zoo.load_from_hub --algo {algo} --env {env_id} (it writes "
            f"{DEFAULT_FOLDER}/), or pass your run folders with -f (bepal_zoo.train writes them to logs: -f logs)"
        )
        raise FileNotFoundError(f"No folder {folder!r} here or in a checkout: {hint}")
    runs = {int(suffix): path for path in run_folders(folder, algo, env_id) if (suffix := path.rsplit("_", 1)[1]).isdigit()}
    if not runs:
        algos = [name for name in ALGOS if run_folders(folder, name, env_id)]
        algo_dir = os.path.join(folder, algo)
        names = os.listdir(algo_dir) if os.path.isdir(algo_dir) else []
        envs = sorted({name.rsplit("_", 1)[0] for name in names if "_" in name and name.rsplit("_", 1)[1].isdigit()})
        raise FileNotFoundError(
            f"No runs of {algo} on {env_id} under {folder}; {algo} has runs on: {', '.join(envs) or 'nothing'}; "
            f"algos with {env_id} runs: {', '.join(algos) or 'none'}"
        )
    if exp_id < 0:
        raise ValueError(f"--exp-id must be >= 0 (0: the latest run), got {exp_id}")
    exp_id = exp_id or get_latest_run_id(os.path.join(folder, algo), env_id)
    if exp_id not in runs:
        raise FileNotFoundError(
            f"No run folder {os.path.join(folder, algo, f'{env_id}_{exp_id}')}; "
            f"valid --exp-id: {', '.join(map(str, sorted(runs)))} (0: the latest)"
        )
    return runs[exp_id]


def model_path(run: str, env_id: str, load_best: bool = False, load_checkpoint: int | None = None) -> str:
    """The model file to load from ``run``, or an error naming the models there."""
    steps = [step for step, _ in run_folder.checkpoints(run)]
    listed = f"checkpoints (--load-checkpoint): {', '.join(map(str, steps))}" if steps else "no checkpoints (--save-freq)"
    if load_checkpoint is not None:
        path = os.path.join(run, f"rl_model_{load_checkpoint}_steps.zip")
        if not os.path.isfile(path):
            raise FileNotFoundError(f"No checkpoint of {load_checkpoint} steps in {run}; {listed}")
        return path
    name = "best_model.zip" if load_best else f"{env_id}.zip"
    path = os.path.join(run, name)
    if not os.path.isfile(path):
        others = [n for n in ("best_model.zip", f"{env_id}.zip") if n != name and os.path.isfile(os.path.join(run, n))]
        why = "it is saved at evaluations (--eval-freq)" if load_best else "the run may still be training"
        raise FileNotFoundError(f"No {name} in {run} ({why}); there: {', '.join(others) or 'no other model'}; {listed}")
    return path


def run_env_kwargs(run: str, env_id: str) -> dict[str, Any]:
    """The ``env_kwargs`` the run trained with (``<run>/<env_id>/config.yml``), less ``n_workers``."""
    path = os.path.join(run, env_id, "config.yml")
    if not os.path.isfile(path):
        print(f"No {path}: playing {env_id} with its default settings", file=sys.stderr)
        return {}
    with open(path) as file:
        config = yaml.safe_load(file) or {}
    kwargs = dict(config.get("env_kwargs") or {})
    kwargs.pop("n_workers", None)
    return kwargs


# -------------------------------------------------------------------------------------------- recordings
def check_video() -> None:
    """Fail before playing when ``--video`` cannot be written."""
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
    except ImportError as error:
        raise RuntimeError(
            f"--video needs imageio and imageio-ffmpeg ({error}): pip install imageio imageio-ffmpeg; "
            "--gif PATH records an animated GIF without them"
        ) from error


def write_gif(frames: list[np.ndarray], path: str, fps: float = 5.0) -> None:
    """Animated GIF of ``(H, W, 3)`` uint8 frames, looping (Pillow merges identical consecutive frames)."""
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)


def write_video(frames: list[np.ndarray], path: str, fps: float = 5.0) -> None:
    """mp4 of ``(H, W, 3)`` uint8 frames with imageio's ffmpeg writer."""
    check_video()
    import imageio.v2 as imageio

    imageio.mimwrite(path, frames, fps=fps)  # type: ignore[arg-type]
