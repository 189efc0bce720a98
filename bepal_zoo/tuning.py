"""Hyperparameter tuning with Optuna, as ``python -m bepal_zoo.train ... -optimize`` (rl-baselines3-zoo style).

Each trial trains a fresh model with sampled settings (``bepal_zoo/hyperparams_opt.py``) for ``-n`` env
steps (with ``-i MODEL`` and ``--search-space belief``: ``-n`` more env-steps of that model, its weights, optimizer
state and step count, with the trial's belief weights; e.g. every trial from the end of a teacher warm-up,
which then stays off) and is scored by the env's metric (``steps_to_capture`` minimised on Predator-Prey, ``success`` and
``deliveries_per_agent`` maximised), evaluated ``--n-evaluations`` times; the pruner stops poor trials at
those evaluations. A trial that diverges (NaN) or crashes is recorded as failed and the study goes on.

Storage: ``--storage sqlite:///study.db`` or ``postgresql://user@host/db`` (any SQLAlchemy URL) or a journal
file (``--storage study.log``, Optuna's JournalFileBackend; safe for processes sharing a file system).
Workers on several machines that share a storage and ``--study-name`` cooperate: each trial runs once.
Outputs in ``<log_folder>/<algo>/``: ``report_<env>_<study>.csv`` (every trial), ``<study>_history.png``
and ``<study>_importance.png``; the best trial is printed as a block for ``hyperparams/<algo>.yml``.

Under ``torchrun`` one trial uses all the workers: rank 0 talks to the study, sends each trial's sampled
values to the others, evaluates, and sends its prune decision at every evaluation point.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import re
import signal
import sys
import threading
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import optuna
import yaml
from optuna.pruners import BasePruner, MedianPruner, NopPruner, SuccessiveHalvingPruner
from optuna.samplers import BaseSampler, CmaEsSampler, RandomSampler, TPESampler

from bepal_envs import get_spec
from bepal_envs.core import choice_error
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common import distributed
from bepal_zoo.common.callbacks import TeamEvalCallback
from bepal_zoo.hyperparams_opt import check_search_space, convert_params, sample_params
from bepal_zoo.common.extras import pyplot
from bepal_zoo.cli import command_name
from bepal_zoo.study_storage import check_storage_url, fail_orphaned_trials, make_storage, worker_name

SAMPLERS = ("tpe", "random", "cmaes")
#: the trials that count against --max-total-trials (a failed one, its worker killed or stopped, does not)
FINISHED = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
PRUNERS = ("median", "halving", "none")


def make_sampler(name: str, n_startup_trials: int, seed: int | None) -> BaseSampler:
    if name == "tpe":
        return TPESampler(n_startup_trials=n_startup_trials, seed=seed, multivariate=True)
    if name == "random":
        return RandomSampler(seed=seed)
    if name == "cmaes":
        return CmaEsSampler(n_startup_trials=n_startup_trials, seed=seed)
    raise choice_error("sampler", name, SAMPLERS)


class TrialSeededSampler(BaseSampler):
    """Draws trial ``n`` with its own sampler, seeded from ``(seed, n)`` (numpy's ``SeedSequence``).

    Trial numbers are unique within a study, so workers sharing a study and a restarted worker never repeat
    another trial's draws (one shared seed made them draw the same values), and each trial's draws follow
    from its seed and number alone. Workers started with different seeds do not collide either (``seed + n``
    did: trial 1 of seed 2 drew what trial 2 of seed 1 drew).
    """

    def __init__(self, factory: Callable[[int | None], BaseSampler], seed: int | None) -> None:
        self.factory, self.seed = factory, seed
        self._samplers: dict[int, BaseSampler] = {}

    def _sampler(self, trial: optuna.trial.FrozenTrial) -> BaseSampler:
        if trial.number not in self._samplers:
            seed = None if self.seed is None else int(np.random.SeedSequence([self.seed, trial.number]).generate_state(1)[0])
            self._samplers[trial.number] = self.factory(seed)
        return self._samplers[trial.number]

    def infer_relative_search_space(self, study: optuna.Study, trial: optuna.trial.FrozenTrial) -> dict[str, Any]:
        return self._sampler(trial).infer_relative_search_space(study, trial)

    def sample_relative(
        self, study: optuna.Study, trial: optuna.trial.FrozenTrial, search_space: dict[str, Any]
    ) -> dict[str, Any]:
        return self._sampler(trial).sample_relative(study, trial, search_space)

    def sample_independent(
        self, study: optuna.Study, trial: optuna.trial.FrozenTrial, param_name: str, param_distribution: Any
    ) -> Any:
        return self._sampler(trial).sample_independent(study, trial, param_name, param_distribution)

    def before_trial(self, study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        self._sampler(trial).before_trial(study, trial)

    def after_trial(self, study: optuna.Study, trial: optuna.trial.FrozenTrial, state: Any, values: Any) -> None:
        self._sampler(trial).after_trial(study, trial, state, values)
        self._samplers.pop(trial.number, None)

    def reseed_rng(self) -> None:
        """Nothing to do: Optuna reseeds samplers so that parallel threads differ, which trial seeds already ensure."""


def make_pruner(name: str, n_startup_trials: int, n_evaluations: int) -> BasePruner:
    if name == "median":
        # evaluations are reported as steps 1, 2, ...: the first third of them is never pruned (Optuna
        # prunes from step n_warmup_steps on), as early scores are all near the untrained level
        return MedianPruner(n_startup_trials=n_startup_trials, n_warmup_steps=max(n_evaluations // 3, 1) + 1)
    if name == "halving":
        return SuccessiveHalvingPruner(min_resource=1, reduction_factor=4, min_early_stopping_rate=0)
    if name == "none":
        return NopPruner()
    raise choice_error("pruner", name, PRUNERS)


class TrialEvalCallback(TeamEvalCallback):
    """Evaluates like :class:`TeamEvalCallback`, reports the score to the trial and stops pruned trials.

    With ``trial=None`` (a worker other than rank 0) it evaluates nothing: at the same evaluation points it
    receives rank 0's decision, so all workers stop a pruned or diverged trial at the same update.
    """

    def __init__(self, eval_env: Any, trial: optuna.Trial | None, score: tuple[str, bool], **kwargs: Any) -> None:
        super().__init__(eval_env, **kwargs)
        self.trial, (self.metric, self.higher_is_better) = trial, score
        self.n_reports, self.is_pruned, self.last_score = 0, False, math.nan

    def evaluate(self) -> dict[str, np.ndarray]:
        self.n_reports += 1
        if self.trial is None:
            self.is_pruned = distributed.broadcast_object() != "continue"
            return {}
        results = super().evaluate()
        self.last_score = float(results[self.metric].mean())
        diverged = not math.isfinite(self.last_score)
        if not diverged:
            self.trial.report(self.last_score, self.n_reports)
            self.is_pruned = self.trial.should_prune()
        distributed.broadcast_object("failed" if diverged else "pruned" if self.is_pruned else "continue")
        if diverged:
            raise FloatingPointError(f"{self.metric} is {self.last_score}: the trial diverged")
        return results

    def _on_step(self) -> bool:
        super()._on_step()
        return not self.is_pruned


class Tuner:
    """Runs the trials of one study for an :class:`~bepal_zoo.exp_manager.ExperimentManager`'s algo and env."""

    def __init__(self, manager: Any) -> None:
        self.manager, self.args = manager, manager.args
        self.score: tuple[str, bool] = get_spec(manager.env_id).game.score
        self.study_name = self.args.study_name or f"{manager.algo}_{manager.env_id}"
        # the report and plots are files named after the study: a bad name would fail after the trials ran
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.=-]*", self.study_name):
            raise ValueError(
                f"--study-name {self.study_name!r}: use letters, digits and _ . = - (it names the report's files)"
            )
        check_storage_url(self.args.storage)
        self.interrupted: KeyboardInterrupt | None = None
        self.in_trial = False  # a trial's own code runs: an interrupt stops it there, else after Optuna's bookkeeping
        # before any trial: a space the preset cannot take, or a bad curriculum, would fail every trial
        check_search_space(manager.algo, getattr(self.args, "search_space", "all"))
        if self.args.trained_agent:  # every trial continues this model: only settings it can take may be tuned
            if getattr(self.args, "search_space", "all") != "belief":
                raise ValueError(
                    f"--trained-agent {self.args.trained_agent} with -optimize: trials continue that model, so only "
                    "the belief weights can be tuned: add --search-space belief"
                )
            env = manager.create_envs(1)  # a missing file, or a model of another preset or env, would fail every trial
            try:
                manager.check_trained_agent(self.args.trained_agent, env)
            finally:
                env.close()
        if manager.zoo.get("curriculum"):
            manager.curriculum()

    def create_study(self) -> optuna.Study:
        args, seed = self.args, self.manager.seed
        study = optuna.create_study(
            study_name=self.study_name,
            storage=make_storage(args.storage),
            sampler=TrialSeededSampler(lambda trial_seed: make_sampler(args.sampler, args.n_startup_trials, trial_seed), seed),
            pruner=make_pruner(args.pruner, args.n_startup_trials, args.n_evaluations),
            direction="maximize" if self.score[1] else "minimize",
            load_if_exists=True,
        )
        orphans = fail_orphaned_trials(study)
        if orphans:
            print(f"Study {self.study_name}: trials {orphans} lost their worker (killed); marked failed")
        return study

    def objective(self, trial: optuna.Trial) -> float:
        manager = self.manager
        if self.interrupted is not None:  # asked for just before the stop: this trial fails at once
            trial.set_user_attr("interrupted", True)
            trial.study.stop()
            return float("nan")
        try:  # an interrupt may come while the trial is drawn, too
            self.in_trial = True
            trial.set_user_attr("worker", worker_name())
            raw = sample_params(trial, manager.algo, manager.env_id, getattr(self.args, "search_space", "all"))
            # the YAML form (optimizer names, not classes), ready for hyperparams/<algo>.yml
            trial.set_user_attr("hyperparams", yaml.safe_dump(convert_params(raw, manager.hyperparams.get("policy_kwargs"))))
            distributed.broadcast_object(raw)  # the other workers train the same trial
            return self.run_trial(raw, trial)
        except KeyboardInterrupt as interrupt:  # Ctrl-C or SIGTERM: this trial fails, the study stops after it
            self.interrupted = interrupt
            trial.set_user_attr("interrupted", True)
            trial.study.stop()
            return float("nan")  # what Optuna marks failed in one line (an exception it logs with its traceback)
        finally:
            self.in_trial = False

    def run_trial(self, raw: dict[str, Any], trial: optuna.Trial | None) -> float:
        """Train with the sampled values ``raw``; ``trial`` None on workers other than rank 0."""
        manager = self.manager
        kwargs = {**manager.model_kwargs, **convert_params(raw, manager.model_kwargs.get("policy_kwargs"))}
        kwargs = manager.worker_kwargs(kwargs)
        env = manager.create_envs(manager.worker_n_envs, model_kwargs=kwargs)  # with the targets the trial's loss needs
        start = self.args.trained_agent
        if start:  # the trial's belief weights replace the model's; the network, optimizer and step count go on
            model = BEPAL.load(start, env=env, **{k: v for k, v in kwargs.items() if k != "policy_kwargs"})
            if manager.worker_seed is not None:
                model.set_random_seed(manager.worker_seed)
        else:
            model = BEPAL(manager.zoo["policy"], env, seed=manager.worker_seed, **kwargs)
        callback = TrialEvalCallback(
            manager.create_envs(manager.n_eval_envs, eval_env=True, model_kwargs=kwargs) if trial is not None else None,
            trial,
            self.score,
            eval_freq=max(manager.n_timesteps // max(self.args.n_evaluations, 1), 1),
            n_eval_episodes=self.args.eval_episodes,
            verbose=0,
        )
        try:
            model.learn(
                manager.n_timesteps,
                callback=[*manager.callbacks(evaluation=False), callback],
                reset_num_timesteps=not start,  # a teacher warm-up behind the model stays behind it
            )
        finally:
            model.get_env().close()  # type: ignore[union-attr]
            if callback.eval_env is not None:
                callback.eval_env.close()
        if callback.is_pruned and trial is not None:
            raise optuna.TrialPruned()
        if callback.n_reports == 0:  # training ended before the first evaluation point
            callback.evaluate()
        return callback.last_score

    def optimize(self, study: optuna.Study | None = None) -> optuna.Study | None:
        """Run the trials (rank 0) or follow rank 0's trials (the other workers, which return None).

        :param study: the study to run (default: :meth:`create_study`'s)
        """
        if distributed.world_size() > 1:
            if self.args.n_jobs != 1:
                raise ValueError(f"--n-jobs {self.args.n_jobs}: under torchrun a trial uses every worker; use 1")
            if not distributed.is_main_process():
                while (raw := distributed.broadcast_object()) is not None:
                    self.run_trial(raw, trial=None)
                return None
        study = self.create_study() if study is None else study
        n_trials = self.args.n_trials
        if getattr(self.args, "max_total_trials", None) is not None:
            n_trials = max(self.args.max_total_trials - len(study.get_trials(states=FINISHED)), 0)
            print(f"Study {self.study_name}: {self.args.max_total_trials - n_trials} finished trials, {n_trials} to run")
        handlers = self._interrupts_between_trials(study) if self.args.n_jobs == 1 else {}
        try:
            study.optimize(
                self.objective,
                n_trials=n_trials,
                n_jobs=self.args.n_jobs,
                catch=(FloatingPointError, ValueError, RuntimeError),
                gc_after_trial=True,
            )
        except KeyboardInterrupt as interrupt:  # in the main thread of --n-jobs > 1
            self.interrupted = interrupt
        finally:
            for signum, handler in handlers.items():
                signal.signal(signum, handler)
            distributed.broadcast_object(None)  # the other workers stop following
        self.report(study)
        if self.interrupted is not None:
            done = len(study.get_trials(states=FINISHED))
            where = f"{self.args.storage} keeps them" if self.args.storage else "it was in memory: give --storage to keep one"
            print(
                f"Interrupted: study {self.study_name} stopped with {done} finished trials (the running one marked "
                f"failed); {where}, and the same command continues it",
                file=sys.stderr,
            )
            raise SystemExit(getattr(self.interrupted, "exit_status", 130)) from None
        return study

    def _interrupts_between_trials(self, study: optuna.Study) -> dict[int, Any]:
        """Make Ctrl-C / SIGTERM stop a trial's own code (it fails, saying so) but never Optuna's bookkeeping of
        a trial (a trial it had created would stay "running" in the storage): there they stop the study once
        Optuna is done. Returns the handlers to put back."""
        if threading.current_thread() is not threading.main_thread():
            return {}
        previous: dict[int, Any] = {}

        def interrupt(signum: int, frame: Any) -> None:
            first = self.interrupted is None
            self.interrupted = self.interrupted or _interrupt(signum)
            if self.in_trial and first:  # (a second signal must not cut the failed trial's record)
                raise self.interrupted
            with contextlib.suppress(RuntimeError):  # (outside optimize's loop: nothing to stop)
                study.stop()

        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, interrupt)
        return previous

    # ------------------------------------------------------------------------------------------ reports
    def report(self, study: optuna.Study) -> None:
        folder = os.path.join(self.args.log_folder, self.manager.algo)
        os.makedirs(folder, exist_ok=True)
        path = os.path.join(folder, f"report_{self.manager.env_id}_{self.study_name}.csv")
        write_report(study, path)
        print(f"Trials: {len(study.trials)} ({path})")
        completed = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
        if not completed:
            failed = sum(t.state == optuna.trial.TrialState.FAIL for t in study.trials)
            print(
                f"{command_name()}: error: no trial of study {self.study_name} completed ({failed} failed, "
                f"{len(study.trials) - failed} pruned or running; the errors are in the log above, the trials in {path})",
                file=sys.stderr,
            )
            raise SystemExit(1)  # a study that found nothing is no success
        best = study.best_trial
        print(f"Best trial: #{best.number}, {self.score[0]} = {best.value:.4g}")
        print(best_trial_yaml(self.manager.env_id, best))
        save_plots(study, os.path.join(folder, self.study_name))


def _interrupt(signum: int) -> KeyboardInterrupt:
    """What the command's own handler raises for ``signum`` (its exit status: 130 for Ctrl-C, 143 for SIGTERM)."""
    from bepal_zoo.exp_manager import Interrupted

    return Interrupted(signum)


def write_report(study: optuna.Study, path: str) -> None:
    """Every trial: number, state, value, raw parameters, duration, and the score of each of its evaluations
    (``eval_<k>``: the k-th, what the pruner judged; blank after a pruned trial's last) (no pandas needed)."""
    names = sorted({name for trial in study.trials for name in trial.params})
    steps = sorted({step for trial in study.trials for step in trial.intermediate_values})
    with open(path, "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["number", "state", "value", *names, "duration_s", *(f"eval_{step}" for step in steps)])
        for trial in study.trials:
            duration = trial.duration.total_seconds() if trial.duration else ""
            scores = [trial.intermediate_values.get(step, "") for step in steps]
            writer.writerow(
                [trial.number, trial.state.name, trial.value, *(trial.params.get(n, "") for n in names), duration, *scores]
            )


def best_trial_yaml(env_id: str, trial: optuna.trial.FrozenTrial) -> str:
    """The trial's converted settings as a block to paste into ``hyperparams/<algo>.yml``."""
    settings = yaml.safe_load(trial.user_attrs.get("hyperparams", "{}")) or convert_params(trial.params)
    return yaml.safe_dump({env_id: settings}, sort_keys=True)


def save_plots(study: optuna.Study, prefix: str) -> list[str]:
    """Optimisation history and parameter importances as PNG files (matplotlib backend of Optuna)."""
    plt = pyplot()
    from optuna.visualization import matplotlib as optuna_plots

    written = []
    with warnings.catch_warnings():  # Optuna marks its matplotlib plots experimental
        warnings.simplefilter("ignore")
        plots: dict[str, Callable[[optuna.Study], Any]] = {"history": optuna_plots.plot_optimization_history}
        if len({tuple(sorted(t.params.items())) for t in study.trials if t.value is not None}) > 1:
            plots["importance"] = optuna_plots.plot_param_importances
        for name, plot in plots.items():
            try:
                axes = plot(study)
            except (ValueError, RuntimeError) as error:  # e.g. importances of a single distinct trial
                print(f"No {name} plot: {error}")
                continue
            path = f"{prefix}_{name}.png"
            figure: Any = axes.figure
            figure.savefig(path, dpi=110, bbox_inches="tight")
            plt.close(figure)
            written.append(path)
    return written
