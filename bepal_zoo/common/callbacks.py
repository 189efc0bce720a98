"""Callbacks: periodic team evaluation with best-model saving, and env-parameter curricula."""

from __future__ import annotations

import os
import socket
import time
from typing import Any, cast

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.evaluation import evaluate_team_policy
from bepal_zoo.common.run_folder import atomic_save_model, atomic_savez, signals_deferred, snapshot_best, write_status

# status.json is rewritten (with an fsync) at most this often between checkpoints: a paper-protocol run ends a
# rollout every ~0.1 s, and writing at each took ~2 % of its training time
STATUS_EVERY_S = 5.0


def next_multiple(steps: int, every: int) -> int:
    """The first multiple of ``every`` above ``steps``: a run evaluates and checkpoints at the same env-step
    counts whether or not it was resumed in between."""
    return (steps // every + 1) * every


class TeamEvalCallback(BaseCallback):
    """Evaluate every ``eval_freq`` env-steps; log ``eval/*``, append to ``evaluations.npz``, keep the best model.

    :param eval_env: a TeamVecEnv separate from the training env
    :param eval_freq: evaluate every this many environment steps (all games counted)
    :param n_eval_episodes: episodes per evaluation
    :param log_path: folder of ``evaluations.npz`` (None: not written)
    :param best_model_save_path: folder of ``best_model.zip`` (highest mean team return; None: not saved)
    :param deterministic: greedy actions (the paper reports stochastic play)
    :param history: earlier evaluations of this run (a resumed run: ``run_folder.load_evaluations``), which
        ``evaluations.npz`` continues
    :param callback_on_new_best: run when the mean team return beats the best so far, as in SB3's
        ``EvalCallback`` (e.g. ``StopTrainingOnRewardThreshold``, which reads this callback's ``best_mean_reward``)
    :param callback_after_eval: run after every evaluation (e.g. ``StopTrainingOnNoModelImprovement``)
    """

    def __init__(
        self,
        eval_env: Any,
        eval_freq: int = 10_000,
        n_eval_episodes: int = 64,
        log_path: str | None = None,
        best_model_save_path: str | None = None,
        deterministic: bool = False,
        verbose: int = 1,
        history: dict[str, list] | None = None,
        callback_on_new_best: BaseCallback | None = None,
        callback_after_eval: BaseCallback | None = None,
    ) -> None:
        super().__init__(verbose)
        self.callback_on_new_best, self.callback_after_eval = callback_on_new_best, callback_after_eval
        self.continue_training = True
        self.eval_env, self.eval_freq, self.n_eval_episodes = eval_env, eval_freq, n_eval_episodes
        self.log_path, self.best_model_save_path, self.deterministic = log_path, best_model_save_path, deterministic
        self.history: dict[str, list] = history if history and history["timesteps"] else {"timesteps": []}
        returns = [float(np.mean(r)) for r in self.history.get("r", [])]
        self.best_mean_reward = max(returns, default=-np.inf)
        self.last_mean_reward = returns[-1] if returns else -np.inf
        self._next_eval = eval_freq

    def _init_callback(self) -> None:
        for callback in (self.callback_on_new_best, self.callback_after_eval):
            if callback is not None:
                callback.init_callback(self.model)
                callback.parent = self  # type: ignore[assignment]

    def _on_training_start(self) -> None:
        if self.eval_freq > 0:
            self._next_eval = next_multiple(self.num_timesteps, self.eval_freq)

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.num_timesteps >= self._next_eval:
            self._next_eval = next_multiple(self.num_timesteps, self.eval_freq)
            self.evaluate()
        return self.continue_training

    def _on_training_end(self) -> None:
        # a run shorter than its evaluation interval is evaluated once at its end rather than never (decided from
        # the step count alone, so that every data-parallel worker takes the same decision)
        if 0 < self.num_timesteps < self.eval_freq and not self.history["timesteps"] and self.continue_training:
            self.evaluate()

    def evaluate(self) -> dict[str, np.ndarray]:
        policy = cast(CommActorCriticPolicy, self.model.policy)
        results = evaluate_team_policy(policy, self.eval_env, self.n_eval_episodes, self.deterministic)
        self.history["timesteps"].append(self.num_timesteps)
        for key, values in results.items():
            self.history.setdefault(key, []).append(values)
        mean_reward = float(results["r"].mean())
        self.last_mean_reward = mean_reward
        self.logger.record("eval/mean_reward", mean_reward)
        self.logger.record("eval/mean_ep_length", float(results["l"].mean()))
        for key, values in results.items():
            if key not in ("r", "l"):
                self.logger.record(f"eval/mean_{key}", float(values.mean()))
        if self.verbose >= 1:
            metrics = "  ".join(f"{k}={v.mean():.3f}" for k, v in results.items() if k not in ("r", "l"))
            print(f"Eval num_timesteps={self.num_timesteps}, team return={mean_reward:.2f}  {metrics}")
        with signals_deferred():  # an interrupt lands after both: the best model always has its recorded score
            self._record(mean_reward)
        if self.callback_after_eval is not None:
            self.continue_training = self.callback_after_eval.on_step() and self.continue_training
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        return results

    def _record(self, mean_reward: float) -> None:
        """Write ``evaluations.npz`` and, for a new best, ``best_model.zip``."""
        if self.log_path is not None:
            os.makedirs(self.log_path, exist_ok=True)
            arrays = {
                "timesteps": np.asarray(self.history["timesteps"]),
                "results": np.asarray(self.history["r"]),
                "ep_lengths": np.asarray(self.history["l"]),
            }
            arrays.update({k: np.asarray(v) for k, v in self.history.items() if k not in ("timesteps", "r", "l")})
            atomic_savez(os.path.join(self.log_path, "evaluations.npz"), **arrays)
        if mean_reward > self.best_mean_reward:
            self.best_mean_reward = mean_reward
            if self.best_model_save_path is not None:
                atomic_save_model(self.model, os.path.join(self.best_model_save_path, "best_model"))
            if self.callback_on_new_best is not None:
                self.continue_training = self.callback_on_new_best.on_step() and self.continue_training


class CurriculumCallback(BaseCallback):
    """Move env config fields linearly from ``start`` to ``end`` over the first ``fraction`` of training.

    :param schedule: ``{name: (start, end, fraction)}``, e.g. ``{"add_rate": (0.1, 0.3, 0.5)}`` as in IC3Net's
        Traffic Junction curriculum; the training env's game reads the field at every step
    """

    def __init__(self, schedule: dict[str, tuple[float, float, float]], verbose: int = 0) -> None:
        super().__init__(verbose)
        self.schedule = schedule

    def _on_rollout_start(self) -> None:
        done = 1.0 - self.model._current_progress_remaining
        for name, (start, end, fraction) in self.schedule.items():
            value = end if fraction <= 0 else start + (end - start) * min(done / fraction, 1.0)
            self.training_env.env_method("set_param", name, value)
            self.logger.record(f"curriculum/{name}", value)

    def _on_step(self) -> bool:
        return True


class RunCheckpointCallback(BaseCallback):
    """Save ``rl_model_<steps>_steps.zip`` every ``save_freq`` env-steps (all games counted), atomically, at
    the same multiples of ``save_freq`` whether or not the run was resumed in between; and keep
    ``status.json`` (steps, env-steps/s of this process, target) up to date: at the start, at every checkpoint,
    at the end of a rollout once ``STATUS_EVERY_S`` have passed since the last write, and when training ends.

    :param n_timesteps: the run's target, for the status (progress and ETA)
    """

    def __init__(self, save_freq: int, save_path: str, n_timesteps: int, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.save_freq, self.save_path, self.n_timesteps = save_freq, save_path, n_timesteps
        self._next_save = save_freq
        self._start_time, self._start_steps, self._status_time = 0.0, 0, 0.0

    def _on_training_start(self) -> None:
        if self.save_freq > 0:
            self._next_save = next_multiple(self.num_timesteps, self.save_freq)
        self._start_time, self._start_steps = time.time(), self.num_timesteps
        self.write_status()

    def _on_step(self) -> bool:
        if self.save_freq > 0 and self.num_timesteps >= self._next_save:
            self._next_save = next_multiple(self.num_timesteps, self.save_freq)
            self.save_checkpoint()
        return True

    def save_checkpoint(self) -> str:
        self.num_timesteps = self.model.num_timesteps  # an interrupt may come before this callback's step counted
        path = os.path.join(self.save_path, f"rl_model_{self.num_timesteps}_steps.zip")
        atomic_save_model(self.model, path)
        snapshot_best(self.save_path, path)  # a resume from here puts this best model back
        self.write_status()
        if self.verbose >= 1:
            print(f"Saving model checkpoint to {path}")
        return path

    def _on_rollout_end(self) -> None:
        if time.time() - self._status_time >= STATUS_EVERY_S:
            self.write_status()

    def write_status(self, finished: bool = False) -> None:
        self._status_time = time.time()
        elapsed = self._status_time - self._start_time
        fps = (self.num_timesteps - self._start_steps) / elapsed if elapsed > 0 else 0.0
        write_status(
            self.save_path,
            timesteps=int(self.num_timesteps),
            n_timesteps=self.n_timesteps,
            fps=round(fps, 1),
            updated=time.time(),
            pid=os.getpid(),
            host=socket.gethostname(),  # a campaign's runs may train on several machines
            finished=finished,
        )
