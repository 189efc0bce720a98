"""Run folders (``<log folder>/<algo>/<env>_<N>/``): numbering new ones as rl-zoo3 does, finding a run and the
model in it, the env settings it trained with, and loading that model."""

from __future__ import annotations

import glob
import os
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from bepal_zoo.common.yaml_files import read_yaml_mapping

if TYPE_CHECKING:
    from bepal_zoo.bepal.bepal import BEPAL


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


DEFAULT_FOLDER = "bepal-trained-agents"

# the zoo of the checkout this package runs from (an editable install), found from any working directory
CHECKOUT_ZOO = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), DEFAULT_FOLDER)


def run_folders(log_folder: str, algo: str, env_id: str) -> list[str]:
    pattern = os.path.join(glob.escape(log_folder), algo, f"{glob.escape(env_id)}_[0-9]*")
    return sorted(p for p in glob.glob(pattern) if os.path.isdir(p))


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
        from bepal_zoo.presets import ALGOS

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
    from bepal_zoo.common import run_folder  # (SB3's logger, torch): not for the commands that only read folders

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
    config = read_yaml_mapping(path, "the run's settings")
    kwargs = config.get("env_kwargs") or {}
    if not isinstance(kwargs, dict):
        raise ValueError(f"the run's settings {path}: env_kwargs must be a mapping, got {kwargs!r}")
    kwargs = dict(kwargs)
    kwargs.pop("n_workers", None)
    return kwargs


# ----------------------------------------------------------------------------------------- a run's model
@dataclass(frozen=True)
class RunModel:
    """A model file of a run folder, and the env settings the run trained with."""

    run: str
    path: str
    env_id: str
    env_kwargs: dict[str, Any]

    def load(self, device: str = "cpu", env: Any = None) -> BEPAL:
        """The model, read safely; with ``env`` (a ``TeamVecEnv`` of the run's env) its belief decoders too."""
        return load_model(self.path, device, env)


def load_model(path: str, device: str = "cpu", env: Any = None) -> BEPAL:
    """The one way the commands read a model file: ``BEPAL.load`` (no pickle runs); ``env`` rebuilds the
    belief decoders, which need the env's target sizes."""
    from bepal_zoo.bepal.bepal import BEPAL

    return BEPAL.load(path, env=env, device=device)


def run_model(
    folder: str, algo: str, env_id: str, exp_id: int = 0, load_best: bool = False, load_checkpoint: int | None = None
) -> RunModel:
    """The model a command's ``-f / --exp-id / --load-best / --load-checkpoint`` pick (:func:`find_run`,
    :func:`model_path`), said on stdout with the env settings it will be played with."""
    run = find_run(folder, algo, env_id, exp_id)
    path = model_path(run, env_id, load_best, load_checkpoint)
    kwargs = run_env_kwargs(run, env_id)
    print(f"Loading {path}" + (f" (env_kwargs: {kwargs})" if kwargs else ""))
    return RunModel(run, path, env_id, kwargs)


# ------------------------------------------------------------------------------- finished runs of a campaign
@dataclass(frozen=True)
class Run:
    label: str
    algo: str
    env: str
    seed: int | None
    folder: str
    n_timesteps: int
    protocol: str = "zoo"
    #: trained with its preset's settings (no ``--hyperparams`` given): the paper's value applies to it
    own_settings: bool = True
    #: its training evaluations played greedy actions (``--deterministic-eval``)
    deterministic_eval: bool = False

    @property
    def model(self) -> str:
        return os.path.join(self.folder, f"{self.env}.zip")


def find_runs(folders: list[str], envs: list[str] | None = None) -> list[Run]:
    """Every finished run (a final ``<env>.zip``, and ``status.json`` finished where there is one)."""
    from bepal_zoo.common.run_folder import read_status

    runs = []
    for model in files_in_run_folders(folders, "*.zip"):
        folder, name = os.path.split(model)
        env, label = name.removesuffix(".zip"), os.path.basename(os.path.dirname(folder))
        if not os.path.basename(folder).startswith(f"{env}_") or (envs and env not in envs):
            continue  # best_model.zip, checkpoints, other envs
        status = read_status(folder)
        if not status and os.path.isfile(os.path.join(folder, "status.json")):  # unreadable: may be unfinished
            print(f"Skipping {folder}: its status.json cannot be read (resume the run to rewrite it)", file=sys.stderr)
            continue
        if status and status.get("finished") is not True:  # ("no" is not finished)
            continue
        config = read_run_yaml(os.path.join(folder, env, "config.yml"))
        args = read_run_yaml(os.path.join(folder, env, "args.yml"))
        steps = int(status.get("timesteps") or config.get("n_timesteps") or 0)
        protocol = str(args.get("protocol") or "zoo")
        algo, own = str(args.get("algo", label)), not args.get("hyperparams")
        greedy = bool(args.get("deterministic_eval"))
        runs.append(Run(label, algo, env, args.get("seed"), folder, steps, protocol, own, greedy))
    return runs


def files_in_run_folders(roots: list[str], name: str) -> list[str]:
    """Every file matching ``name`` (a glob) in a ``<root>/<label>/<env>_<N>/`` folder, root by root, each in
    path order; an error for a root that is not a folder."""
    found = []
    for root in roots:
        if not os.path.isdir(root):
            raise FileNotFoundError(f"No folder {root!r} (-f: the root of the run folders)")
        found += sorted(glob.glob(os.path.join(glob.escape(root), "*", "*_[0-9]*", name)))
    return found


def read_run_yaml(path: str) -> dict[str, Any]:
    """A run's YAML record (``<env>/config.yml``, ``<env>/args.yml``) as a mapping; empty where it is missing."""
    return read_yaml_mapping(path, "the run's record") if os.path.isfile(path) else {}
