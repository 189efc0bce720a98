"""The one way commands end (``cli_args.command_status`` / ``run_command``), the shared seed alignment of curves,
and the module layout: every command's ``__main__`` goes through ``run_command``, no grab-bag modules."""

from __future__ import annotations

import ast
import errno
import importlib.util
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from bepal_zoo import cli
from bepal_zoo.cli_args import command_status, run_command
from bepal_zoo.common.extras import MissingExtra
from bepal_zoo.plots.logged_curves import align

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _raise(error: BaseException):
    def work():
        raise error

    return work


@pytest.mark.parametrize(
    ("error", "status", "line"),
    [
        (ValueError("hyperparameter gamma must be a finite number in [0, 1], got 2"), 2, "gamma must be"),
        (FileNotFoundError("No runs of bepal on pp under logs"), 2, "No runs of bepal"),
        (FileExistsError("--local-repo x is not empty: pass a new or empty folder"), 2, "not empty"),
        (ConnectionError("Cannot reach the Hub to push a/b"), 2, "Cannot reach the Hub"),
        (OSError(errno.EROFS, "Read-only file system", "/ro/pp.zip"), 2, "cannot write /ro/pp.zip"),
        (OSError(errno.ENOSPC, "No space left on device", "/full/x"), 2, "No space left on device"),
        (MissingExtra("--video needs imageio, which is not installed: pip install 'bepal_zoo[video]'"), 2, "[video]"),
        (KeyboardInterrupt(), 130, "interrupted"),
    ],
)
def test_bad_input_ends_a_command_in_one_line_with_its_status(capsys, error, status, line):
    assert command_status(_raise(error)) == status
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bepal_zoo") and line in err[0], err


def test_a_fault_keeps_its_traceback_and_a_result_is_status_0(capsys):
    with pytest.raises(OSError):  # an OS error the code did not foresee (errno, not an unwritable folder)
        command_status(_raise(OSError(errno.EIO, "Input/output error")))
    with pytest.raises(RuntimeError):
        command_status(_raise(RuntimeError("a bug")))
    assert command_status(lambda: {"r": np.zeros(3)}) == 0  # enjoy's Python API returns its episodes
    assert command_status(lambda: 1) == 1  # a campaign with a failed run
    assert command_status(lambda: True) == 0  # a bool is no status
    with pytest.raises(SystemExit) as ended:
        run_command(lambda: 3)
    assert ended.value.code == 3


def test_a_closed_pipe_ends_quietly(tmp_path):
    script = tmp_path / "many_lines.py"
    script.write_text(
        "from bepal_zoo.cli_args import run_command\n\n"
        "def main():\n    for i in range(100000):\n        print(i)\n\n"
        "run_command(main)\n"
    )
    shell = subprocess.run(f"{sys.executable} {script} | head -1", shell=True, capture_output=True, text=True, timeout=120)
    assert shell.stdout == "0\n" and shell.stderr == ""


def _main_block(path: pathlib.Path) -> str:
    tree = ast.parse(path.read_text())
    for node in tree.body:
        if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
            return ast.unparse(node)
    return ""


@pytest.mark.parametrize("name", [n for n in cli.COMMANDS])
def test_every_command_ends_through_run_command(name):
    module, _ = cli.COMMANDS[name]
    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin
    block = _main_block(pathlib.Path(spec.origin))
    assert "run_command(" in block or name == "train", f"{module}'s __main__ does not use run_command: {block!r}"


def test_no_module_is_long_without_saying_why():
    """~450 lines at most, or a sentence at the module's top saying why it is one module "on purpose"."""
    long = []
    for path in [*(ROOT / "bepal_zoo").rglob("*.py"), *(ROOT / "envs" / "bepal_envs").rglob("*.py")]:
        lines = path.read_text().count("\n")
        docstring = ast.get_docstring(ast.parse(path.read_text())) or ""
        if lines > 470 and "on purpose" not in docstring:
            long.append(f"{path.relative_to(ROOT)} ({lines} lines)")
    assert not long, f"split these modules or say at their top why not: {', '.join(long)}"
    assert not (ROOT / "bepal_zoo" / "utils.py").exists()  # split by job: presets, cli_args, runs, media


def test_seeds_are_aligned_once_per_step_keeping_a_resumed_steps_last_evaluation():
    first = (np.array([0, 100, 200, 200, 300]), np.array([40.0, 30.0, 99.0, 25.0, 20.0]))  # 200 evaluated twice
    second = (np.array([0, 150, 300]), np.array([40.0, 28.0, 22.0]))
    steps, values = align([first, second])
    assert steps.tolist() == [0, 100, 150, 200, 300]
    assert values[0].tolist() == [40.0, 30.0, 27.5, 25.0, 20.0]  # the resume's 25, not the rolled-back 99
    assert values[1][[0, 2, 4]].tolist() == [40.0, 28.0, 22.0]
    with pytest.raises(ValueError, match="do not overlap"):
        align([(np.array([0, 100]), np.zeros(2)), (np.array([200, 300]), np.zeros(2))])
