"""What every command shares on its command line: argparse types (env ids, devices, pairs), the flags that pick
and play a run's model, ``--env-packages``, and :func:`run_command`, the one way a command ends on bad input.

Torch-free (the device check imports it when it runs), so a command's ``--help`` and its errors come at once."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable
from typing import Any, NoReturn

import yaml

from bepal_envs import get_spec, list_envs
from bepal_zoo.cli import command_name
from bepal_zoo.common.extras import require_simulator
from bepal_zoo.runs import DEFAULT_FOLDER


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
            exit_with_error(f"--env-packages {module}: {error}")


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
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as error:
            problem = getattr(error, "problem", None) or str(error).splitlines()[0]
            raise ValueError(f"Bad {option} item {item!r}: its value is not YAML ({problem})") from None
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


def _int_at_least(least: int) -> Callable[[str], int]:
    def check(value: str) -> int:
        try:
            number = int(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{value!r} is not an integer") from None
        if number < least:
            raise argparse.ArgumentTypeError(f"{number} is not >= {least}")
        return number

    return check


#: argparse types: an integer >= 1, an integer >= 0
positive_int = _int_at_least(1)
non_negative_int = _int_at_least(0)


def positive_float(value: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None
    if not (number > 0 and number != float("inf")):
        raise argparse.ArgumentTypeError(f"{number} is not a finite number > 0")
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
    import torch as th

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


# ------------------------------------------------------------------------ flags that pick and play a model
def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags that pick a run's model and play it (shared by enjoy and the belief analyses)."""
    from bepal_zoo.presets import ALGOS  # these commands load a model (torch) anyway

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
    parser.add_argument("--num-threads", type=non_negative_int, default=1, help="torch and BLAS threads (0: their defaults)")


# ------------------------------------------------------------------- analyses of a list of model files
def add_model_files_arguments(
    parser: argparse.ArgumentParser, env_help: str, episodes: int, games: int, models_required: bool = True
) -> None:
    """The flags of an analysis that plays model files on fresh games of one env (``analysis.graphs``,
    ``analysis.imitation``): ``--env``, ``--models``, ``--env-kwargs``, ``--episodes``, ``--games``, ``--seed``,
    ``--num-threads`` and ``-o``."""
    parser.add_argument("--env", required=True, type=env_id_type, metavar="ENV", help=env_help)
    models = {"nargs": "+", "required": True} if models_required else {"nargs": "*", "default": []}
    parser.add_argument("--models", **models, help="model zip files (e.g. a run's checkpoints)")
    parser.add_argument(
        "--env-kwargs", nargs="+", default=[], metavar="KEY:VALUE", help="env settings the models were trained with"
    )
    parser.add_argument("--episodes", type=positive_int, default=episodes, help="episodes played per model")
    parser.add_argument("--games", type=positive_int, default=games, help="games played at once")
    parser.add_argument("--seed", type=int, default=10_000, help="seed of the games and the sampled actions")
    parser.add_argument("--num-threads", type=non_negative_int, default=1, help="torch and BLAS threads (0: their defaults)")
    parser.add_argument("-o", "--output", help="also write the table to this markdown file")


def check_model_files(paths: list[str]) -> None:
    """Exit with a one-line error naming the first of ``paths`` that is not a file."""
    missing = [path for path in paths if not os.path.isfile(path)]
    if missing:
        exit_with_error(f"no model file {missing[0]!r}")


def print_table(table: str, output: str | None) -> None:
    """Print a Markdown ``table`` and, with ``output`` (``-o``), write it to that file too."""
    print(table)
    if output:
        with open(output, "w") as file:
            file.write(table + "\n")


# ----------------------------------------------------------------------------------------- ending a command
def command_status(work: Callable[[], object]) -> int:
    """Run a command's ``work`` and return its exit status, the one way every command ends: bad input (a
    setting, a missing file or extra, a folder that takes no file) is one ``bepal_zoo <command>: error:``
    line and status 2; Ctrl-C one line and 130; a closed pipe (``... | head``) ends quietly, as Unix tools
    do; anything else is a fault and raises with its traceback. An int that ``work`` returns is the status
    (anything else: 0, as the Python API's results are not statuses)."""
    from bepal_zoo.common.run_folder import error_line

    try:
        status = work()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at interpreter exit
        return 0
    except (ValueError, OSError) as error:
        line = error_line(error)
        if line is None:
            raise
        print(f"{command_name()}: error: {line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{command_name()}: interrupted", file=sys.stderr)
        return 130
    return status if isinstance(status, int) and not isinstance(status, bool) else 0


def run_command(main: Callable[[], object]) -> NoReturn:
    """A command's ``if __name__ == "__main__"``: :func:`command_status` of ``main``, as the exit status."""
    raise SystemExit(command_status(main))
