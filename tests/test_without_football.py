"""The README's test command passes on a machine without gfootball: the GRF tests skip, saying why."""

import os
import subprocess
import sys


def test_the_grf_tests_skip_with_their_reason_where_gfootball_cannot_be_imported(tmp_path):
    # a gfootball that fails to import stands in for a machine where scripts/install_football.sh did not run
    (tmp_path / "gfootball").mkdir()
    (tmp_path / "gfootball" / "__init__.py").write_text("raise ImportError('No module named gfootball (test stand-in)')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    tests = os.path.dirname(os.path.abspath(__file__))
    command = [sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", "-k", "grf or football", tests]
    command += ["--ignore", os.path.abspath(__file__)]  # not this test again
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:]
    assert "skipped" in result.stdout and "gfootball is not installed" in result.stdout, result.stdout[-3000:]
    summary = result.stdout.strip().splitlines()[-1]
    assert "skipped" in summary and "failed" not in summary and "error" not in summary, summary
