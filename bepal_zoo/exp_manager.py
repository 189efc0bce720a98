"""Experiment manager: hyperparameters, envs, model, callbacks and the run folder of one training run.

Run folder (rl-baselines3-zoo layout)::

    <log_folder>/<algo>/<env_id>_<N>/
        <env_id>.zip                 final model
        best_model.zip               best mean team return at evaluation
        rl_model_<steps>_steps.zip   checkpoints (--save-freq)
        evaluations.npz              timesteps, results (team returns), ep_lengths, env metrics
        progress.csv                 training log (TensorBoard: <tensorboard_log>/<env_id>/<algo>_<env_id>_<N>)
        <env_id>/config.yml          the hyperparameters used
        <env_id>/args.yml            the command-line arguments
        <env_id>/command.txt         the command line

With ``--run-folder DIR`` the run is written into ``DIR`` and is resumable (``bepal_zoo.common.run_folder``):
called again on the same folder it continues from the latest checkpoint, refuses if the settings or the
learning code changed, and does nothing once ``status.json`` says the run is finished.

Under ``torchrun`` (several data-parallel workers, ``bepal_zoo.common.distributed``) every worker builds
its share of the games and the same model; rank 0 alone writes the run folder, logs and evaluates.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shlex
import sys
import warnings
import zipfile
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger, make_output_format

from bepal_envs import get_spec, make_vec_env
from bepal_envs.core import build_config
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common import distributed
from bepal_zoo.common import learning_code, run_folder, safe_load
from bepal_zoo.common.callbacks import CurriculumCallback, RunCheckpointCallback, TeamEvalCallback
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.cli_args import check_device
from bepal_zoo.presets import ALGOS, belief_env_kwargs, read_hyperparams, split_hyperparams
from bepal_zoo.runs import reserve_run_folder


class ExperimentManager:
    """Builds and runs one experiment from parsed ``bepal_zoo.train`` arguments."""

    def __init__(self, args: argparse.Namespace, argv: list[str]) -> None:
        self.args, self.argv = args, argv
        self.algo, self.env_id = args.algo, args.env
        hyperparams = read_hyperparams(self.algo, self.env_id, args.conf_file, getattr(args, "protocol", "zoo"))
        if getattr(args, "trial_id", None) is not None:  # retrain a stored trial's settings
            from bepal_zoo.study_storage import trial_hyperparams

            if not args.storage or not args.study_name:
                raise ValueError("--trial-id needs --storage and --study-name")
            hyperparams.update(trial_hyperparams(args.storage, args.study_name, args.trial_id))
        overrides = dict(args.hyperparams or {})
        # env settings merge over the YAML's (a key given replaces that key only), as --env-kwargs does
        env_kwargs = {**(hyperparams.get("env_kwargs") or {}), **(overrides.pop("env_kwargs", None) or {})}
        env_kwargs.update(getattr(args, "env_kwargs", None) or {})
        hyperparams.update(overrides)
        if env_kwargs:
            hyperparams["env_kwargs"] = env_kwargs
        self.zoo, self.model_kwargs = split_hyperparams(self.algo, hyperparams, self.env_id)
        # the envs give the belief targets the algorithm trains on (the grid where its grid loss is on);
        # config.yml records the settings the env was made with, so enjoy and the tables make the same env
        self.env_kwargs = belief_env_kwargs(self.env_id, env_kwargs, self.model_kwargs)
        if self.env_kwargs:
            hyperparams["env_kwargs"] = self.env_kwargs
        self.hyperparams = hyperparams
        if getattr(args, "device", None):
            self.model_kwargs["device"] = args.device
        if isinstance(self.model_kwargs.get("device"), str):  # a YAML's device too
            check_device(self.model_kwargs["device"])
        self.n_envs = args.n_envs or int(self.zoo.get("n_envs", 64))  # games of all workers together
        self.worker_n_envs = distributed.split_over_workers(self.n_envs, "n_envs")
        self.is_main = distributed.is_main_process()
        self.n_timesteps = args.n_timesteps or int(self.zoo.get("n_timesteps", 1_000_000))
        teacher_steps = self.model_kwargs.get("teacher_steps")
        # -i continues the model's step count (-n more env-steps): a model already past the warm-up has no teacher
        start = self._trained_agent_timesteps()
        if teacher_steps is not None and teacher_steps >= start + self.n_timesteps:
            of = f"{start:,} + {self.n_timesteps:,}" if start else f"n_timesteps={self.n_timesteps}"
            warnings.warn(f"teacher_steps={teacher_steps} >= {of}: the whole run is teacher warm-up", stacklevel=2)
        self.eval_env_kwargs = {**self.env_kwargs, **(getattr(args, "eval_env_kwargs", None) or {})}
        if args.seed is None:  # drawn, printed and saved, as rl-baselines3-zoo does, so any run can be repeated
            args.seed = distributed.broadcast_object(int(np.random.SeedSequence().generate_state(1)[0] % 2**31))
            if self.is_main:
                print(f"Seed: {args.seed} (drawn; --seed {args.seed} repeats this run)")
        self.seed = args.seed
        self.worker_seed = distributed.worker_seed(args.seed)
        self._save_path: str | None = None
        self.run_dir: str | None = getattr(args, "run_folder", None)  # --run-folder: a resumable run
        self.resumed_from: int | None = None  # steps of the checkpoint a --run-folder run continues from
        self.checkpoint_callback: RunCheckpointCallback | None = None
        self.observation_shape: tuple[int, ...] | None = None  # the training env's, once it is made

    @property
    def save_path(self) -> str:
        """The run folder: ``--run-folder``, else reserved on first use (tuning trials make none)."""
        if self._save_path is None:
            if self.run_dir:
                os.makedirs(self.run_dir, exist_ok=True)
                self._save_path = self.run_dir
            else:
                self._save_path = reserve_run_folder(os.path.join(self.args.log_folder, self.algo), self.env_id)
        return self._save_path

    def release_unused_folder(self) -> None:
        """Remove the numbered run folder reserved for this run while it is still empty (a run refused before
        it started must not leave one behind: it would be the "latest run" ``enjoy`` picks)."""
        if self._save_path is not None and not self.run_dir and os.path.isdir(self._save_path):
            with contextlib.suppress(OSError):  # not empty: something was written, keep it
                os.rmdir(self._save_path)

    @property
    def saved_config(self) -> dict[str, Any]:
        """What ``<env>/config.yml`` records (and a resumed run must match)."""
        return {**self.hyperparams, "n_envs": self.n_envs, "n_timesteps": self.n_timesteps, "seed": self.seed}

    def is_finished(self) -> bool:
        """A ``--run-folder`` run that already trained to the end."""
        if not self.run_dir:
            return False
        status = run_folder.read_status(self.save_path)
        return status.get("finished") is True and int(status.get("timesteps", 0)) >= self.n_timesteps

    def resume_checkpoint(self) -> tuple[int, str] | None:
        """The checkpoint a ``--run-folder`` run continues from (None: a fresh run), after checking that the
        folder was started with these settings and this code."""
        if not self.run_dir:
            return None
        config_path = os.path.join(self.params_path, "config.yml")
        run_folder.check_unchanged(self.save_path, config_path, self.saved_config, learning_code.code_fingerprint())
        checkpoint, damaged = run_folder.readable_checkpoint(self.save_path)
        if damaged and checkpoint is None:
            raise ValueError(
                f"Run {self.save_path}: every checkpoint is damaged ({', '.join(damaged)}, renamed *.damaged); "
                "restore one (e.g. from the plan's pack folder) or train the run afresh in a new folder"
            )
        if damaged and checkpoint is not None:
            print(f"Run {self.save_path}: {', '.join(damaged)} damaged (renamed *.damaged); continuing from {checkpoint[1]}")
        if checkpoint and not os.path.isfile(config_path):
            raise ValueError(
                f"Run {self.save_path} has a checkpoint at {checkpoint[0]:,} env-steps but no {config_path}: the settings "
                "it was started with cannot be checked; restore the file (e.g. from the plan's pack folder) or train "
                "the run afresh in a new folder"
            )
        if checkpoint and not os.path.isfile(os.path.join(self.save_path, "progress.csv")):
            print(f"Run {self.save_path}: no progress.csv; its training log starts again at {checkpoint[0]:,} env-steps")
        evaluations = os.path.join(self.save_path, "evaluations.npz")
        if checkpoint and self.args.eval_freq > 0 and checkpoint[0] >= self.args.eval_freq and not os.path.isfile(evaluations):
            raise ValueError(
                f"Run {self.save_path} has a checkpoint at {checkpoint[0]:,} env-steps but no evaluations.npz: its curve "
                "would start again from the checkpoint; restore the file (e.g. from the plan's pack folder) or train "
                "the run afresh in a new folder"
            )
        return checkpoint

    @property
    def params_path(self) -> str:
        return os.path.join(self.save_path, self.env_id)

    @property
    def n_eval_envs(self) -> int:
        """Games of the evaluation env: ``--n-eval-envs``, else the YAML's ``n_eval_envs`` (engines like GRF
        hold ~50 MB per game), else one game per episode up to 64."""
        return self.args.n_eval_envs or self.zoo.get("n_eval_envs") or min(self.args.eval_episodes, 64)

    def create_envs(self, n_envs: int, eval_env: bool = False, model_kwargs: dict[str, Any] | None = None) -> Any:
        """``n_envs`` games of the run's env (``eval_env``: of its evaluation env, seeded apart).

        :param model_kwargs: the ``BEPAL(...)`` arguments of a model other than the run's (a tuning trial's
            belief weights), whose belief targets the env must also give
        """
        seed = None if self.worker_seed is None else self.worker_seed + (10_000 if eval_env else 0)
        kwargs = self.eval_env_kwargs if eval_env else self.env_kwargs
        if model_kwargs is not None:
            kwargs = belief_env_kwargs(self.env_id, kwargs, model_kwargs)
        return make_vec_env(self.env_id, n_envs, seed=seed, **kwargs)

    def worker_kwargs(self, model_kwargs: dict[str, Any]) -> dict[str, Any]:
        """``BEPAL(...)`` arguments for this worker: ``batch_size`` counts the games of all workers."""
        kwargs = dict(model_kwargs)
        if kwargs.get("batch_size") is not None:
            kwargs["batch_size"] = distributed.split_over_workers(int(kwargs["batch_size"]), "batch_size")
        return kwargs

    def setup_threads(self) -> None:
        num_threads = self.args.num_threads or self.zoo.get("num_threads")
        if num_threads:
            set_num_threads(int(num_threads))

    def setup_experiment(self) -> BEPAL:
        self.setup_threads()
        checkpoint = self.resume_checkpoint()
        if self.is_main and self.args.verbose:  # as rl-baselines3-zoo: what this run trains with, and where
            print(f"Hyperparameters of {self.algo} on {self.env_id}:")
            settings = {**self.hyperparams, "n_timesteps": self.n_timesteps, "n_envs": self.n_envs}
            print(yaml.safe_dump(settings, sort_keys=True).rstrip())
            print(f"Seed: {self.seed}; run folder: {self.save_path}")
        env = self.create_envs(self.worker_n_envs)
        self.observation_shape = env.observation_space.shape
        model_kwargs = self.worker_kwargs(self.model_kwargs)
        load_path = checkpoint[1] if checkpoint else self.args.trained_agent
        if load_path:
            if not checkpoint:
                self.check_trained_agent(load_path, env)
            kwargs = {k: v for k, v in model_kwargs.items() if k not in ("policy_kwargs",)}
            model = BEPAL.load(load_path, env=env, **kwargs)
            if checkpoint:  # continue the run's step count, curve, log and best model from the checkpoint
                self.resumed_from = int(model.num_timesteps)
                run_folder.truncate_progress(os.path.join(self.save_path, "progress.csv"), self.resumed_from)
                rolled_back = run_folder.roll_back_best(self.save_path, checkpoint)
                if rolled_back:
                    print(f"Run {self.save_path}: {rolled_back}")
            if self.worker_seed is not None:  # seed torch, numpy and the games as a fresh run does
                # (a resumed segment draws streams of its own, the same for every resume from this checkpoint)
                model.set_random_seed(self.worker_seed + (self.resumed_from or 0))
        else:
            model = BEPAL(
                self.zoo["policy"],
                env,
                seed=self.worker_seed,
                verbose=self.args.verbose if self.is_main else 0,
                **model_kwargs,
            )
        model.set_logger(self.make_logger())  # SB3 then ignores tensorboard_log: make_logger writes TensorBoard
        return model

    def _trained_agent_timesteps(self) -> int:
        """The env-steps the ``-i`` model has trained (0 without one, or for a file that is not a model: the
        load reports that)."""
        path = getattr(self.args, "trained_agent", None)
        try:
            return run_folder.model_timesteps(path) if path else 0
        except (OSError, KeyError, ValueError, zipfile.BadZipFile):
            return 0

    def check_trained_agent(self, path: str, env: Any) -> None:
        """Refuse ``-i`` with a model of another preset (a baseline must not be a relabelled other algo) or of
        another env's observations, naming both, before it is loaded."""
        if not os.path.isfile(path):
            raise FileNotFoundError(f"--trained-agent {path!r} is not a file")
        data, _ = safe_load.read_data(path)
        objects = safe_load.safe_custom_objects(data, BEPAL.policy_aliases)
        policy, belief = objects["policy_class"].__name__, float(data.get("aux_coef", 0.0)) > 0
        if (policy, belief) != (self.zoo["policy"], float(self.model_kwargs.get("aux_coef", 0.0)) > 0):
            presets = [name for name, p in ALGOS.items() if (p["policy"], bool(p["aux"])) == (policy, belief)]
            raise ValueError(
                f"--trained-agent {path} is a {' / '.join(presets) or policy} model ({policy}, belief loss "
                f"{'on' if belief else 'off'}), not one of --algo {self.algo}: pass --algo {presets[0] if presets else '...'}"
            )
        trained, wanted = objects["observation_space"].shape, env.observation_space.shape
        trained_on = run_folder.model_env(path)
        if trained == wanted and trained_on not in (None, self.env_id):  # pp-moving and pp-obstacles look alike
            raise ValueError(
                f"--trained-agent {path} was trained on {trained_on}, not --env {self.env_id}: pass --env {trained_on} "
                f"(its observations fit {self.env_id}'s, but a run is one env's)"
            )
        if trained != wanted:
            raise ValueError(
                f"--trained-agent {path} was trained on {trained_on or 'another env'} (observations {trained}); --env "
                f"{self.env_id} has observations {wanted}: train on {trained_on or 'that env'}, or without -i"
            )

    def make_logger(self) -> Logger:
        """CSV (+ stdout, TensorBoard) in the run folder; workers other than rank 0 log nothing."""
        if not self.is_main:
            return Logger(None, [])
        formats: list[Any] = (
            [run_folder.AppendingCSVOutputFormat(os.path.join(self.save_path, "progress.csv"))]
            if self.resumed_from is not None
            else [make_output_format("csv", self.save_path)]
        )
        if self.args.verbose:
            formats.append(make_output_format("stdout", self.save_path))
        if self.args.tensorboard_log:
            tb_path = os.path.join(self.args.tensorboard_log, self.env_id, f"{self.algo}_{os.path.basename(self.save_path)}")
            formats.append(make_output_format("tensorboard", tb_path))
        return Logger(self.save_path, formats)

    def curriculum(self) -> dict[str, tuple[float, float, float]]:
        """The ``curriculum`` setting as ``{field: (start, end, fraction)}``, each field and value checked
        against the env's config now (the callback sets them at every rollout, long after the settings)."""
        raw = self.zoo["curriculum"]
        if not isinstance(raw, dict):
            raise ValueError(f"curriculum must be a mapping such as {{add_rate: [0.1, 0.3, 0.5]}}, got {raw!r}")
        spec, schedule = get_spec(self.env_id), {}
        for name, values in raw.items():
            try:
                if not isinstance(values, list):
                    raise TypeError
                start, end, fraction = (float(v) for v in values)
            except (TypeError, ValueError):
                raise ValueError(f"curriculum {name}: expected [start, end, fraction] numbers, got {values!r}") from None
            for value in (start, end):
                try:
                    build_config(spec.config, spec.defaults, {**self.env_kwargs, name: value})
                except ValueError as error:
                    raise ValueError(f"curriculum {name} (moves through fractional values): {error}") from None
            schedule[name] = (start, end, fraction)
        return schedule

    def callbacks(self, evaluation: bool = True) -> list[BaseCallback]:
        """Curriculum, and unless ``evaluation`` is off (tuning trials), checkpoints and evaluation."""
        callbacks: list[BaseCallback] = []
        if self.zoo.get("curriculum"):
            callbacks.append(CurriculumCallback(self.curriculum()))
        if not evaluation or not self.is_main:  # rank 0 alone checkpoints and evaluates
            return callbacks
        if self.args.eval_freq > 0:
            eval_env = self.create_envs(self.n_eval_envs, eval_env=True)
            trained = self.observation_shape
            if trained is not None and eval_env.observation_space.shape != trained:
                eval_env.close()
                raise ValueError(
                    f"--eval-env-kwargs {self.args.eval_env_kwargs} give observations {eval_env.observation_space.shape}, "
                    f"the model reads {trained}: evaluate with settings that keep the observation (vision, obs_encoding)"
                )
            callbacks.append(
                TeamEvalCallback(
                    eval_env,
                    eval_freq=self.args.eval_freq,
                    n_eval_episodes=self.args.eval_episodes,
                    log_path=self.save_path,
                    best_model_save_path=self.save_path,
                    deterministic=self.args.deterministic_eval,
                    verbose=self.args.verbose,
                    history=run_folder.load_evaluations(self.save_path, self.resumed_from)
                    if self.resumed_from is not None
                    else None,
                )
            )
        # after the evaluation: where both fall on one step, a checkpoint is only written once that step's
        # evaluation is, so a run killed in between resumes from the checkpoint before and evaluates again
        if self.args.save_freq > 0 or self.run_dir:
            self.checkpoint_callback = RunCheckpointCallback(self.args.save_freq, self.save_path, self.n_timesteps)
            callbacks.append(self.checkpoint_callback)
        return callbacks

    def save_config(self) -> None:
        if not self.is_main:
            return
        os.makedirs(self.params_path, exist_ok=True)
        with run_folder.atomic_open(os.path.join(self.params_path, "config.yml"), "w") as file:
            yaml.safe_dump(self.saved_config, file)
        with run_folder.atomic_open(os.path.join(self.params_path, "args.yml"), "w") as file:
            yaml.safe_dump(vars(self.args), file)
        with open(os.path.join(self.params_path, "command.txt"), "a" if self.resumed_from is not None else "w") as file:
            file.write(" ".join(["python -m bepal_zoo.train", *map(shlex.quote, self.argv)]) + "\n")
        if self.run_dir:
            run_folder.save_code_fingerprint(self.save_path, learning_code.code_fingerprint())

    def learn(self, model: BEPAL, callbacks: list[BaseCallback] | None = None) -> None:
        """Train to ``n_timesteps`` (a resumed run: the steps still missing), then save the final model.

        Interrupted (Ctrl-C, or SIGTERM: :func:`bepal_zoo.train.main` turns it into :class:`Interrupted`), a run
        that checkpoints (``--run-folder``, ``--save-freq``) saves a checkpoint and stays unfinished; another
        saves its model under the final name, as rl-baselines3-zoo does. Either says so in one line and ends
        with the signal's exit status. A run that fails saves nothing final.
        """
        resumed = self.resumed_from is not None
        callbacks = self.callbacks() if callbacks is None else callbacks
        try:
            model.learn(
                self.n_timesteps - (self.resumed_from or 0),
                callback=callbacks,
                log_interval=max(getattr(self.args, "log_interval", -1), 1),
                progress_bar=self.args.progress and self.is_main,
                reset_num_timesteps=not (self.args.trained_agent or resumed),
            )
        except KeyboardInterrupt as interrupt:
            status = interrupt.exit_status if isinstance(interrupt, Interrupted) else 130
            if self.is_main:
                where = f"at {model.num_timesteps:,} of {self.n_timesteps:,} env-steps"
                if self.checkpoint_callback is not None:
                    path = self.checkpoint_callback.save_checkpoint()  # status.json: unfinished
                    then = "the same command continues the run" if self.run_dir else f"continue it with -i {path}"
                    print(f"Interrupted {where}: checkpoint {path}; {then}", file=sys.stderr)
                else:
                    path = run_folder.atomic_save_model(model, os.path.join(self.save_path, self.env_id))
                    # marked, so the benchmark page and campaigns do not take it for a finished run
                    run_folder.write_status(
                        self.save_path, timesteps=int(model.num_timesteps), n_timesteps=self.n_timesteps, finished=False
                    )
                    print(f"Interrupted {where}: the unfinished model is saved to {path}", file=sys.stderr)
            raise SystemExit(status) from None
        if self.is_main:
            run_folder.atomic_save_model(model, os.path.join(self.save_path, self.env_id))
            if self.checkpoint_callback is not None:
                if self.run_dir:  # where a longer n_timesteps would continue from
                    self.checkpoint_callback.save_checkpoint()
                self.checkpoint_callback.write_status(finished=True)
            print(f"Saving to {self.save_path}", file=sys.stderr if not self.args.verbose else sys.stdout)


class Interrupted(KeyboardInterrupt):
    """A stop asked by a signal (SIGTERM from a scheduler, docker or systemd), handled as Ctrl-C is."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.exit_status = 128 + signum
