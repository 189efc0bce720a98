"""Campaigns on a Ray cluster (``campaign PLAN --ray ADDRESS``): a two-node cluster on 127.0.0.1 loses a node
while a run trains there, and every run still finishes once, with one continuous curve."""

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest

from bepal_zoo import campaign
from bepal_zoo.common import run_folder

from test_campaign import wait_for, write_plan

ray = pytest.importorskip("ray", reason="the ray extra is not installed")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def processes_of(marker: str) -> list[int]:
    """The pids whose command line names ``marker`` (a node's temp folder)."""
    pids = []
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                with open(f"/proc/{name}/cmdline", "rb") as file:
                    if marker.encode() in file.read():
                        pids.append(int(name))
            except OSError:
                pass
    return pids


def parent_of(pid: int) -> int:
    with open(f"/proc/{pid}/stat") as file:
        return int(file.read().rsplit(")", 1)[1].split()[1])


def descendants(pid: int) -> list[int]:
    """``pid``'s children, their children, ... (a node's Ray workers are its raylet's children, and name
    themselves ``ray::...``, not the node's folder)."""
    parents = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                parents[int(name)] = parent_of(int(name))
            except (OSError, ValueError, IndexError):
                pass
    found, frontier = [], [pid]
    while frontier:
        children = [child for child, parent in parents.items() if parent in frontier]
        found += children
        frontier = children
    return found


def kill_node(marker: str) -> None:
    """Everything a node runs, at once, as when its machine goes away: its processes and their descendants."""
    pids = set(processes_of(marker))
    for pid in list(pids):
        pids.update(descendants(pid))
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def raylet_of(marker: str) -> int:
    (pid,) = [p for p in processes_of(marker) if open(f"/proc/{p}/comm").read().strip() == "raylet"]
    return pid


@pytest.fixture
def two_node_cluster():
    """A head and a worker node on this machine, one CPU each, each with its own temp folder (so each node's
    processes can be told apart and killed alone); torn down by killing exactly those processes."""
    port = free_port()
    # short folders: Ray's sockets live under them, and a socket path has at most 107 bytes
    head, worker = tempfile.mkdtemp(prefix="rayh", dir="/tmp"), tempfile.mkdtemp(prefix="rayw", dir="/tmp")
    env = {**os.environ, "RAY_worker_niceness": "0", "RAY_USAGE_STATS_ENABLED": "0"}
    common = ["--num-cpus", "1", "--object-store-memory", "80000000", "--disable-usage-stats"]
    ray_cli = [sys.executable, "-m", "ray.scripts.scripts"]
    try:
        started = subprocess.run(
            [*ray_cli, "start", "--head", "--port", str(port), "--include-dashboard", "false", "--temp-dir", head, *common],
            env=env,
            capture_output=True,
            text=True,
        )
        if started.returncode != 0:  # the machine cannot run Ray at all (no shared memory, say): say why
            pytest.skip(f"ray start --head failed on this machine: {started.stdout[-300:]}{started.stderr[-300:]}")
        subprocess.run(
            [*ray_cli, "start", "--address", f"127.0.0.1:{port}", "--temp-dir", worker, *common],
            env=env,
            check=True,
            capture_output=True,
        )
        yield f"127.0.0.1:{port}", head, worker
    finally:
        for marker in (worker, head):
            kill_node(marker)
            shutil.rmtree(marker, ignore_errors=True)


def test_a_plan_on_two_ray_nodes_survives_losing_a_node_and_the_driver(tmp_path, two_node_cluster):
    """A node is lost while a run trains there (Ray runs its task again on the other node, which continues the
    run from its checkpoint); then the driver is killed with ``kill -9`` (its runs die with it) and started
    again: every run finishes once, each with one continuous curve, and ``--status`` says so."""
    address, _, worker = two_node_cluster
    plan_path = write_plan(tmp_path, [{"algo": "tarmac", "env": "pp", "seeds": [1, 2, 3, 4]}], n_timesteps=6400, save_freq=640)
    plan = campaign.read_plan(plan_path)
    command = [sys.executable, "-m", "bepal_zoo.campaign", plan_path, "--ray", address, "--report-every", "5"]
    worker_raylet = raylet_of(worker)

    def trainer(job) -> int | None:
        """The live training process of ``job``'s folder, if any."""
        pid = run_folder.read_status(job.folder).get("pid")
        return pid if pid and not campaign.job_progress(job)["finished"] and os.path.exists(f"/proc/{pid}") else None

    def on_the_worker_node(job) -> bool:  # trainer -> its Ray worker -> that node's raylet
        try:
            return parent_of(parent_of(trainer(job))) == worker_raylet
        except (OSError, TypeError):
            return False

    def victim():  # a run training on the worker node, with a checkpoint and most of its steps ahead
        def ready(job):
            latest = run_folder.latest_checkpoint(job.folder)
            return latest is not None and latest[0] <= 1920 and on_the_worker_node(job)

        return next((job for job in plan.jobs if ready(job)), None)

    driver = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        wait_for(lambda: victim() is not None, timeout=240)
        lost = victim()
        kill_node(worker)  # the node goes away: its raylet, its Ray workers and their trainers
        # the lost run continues on the head node; once it has a new checkpoint, the driver is killed
        lost_at = run_folder.latest_checkpoint(lost.folder)[0]
        # (and far from its end, so that it is still training when the driver is killed just after)
        moved_on = lambda: lost_at < run_folder.latest_checkpoint(lost.folder)[0] <= 3840 and trainer(lost)  # noqa: E731
        # Ray reschedules a lost node's task after its health checks time out: slow on a loaded machine
        wait_for(lambda: moved_on() or driver.poll() is not None, timeout=300)
        assert driver.poll() is None, "the driver ended before it was killed"
        pids = [pid for job in plan.jobs if (pid := trainer(job))]
        assert pids
        assert f"| {lost.name} | running |" in campaign.status_table(plan, {})  # trained on another node's task
        driver.kill()
        driver.wait()
        wait_for(lambda: not any(os.path.exists(f"/proc/{pid}") for pid in pids), timeout=60)  # runs die with it
    finally:
        if driver.poll() is None:
            driver.kill()
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout + again.stderr
    for job in plan.jobs:
        steps = np.load(os.path.join(job.folder, "evaluations.npz"))["timesteps"]
        assert list(steps) == list(range(640, 6401, 640)), (job.name, steps)  # one curve, each step evaluated once
        assert run_folder.read_status(job.folder)["finished"]
    commands = open(os.path.join(lost.folder, "pp", "command.txt")).read()
    assert commands.count("bepal_zoo.train") == 3  # started, continued after the node, after the driver
    status = subprocess.run([*command[:3], plan_path, "--status"], capture_output=True, text=True, check=True).stdout
    assert all(f"| {job.name} | finished | 6,400 | 6,400 |" in status for job in plan.jobs), status


def test_the_ray_path_refuses_a_cluster_that_is_not_there(tmp_path, capsys):
    plan_path = write_plan(tmp_path, [{"algo": "tarmac", "env": "pp"}])
    start = time.time()
    assert campaign.main([plan_path, "--ray", f"127.0.0.1:{free_port()}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bepal_zoo: error: --ray 127.0.0.1:") and "ray start --head" in err
    assert len(err.strip().splitlines()) == 1
    assert time.time() - start < 120


class _FakeTask:
    """A stand-in for a Ray remote function whose nodes answer as ``answers`` says."""

    def __init__(self, answers):
        self.answers = iter(answers)

    def options(self, **_):
        return self

    def remote(self, *_):
        return next(self.answers)


class _FakeRay:
    def __init__(self, nodes, answers):
        self._nodes, self._answers = nodes, answers

    def nodes(self):
        return self._nodes

    def remote(self, _function):
        return _FakeTask(self._answers)

    def get(self, refs, timeout=None):
        return refs


def test_a_log_folder_some_node_cannot_see_is_refused_naming_the_node(tmp_path):
    from bepal_zoo.ray_campaign import check_shared_folder

    nodes = [
        {"Alive": True, "NodeID": "a" * 56, "NodeManagerAddress": "10.0.0.1"},
        {"Alive": True, "NodeID": "b" * 56, "NodeManagerAddress": "10.0.0.2"},
        {"Alive": False, "NodeID": "c" * 56, "NodeManagerAddress": "10.0.0.3"},  # dead nodes are not asked
    ]
    check_shared_folder(_FakeRay(nodes, [("head", True), ("second", True)]), str(tmp_path / "runs"))
    with pytest.raises(ValueError, match=r"not visible .* on every node .*not on 10\.0\.0\.2 \(second\)"):
        check_shared_folder(_FakeRay(nodes, [("head", True), ("second", False)]), str(tmp_path / "runs"))
    assert os.listdir(tmp_path / "runs") == []  # the probe file is gone either way


def test_a_node_reads_the_probe_file_only_with_the_right_content(tmp_path):
    from bepal_zoo.ray_campaign import _sees

    (tmp_path / "probe").write_text("token")
    assert _sees(str(tmp_path / "probe"), "token")[1]
    assert not _sees(str(tmp_path / "probe"), "other")[1]
    assert not _sees(str(tmp_path / "missing"), "token")[1]


def test_a_local_cluster_has_the_cpus_jobs_gives_it():
    from bepal_zoo.ray_campaign import connect

    connected = connect("local", 1)
    try:
        assert connected.cluster_resources()["CPU"] == 1  # --ray local --jobs 1: one run at a time
    finally:
        connected.shutdown()


def test_a_stopped_ray_driver_started_in_the_background_leaves_its_run_checkpointed(tmp_path):
    """SIGTERM to a ``--ray local`` driver that was started in the background (``nohup ... &``, so SIGINT is
    ignored in it and in every Ray worker it starts): the training run checkpoints at the step it stopped at,
    stays unfinished, and the driver exits 143. (Ray's cancel interrupts a task as Ctrl-C would; a worker
    that ignores SIGINT used to drop it, and the run died with the cluster, losing its steps.)"""
    plan_path = write_plan(tmp_path, [{"algo": "tarmac", "env": "pp"}], n_timesteps=640000, save_freq=640000)
    (job,) = campaign.read_plan(plan_path).jobs
    command = [sys.executable, "-m", "bepal_zoo.campaign", plan_path, "--ray", "local", "--jobs", "1"]
    ignore_sigint = lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)  # noqa: E731  (what `cmd &` does)
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    out = open(tmp_path / "driver.out", "w")
    driver = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT, preexec_fn=ignore_sigint, env=env)
    try:
        wait_for(lambda: run_folder.read_status(job.folder).get("timesteps", 0) > 0, timeout=240)
        driver.send_signal(signal.SIGTERM)
        assert driver.wait(timeout=200) == 128 + signal.SIGTERM, (tmp_path / "driver.out").read_text()[-3000:]
    finally:
        if driver.poll() is None:
            driver.kill()
    status = run_folder.read_status(job.folder)
    assert status["finished"] is False and 0 < status["timesteps"] < 640000
    latest = run_folder.latest_checkpoint(job.folder)
    assert latest is not None and latest[0] == status["timesteps"], latest  # checkpointed where it stopped
    assert "Interrupted at" in open(os.path.join(job.folder, "train.log")).read()
