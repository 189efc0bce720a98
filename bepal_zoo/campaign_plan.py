"""A campaign's plan: the YAML file (format in :mod:`bepal_zoo.campaign`) read and checked into its seeded runs,
each a :class:`Job` with the ``bepal_zoo.train`` command that trains it."""

from __future__ import annotations

import dataclasses
import fnmatch
import os
import sys
from typing import Any

import yaml

from bepal_envs import get_spec
from bepal_envs.validation import NULL, Rule, choice_error, integer, is_integer, one_of
from bepal_zoo.common.yaml_files import read_yaml_mapping
from bepal_zoo.presets import ALGOS, PROTOCOLS

#: folders a plan's run folders must not be written straight into
SYSTEM_FOLDERS = (
    "/",
    "/bin",
    "/boot",
    "/dev",
    "/etc",
    "/home",
    "/lib",
    "/lib64",
    "/opt",
    "/proc",
    "/root",
    "/run",
    "/sbin",
    "/srv",
    "/sys",
    "/tmp",
    "/usr",
    "/var",
)
#: of those, the ones whose every subfolder is the system's too (a plan may still use /tmp/x or /home/me/x)
SYSTEM_TREES = ("/bin", "/boot", "/dev", "/etc", "/lib", "/lib64", "/proc", "/run", "/sbin", "/sys", "/usr")
PLAN_KEYS = ("name", "log_folder", "pack_folder", "defaults", "runs")
RUN_KEYS = (
    "algo",
    "env",
    "label",
    "seeds",
    "n_timesteps",
    "save_freq",
    "eval_freq",
    "eval_episodes",
    "num_threads",
    "protocol",
    "hyperparams",
)
DEFAULTS: dict[str, Any] = {
    "seeds": [1, 2, 3],
    "n_timesteps": None,  # the YAML's n_timesteps
    "save_freq": 250_000,
    "eval_freq": 50_000,
    "eval_episodes": 128,
    "num_threads": 1,
    "protocol": "zoo",
    "hyperparams": {},
}


#: what a run's numbers may be (bepal_envs.validation: the rules hyperparameters and env settings pass too)
RUN_RULES: dict[str, Rule] = {
    "seeds": Rule(
        lambda v: isinstance(v, list) and bool(v) and all(map(is_integer, v)), "a non-empty list of integers"
    ).noting("e.g. [1, 2, 3]"),
    "n_timesteps": one_of(integer(at_least=1), NULL).noting("the YAML's"),
    "save_freq": integer(at_least=1),
    "eval_freq": integer(at_least=1),
    "eval_episodes": integer(at_least=1),
    "num_threads": integer(at_least=0),
}


@dataclasses.dataclass(frozen=True)
class Job:
    """One seeded run of a plan."""

    algo: str
    env: str
    seed: int
    label: str
    folder: str
    n_timesteps: int | None
    save_freq: int
    eval_freq: int
    eval_episodes: int
    num_threads: int
    hyperparams: dict[str, Any]
    protocol: str = "zoo"

    @property
    def name(self) -> str:
        return f"{self.label}/{self.env}_{self.seed}"

    def planned_timesteps(self) -> int:
        """The run's budget: the plan's ``n_timesteps``, else its hyperparams' or the YAML's."""
        if self.n_timesteps:
            return self.n_timesteps
        if "n_timesteps" in self.hyperparams:
            return int(self.hyperparams["n_timesteps"])
        from bepal_zoo.presets import read_hyperparams  # torch and the algorithms: only where the YAML decides

        return int(read_hyperparams(self.algo, self.env, protocol=self.protocol).get("n_timesteps") or 0)

    def command(self) -> list[str]:
        argv = [sys.executable, "-m", "bepal_zoo.train", "--algo", self.algo, "--env", self.env]
        argv += ["--seed", str(self.seed), "--run-folder", self.folder, "--verbose", "0"]
        argv += ["--save-freq", str(self.save_freq), "--eval-freq", str(self.eval_freq)]
        argv += ["--eval-episodes", str(self.eval_episodes), "--num-threads", str(self.num_threads)]
        if self.n_timesteps:
            argv += ["-n", str(self.n_timesteps)]
        if self.protocol != "zoo":
            argv += ["--protocol", self.protocol]
        if self.hyperparams:
            argv += ["--hyperparams", *(f"{k}:{_flow_yaml(v)}" for k, v in self.hyperparams.items())]
        return argv


def _flow_yaml(value: Any) -> str:
    """``value`` as one line of YAML that ``parse_key_values`` reads back unchanged (JSON would write 1e-06,
    which YAML 1.1 reads as a string)."""
    return str(yaml.safe_dump(value, default_flow_style=True, width=1_000_000)).strip().removesuffix("...").strip()


@dataclasses.dataclass
class Plan:
    name: str
    log_folder: str
    pack_folder: str | None
    jobs: list[Job]


def _check_keys(where: str, mapping: Any, valid: tuple[str, ...]) -> None:
    if not isinstance(mapping, dict):
        raise ValueError(f"{where} must be a mapping, got {mapping!r}")
    for key in mapping:
        if key not in valid:
            raise choice_error(f"key in {where}", key, valid)


def plan_root(path: str, name: str, log_folder: str | None) -> str:
    """The absolute root of a plan's run folders (``logs/campaigns/<name>`` by default); never a system folder."""
    root = os.path.abspath(os.path.expanduser(log_folder or os.path.join("logs", "campaigns", name)))
    real = os.path.realpath(root)  # "//", "/etc/../etc", a link into /proc: where the folders would really go
    in_tree = any(real == tree or real.startswith(tree + os.sep) for tree in SYSTEM_TREES)
    if in_tree or {root, real} & {*SYSTEM_FOLDERS, os.path.expanduser("~")}:
        raise ValueError(f"log_folder of {path} is {root}: run folders go in a folder of their own, e.g. ~/bepal-runs/{name}")
    return root


def _check_run(run: dict[str, Any], index: int, path: str) -> None:
    """Raise on the first value of run ``index`` (its entry over the defaults) that a training run would refuse."""
    for key in ("algo", "env"):
        if key not in run:
            raise ValueError(f"run {index} of {path} has no {key!r}")
    for key, rule in RUN_RULES.items():
        rule.check(f"{key} of run {index} of {path}", run[key])
    if run["algo"] not in ALGOS:
        raise choice_error(f"algo of run {index}", run["algo"], ALGOS)
    get_spec(run["env"])  # an unknown env id fails with the valid ones
    if run["protocol"] not in PROTOCOLS:
        raise choice_error(f"protocol of run {index}", run["protocol"], PROTOCOLS)


def read_plan(path: str, log_folder: str | None = None) -> Plan:
    """Parse and check a plan file; ``log_folder`` overrides the plan's."""
    raw = read_yaml_mapping(path, "plan")
    _check_keys(f"plan {path}", raw, PLAN_KEYS)
    if not raw.get("runs"):
        raise ValueError(f"plan {path} lists no runs (a 'runs:' list of {{algo: ..., env: ...}})")
    if not isinstance(raw["runs"], list):
        raise ValueError(f"runs of plan {path} must be a list of {{algo: ..., env: ...}}, got {raw['runs']!r}")
    name = str(raw.get("name") or os.path.splitext(os.path.basename(path))[0])
    root = plan_root(path, name, log_folder or raw.get("log_folder"))
    _check_keys(f"defaults of {path}", raw.get("defaults", {}), RUN_KEYS)
    defaults = {**DEFAULTS, **raw.get("defaults", {})}
    jobs: list[Job] = []
    for index, entry in enumerate(raw["runs"]):
        _check_keys(f"run {index} of {path}", entry, RUN_KEYS)
        run = {**defaults, **entry}
        for where, mapping in (("defaults", defaults), (f"run {index}", entry)):
            if not isinstance(mapping.get("hyperparams") or {}, dict):
                raise ValueError(f"hyperparams of {where} of {path} must be a mapping, got {mapping['hyperparams']!r}")
        # a run's hyperparams add to (and override) the defaults' instead of replacing them
        run["hyperparams"] = {**(defaults.get("hyperparams") or {}), **(entry.get("hyperparams") or {})}
        _check_run(run, index, path)
        label = str(run.get("label") or run["algo"])
        if "/" in label or label.startswith("."):  # a label names a folder under the log folder
            raise ValueError(f"label of run {index} of {path} must be a plain folder name, got {label!r}")
        for seed in run["seeds"]:
            jobs.append(
                Job(
                    algo=run["algo"],
                    env=run["env"],
                    seed=int(seed),
                    label=label,
                    folder=os.path.join(root, label, f"{run['env']}_{int(seed)}"),
                    n_timesteps=int(run["n_timesteps"]) if run["n_timesteps"] else None,
                    save_freq=int(run["save_freq"]),
                    eval_freq=int(run["eval_freq"]),
                    eval_episodes=int(run["eval_episodes"]),
                    num_threads=int(run["num_threads"]),
                    hyperparams=dict(run["hyperparams"] or {}),
                    protocol=str(run["protocol"]),
                )
            )
    names = [job.name for job in jobs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"plan {path} lists these runs twice (give one a 'label'): {', '.join(duplicates)}")
    pack = raw.get("pack_folder")
    return Plan(name, root, os.path.abspath(os.path.expanduser(pack)) if pack else None, jobs)


def select_runs(plan: Plan, patterns: list[str]) -> Plan:
    """``plan`` with the runs whose label or ``label/env_seed`` name matches one of ``patterns`` (fnmatch)."""

    def matches(job: Job, pattern: str) -> bool:
        return fnmatch.fnmatchcase(job.label, pattern) or fnmatch.fnmatchcase(job.name, pattern)

    for pattern in patterns:
        if not any(matches(job, pattern) for job in plan.jobs):
            labels = ", ".join(dict.fromkeys(job.label for job in plan.jobs))
            raise ValueError(f"--only {pattern!r} matches no run of the plan; its labels: {labels} (runs: LABEL/ENV_SEED)")
    return dataclasses.replace(plan, jobs=[job for job in plan.jobs if any(matches(job, p) for p in patterns)])
