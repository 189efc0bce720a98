"""An optional extra that is not installed: one error line naming the extra's pip command (for an installed
wheel and for a checkout), before any work is done; never a traceback from a worker process."""

import argparse
import subprocess
import sys

import pytest

from bepal_zoo.common.extras import MissingExtra, pyplot, require

HINT = "pip install 'bepal_zoo[{extra}]' (in a checkout: pip install -c constraints.txt -e '.[{extra}]')"


def test_a_missing_package_names_its_extra_and_reads_as_a_bad_setting(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # what an uninstalled package looks like to import
    with pytest.raises(MissingExtra) as missing:
        pyplot()
    assert str(missing.value) == f"plotting needs matplotlib, which is not installed: {HINT.format(extra='plots')}"
    assert isinstance(missing.value, ValueError)  # every command prints a ValueError as its one error line
    assert require("json", "plots", "plotting").dumps([]) == "[]"


def test_an_env_whose_simulator_is_missing_is_refused_as_its_argument(monkeypatch):
    from bepal_zoo.cli_args import env_id_type

    monkeypatch.setitem(sys.modules, "rware", None)
    with pytest.raises(argparse.ArgumentTypeError, match=r"rware-small-2ag needs rware, which is not installed: pip install"):
        env_id_type("rware-small-2ag")
    assert env_id_type("pp") == "pp"


def run_without(package: str, module: str, *argv: str, cwd=None) -> subprocess.CompletedProcess:
    """``python -m module argv`` in a process where ``package`` cannot be imported."""
    code = (
        f"import runpy, sys; sys.modules[{package!r}] = None; sys.argv = ['x', *{list(argv)!r}]; "
        f"runpy.run_module({module!r}, run_name='__main__')"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=cwd)


@pytest.mark.parametrize(
    "package, extra, module, argv",
    [
        ("rware", "rware", "bepal_zoo.train", ["--algo", "tarmac", "--env", "rware", "-n", "1000"]),
        ("rliable", "benchmark", "bepal_zoo.benchmark_table", ["-f", "."]),
        ("matplotlib", "plots", "bepal_zoo.benchmark_table", ["-f", "."]),
        ("huggingface_hub", "hub", "bepal_zoo.load_from_hub", ["--algo", "bepal", "--env", "pp"]),
        ("huggingface_hub", "hub", "bepal_zoo.push_to_hub", ["--algo", "bepal", "--env", "pp", "--repo-name", "x"]),
        ("ray", "ray", "bepal_zoo.campaign", ["PLAN", "--ray", "local"]),
        ("imageio", "video", "bepal_zoo.enjoy", ["--algo", "bepal", "--env", "pp", "--video", "x.mp4"]),
    ],
)
def test_each_command_ends_on_a_missing_extra_in_one_line(tmp_path, package, extra, module, argv):
    if "PLAN" in argv:
        from test_campaign import write_plan

        argv = [write_plan(tmp_path, [{"algo": "tarmac", "env": "pp"}]) if a == "PLAN" else a for a in argv]
    result = run_without(package, module, *argv, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert ": error: " in last and f"needs {package}, which is not installed: {HINT.format(extra=extra)}" in last, last
    assert not (tmp_path / "logs").exists()  # refused before a run folder was made
