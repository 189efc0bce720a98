"""Train a zoo agent, rl-baselines3-zoo style.

python -m bepal_zoo.train --algo bepal --env pp-moving
python -m bepal_zoo.train --algo tarmac --env tj-easy -n 500000 --seed 1 --eval-freq 50000 --progress
python -m bepal_zoo.train --algo bepal --env pp --hyperparams n_envs:32 aux_coef:2.0
python -m bepal_zoo.train --algo bepal --env pp --trained-agent logs/bepal/pp_1/pp.zip   # continue
python -m bepal_zoo.train --algo bepal --env pp -optimize --n-trials 50 -n 500000 --storage sqlite:///pp.db
python -m bepal_zoo.train --algo bepal --env pp --storage sqlite:///pp.db --study-name bepal_pp --trial-id 7
torchrun --nproc-per-node 2 -m bepal_zoo.train --algo bepal --env pp-obstacles   # 2 data-parallel workers
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
from collections.abc import Iterator

from bepal_envs import list_envs
from bepal_zoo.common import distributed, run_folder
from bepal_zoo.exp_manager import ExperimentManager, Interrupted
from bepal_zoo.hyperparams_opt import SEARCH_SPACES
from bepal_zoo.tuning import PRUNERS, SAMPLERS, Tuner
from bepal_zoo.cli_args import (
    add_env_packages_argument,
    env_id_type,
    exit_with_error,
    parse_command_line,
    parse_key_values,
    positive_int,
    torch_device,
)
from bepal_zoo.presets import ALGOS, PROTOCOLS
from bepal_zoo.cli import command_name


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--algo", required=True, choices=list(ALGOS), help="algorithm preset")
    parser.add_argument("--env", required=True, type=env_id_type, metavar="ENV", help=f"one of {', '.join(list_envs())}")
    parser.add_argument("-n", "--n-timesteps", type=positive_int, default=None, help="override the YAML n_timesteps")
    parser.add_argument("-f", "--log-folder", default="logs", help="root of the run folders")
    parser.add_argument("--seed", type=int, default=None, help="random seed (same seed -> same run)")
    parser.add_argument("--eval-freq", type=int, default=25_000, help="evaluate every n env-steps (<= 0: never)")
    parser.add_argument("--eval-episodes", type=positive_int, default=64, help="episodes per evaluation")
    parser.add_argument(
        "--n-eval-envs",
        type=positive_int,
        default=None,
        help="games of the evaluation env (default: YAML n_eval_envs, else <= 64)",
    )
    parser.add_argument("--deterministic-eval", action="store_true", help="greedy actions at evaluation")
    parser.add_argument("--save-freq", type=int, default=-1, help="checkpoint every n env-steps (<= 0: never)")
    parser.add_argument("-tb", "--tensorboard-log", default="", help="TensorBoard log folder")
    parser.add_argument("-i", "--trained-agent", default="", help="model .zip to continue training")
    parser.add_argument(
        "--run-folder",
        default=None,
        help="write the run into this folder; called again, continue it from its latest checkpoint (one curve)",
    )
    parser.add_argument("--hyperparams", "-params", nargs="+", default=[], metavar="KEY:VALUE", help="override YAML values")
    parser.add_argument(
        "--env-kwargs", nargs="+", default=[], metavar="KEY:VALUE", help="env settings, merged over the YAML's env_kwargs"
    )
    parser.add_argument(
        "--eval-env-kwargs", nargs="+", default=[], metavar="KEY:VALUE", help="settings of the evaluation env only"
    )
    parser.add_argument("-conf", "--conf-file", default=None, help="YAML file instead of hyperparams/<algo>.yml")
    parser.add_argument(
        "--protocol",
        default="zoo",
        choices=list(PROTOCOLS),
        help="zoo: hyperparams/<algo>.yml; paper: the authors' training, hyperparams/paper/<algo>.yml",
    )
    parser.add_argument("--n-envs", type=int, default=0, help="games per batch (override)")
    parser.add_argument("--num-threads", type=int, default=0, help="torch and BLAS threads (0: YAML value or their defaults)")
    parser.add_argument("-P", "--progress", action="store_true", help="show a progress bar")
    parser.add_argument(
        "--device", type=torch_device, default=None, help="torch device: cpu, cuda, cuda:1, auto (default: YAML's, else cpu)"
    )
    parser.add_argument("--log-interval", type=int, default=-1, help="log every n rollouts (<= 0: every rollout, the default)")
    add_env_packages_argument(parser)
    parser.add_argument("--verbose", type=int, default=1, choices=[0, 1, 2])
    tuning = parser.add_argument_group("hyperparameter tuning (Optuna)")
    tuning.add_argument("-optimize", "--optimize-hyperparameters", action="store_true", help="run an Optuna study")
    tuning.add_argument("--n-trials", type=positive_int, default=50, help="trials this process runs")
    tuning.add_argument(
        "--max-total-trials",
        type=int,
        default=None,
        help="finished (complete or pruned) trials the study should hold; a restart runs only the missing ones",
    )
    tuning.add_argument("--n-jobs", type=positive_int, default=1, help="trials run in parallel threads")
    tuning.add_argument("--sampler", default="tpe", choices=list(SAMPLERS))
    tuning.add_argument("--pruner", default="median", choices=list(PRUNERS))
    tuning.add_argument(
        "--search-space", default="all", choices=list(SEARCH_SPACES), help="tune every setting, or the belief weights alone"
    )
    tuning.add_argument("--n-startup-trials", type=int, default=5, help="random trials before the sampler models")
    tuning.add_argument("--n-evaluations", type=positive_int, default=10, help="evaluations (pruning points) per trial")
    tuning.add_argument("--storage", default=None, help="sqlite:///f.db, postgresql://..., or a journal file path")
    tuning.add_argument("--study-name", default=None, help="study name (default <algo>_<env>)")
    tuning.add_argument("--trial-id", type=int, default=None, help="train with the settings of this stored trial")
    return parser


class SettingsError(ValueError):
    """A bad option, setting or file found before training starts: the command prints it as one ``error:`` line."""


@contextlib.contextmanager
def settings_errors() -> Iterator[None]:
    """Re-raise the errors of reading options, settings and files as :class:`SettingsError`."""
    try:
        yield
    except (ValueError, FileNotFoundError, KeyError) as error:
        message = str(error.args[0]) if isinstance(error, KeyError) and error.args else str(error)  # no repr quotes
        raise SettingsError(message) from error


def train(argv: list[str] | None = None) -> str:
    """Run ``python -m bepal_zoo.train`` with ``argv``; returns the run folder ("" on workers but rank 0).

    Bad options, settings and files raise :class:`SettingsError` (a ``ValueError``) before training starts;
    an error while training is raised as it is.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_command_line(build_parser, argv)
    joined = distributed.init_distributed()  # under torchrun: one of several data-parallel workers
    try:
        with settings_errors():
            args.hyperparams = parse_key_values(args.hyperparams)
            args.env_kwargs = parse_key_values(args.env_kwargs, "--env-kwargs")
            args.eval_env_kwargs = parse_key_values(args.eval_env_kwargs, "--eval-env-kwargs")
            manager = ExperimentManager(args, argv)
            if args.run_folder and args.trained_agent:
                raise ValueError("--run-folder continues its own checkpoints; it cannot be combined with --trained-agent")
        if args.optimize_hyperparameters:
            run_folder.check_writable(os.path.join(args.log_folder, args.algo))  # the report, before the trials
            manager.setup_threads()
            with settings_errors():
                tuner = Tuner(manager)
                study = tuner.create_study() if distributed.is_main_process() else None
            tuner.optimize(study)
            return os.path.join(args.log_folder, args.algo)
        if manager.is_finished():
            print(f"Run {args.run_folder} is finished ({manager.n_timesteps} env-steps); nothing to train")
            return manager.save_path
        # (a campaign's status probe may hold the lock for a moment: wait that long)
        with run_folder.run_lock(args.run_folder, wait_s=2.0) if args.run_folder else contextlib.nullcontext():
            try:
                with settings_errors():
                    model = manager.setup_experiment()
                    callbacks = manager.callbacks()
            except SettingsError:
                manager.release_unused_folder()  # a numbered folder reserved for a run that never started
                raise
            manager.save_config()
            manager.learn(model, callbacks)
        return manager.save_path if manager.is_main else ""
    finally:
        if joined:
            distributed.shutdown_distributed()


def main() -> None:
    """The command: a settings error is one ``error:`` line and exit status 2, as argparse's own errors."""

    def interrupt(signum: int, _frame: object) -> None:  # SIGTERM or Ctrl-C: checkpoint and stop
        for other in (signal.SIGTERM, signal.SIGINT):  # a second signal must not cut the checkpoint being written
            signal.signal(other, signal.SIG_IGN)
        raise Interrupted(signum)

    # SIGINT too: a process started in the background (``cmd &``) inherits it ignored, and campaigns stop
    # their runs with it
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, interrupt)
    try:
        train()
    except SettingsError as error:
        exit_with_error(error)
    except run_folder.RunLocked as error:  # another process trains this run folder: nothing to do here
        print(f"{command_name()}: {error}", file=sys.stderr)
        sys.exit(run_folder.LOCKED_EXIT)
    except OSError as error:  # a read-only or full folder
        if (line := run_folder.unwritable(error)) is None:
            raise
        exit_with_error(line)


if __name__ == "__main__":
    main()
