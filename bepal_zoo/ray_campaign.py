"""Campaigns on a Ray cluster: every unfinished run of a plan as one Ray task.

    python -m bepal_zoo.campaign campaigns/pp.yml --ray local     # a one-machine cluster, started in process
    python -m bepal_zoo.campaign campaigns/pp.yml --ray auto      # the cluster this machine belongs to
    python -m bepal_zoo.campaign campaigns/pp.yml --ray 10.0.0.1:6379

Each task asks for the run's ``num_threads`` CPUs and runs, on whichever node Ray places it, the same
``python -m bepal_zoo.train --run-folder ...`` command the local scheduler runs, with that node's Python (so
every node needs the same checkout or installed wheel). The run folders live under the plan's ``log_folder``,
which every node must see at the same path (a shared filesystem; checked before anything trains). A node lost
mid-run fails its task with a system error; Ray runs the task again on another node, and the run continues
from its last checkpoint with one continuous curve. The run folder's lock keeps a run from training twice at
once: a driver skips the runs another process holds, and a task that finds its run's lock still held (a lost
node's lock outlives it on NFS until its lease ends) waits for it. A driver that ends, ``kill -9`` included,
takes its tasks and their training processes with it; started again it continues every run.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from types import ModuleType
from typing import Any

from bepal_zoo.campaign import (
    TABLE_EVERY_S,
    _die_with_parent,
    report_end,
    restore,
    trainer_elsewhere,
    unfinished_in_training_order,
    write_status_table,
)
from bepal_zoo.campaign_plan import Job, Plan
from bepal_zoo.common import run_folder
from bepal_zoo.common.extras import require

#: times Ray runs a task again after its worker or node is lost (a run that fails by itself is not retried)
TASK_RETRIES = 3
#: how long a task waits for its run's lock before it leaves the run to the process that holds it
LOCK_WAIT_S = 300.0
#: how long an interrupted driver waits for its runs to save their checkpoints
STOP_WAIT_S = 120.0


def import_ray() -> ModuleType:
    return require("ray", "ray", "--ray")


def connect(address: str, local_cpus: int | None = None) -> ModuleType:
    """``ray`` connected to the cluster at ``address`` (``local``: a new one-machine cluster in this process,
    with ``local_cpus`` CPUs: all of the machine's by default)."""
    ray = import_ray()
    if address not in ("local", "auto") and not address.startswith("ray://"):
        host, _, port = address.rpartition(":")
        try:  # Ray itself waits minutes for a head that is not there
            socket.create_connection((host or "127.0.0.1", int(port)), timeout=10).close()
        except (OSError, ValueError):
            raise ValueError(f"--ray {address}: no Ray head answers there; start one with 'ray start --head'") from None
    try:
        if address == "local":  # Ray starts its workers at nice 15: beside other work, training would crawl
            ray.init(num_cpus=local_cpus, include_dashboard=False, log_to_driver=False, _system_config={"worker_niceness": 0})
        else:
            ray.init(address=address, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as error:
        first_line = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        hint = "start one with 'ray start --head'"
        raise ValueError(f"--ray {address}: no Ray cluster to join ({first_line}); {hint}") from None
    return ray


def _sees(path: str, token: str) -> tuple[str, bool]:
    """On a node: its host name, and whether it reads ``token`` in ``path``."""
    try:
        with open(path) as file:
            return socket.gethostname(), file.read() == token
    except OSError:
        return socket.gethostname(), False


def check_shared_folder(ray: ModuleType, folder: str, timeout_s: float = 120.0) -> None:
    """Raise unless every living node of the cluster sees ``folder`` (a file written here, read there)."""
    from ray.exceptions import GetTimeoutError, RayError
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    os.makedirs(folder, exist_ok=True)
    token = uuid.uuid4().hex
    marker = os.path.join(folder, f".ray-check-{token}")
    with open(marker, "w") as file:
        file.write(token)
    try:
        sees = ray.remote(_sees)
        nodes = [node for node in ray.nodes() if node["Alive"]]
        refs = [
            sees.options(num_cpus=0, scheduling_strategy=NodeAffinitySchedulingStrategy(node["NodeID"], soft=False)).remote(
                marker, token
            )
            for node in nodes
        ]
        deadline = time.monotonic() + timeout_s
        blind = []
        for node, ref in zip(nodes, refs, strict=True):
            name = node["NodeManagerAddress"]
            try:
                host, seen = ray.get(ref, timeout=max(deadline - time.monotonic(), 1.0))
            except GetTimeoutError:
                host, seen = f"no answer in {timeout_s:.0f} s", False
            except RayError:  # the node went away since it was listed (a lost node not yet marked dead)
                continue
            if not seen:
                blind.append(f"{name} ({host})")
    finally:
        os.remove(marker)
    if blind:
        raise ValueError(
            f"the plan's log_folder {folder} is not visible at that path on every node of the Ray cluster (not on "
            f"{', '.join(blind)}): put it on a filesystem every node mounts at the same path"
        )


def _trainer_start() -> None:
    """In the training process before exec: die with the task's worker, and run at normal priority where
    allowed (Ray starts workers at nice 15; a cluster started with ``RAY_worker_niceness=0`` needs no privilege)."""
    _die_with_parent()
    try:
        os.nice(-os.nice(0))
    except OSError:
        pass


def train_run(argv: list[str], folder: str, cwd: str) -> tuple[int, str]:
    """A Ray task: the run's train command (``argv`` after the interpreter) on this node, its output appended to
    the run's ``train.log``; returns its exit status and this node's host name.

    The training process dies with this worker (a lost node takes it along, so its lock is freed); cancelled
    (the driver stopped), the task asks it to checkpoint and stop, as a local campaign's Ctrl-C does. A run
    whose lock is held waits for it up to ``LOCK_WAIT_S``."""
    if threading.current_thread() is threading.main_thread():
        # ray.cancel interrupts a running task as Ctrl-C would, and Python drops that interrupt while SIGINT is
        # ignored, as it is in every worker of a cluster started in the background (``nohup ... &``)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    deadline = time.monotonic() + LOCK_WAIT_S
    os.makedirs(folder, exist_ok=True)
    while True:
        with open(os.path.join(folder, "train.log"), "a") as log:
            process = subprocess.Popen(
                [sys.executable, *argv],
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                cwd=cwd if os.path.isdir(cwd) else None,
                preexec_fn=_trainer_start,
            )
        try:
            while process.poll() is None:  # polled, so that ray.cancel's KeyboardInterrupt reaches this thread
                time.sleep(0.5)
            code = process.returncode
        except (KeyboardInterrupt, SystemExit):  # ray.cancel: checkpoint and stop (SIGTERM: train handles it always)
            process.send_signal(signal.SIGTERM)
            process.wait()
            raise
        if code != run_folder.LOCKED_EXIT or time.monotonic() >= deadline:
            return code, socket.gethostname()
        time.sleep(2.0)


def run_campaign_on_ray(
    plan: Plan,
    address: str,
    poll_s: float = 2.0,
    report_every_s: float = 300.0,
    only: list[Job] | None = None,
    local_cpus: int | None = None,
) -> dict[str, str]:
    """Train every unfinished run of ``plan`` (of ``only``, where given) as Ray tasks on the cluster at
    ``address``, all submitted at once in the local order (started runs first, then seed by seed; Ray starts
    them as CPUs free up); returns each run's final state, as :func:`bepal_zoo.campaign.run_campaign` does.
    ``local_cpus``: the CPUs of a ``local`` cluster."""
    ray = connect(address, local_cpus)
    try:
        check_shared_folder(ray, plan.log_folder)
        jobs = plan.jobs if only is None else only
        restore(dataclasses.replace(plan, jobs=jobs))
        pending = unfinished_in_training_order(jobs)
        cpus = int(ray.cluster_resources().get("CPU", 0))
        print(
            f"Campaign {plan.name}: {len(jobs) - len(pending)} of {len(jobs)} runs finished, {len(pending)} to train "
            f"as Ray tasks on {cpus} CPUs ({address}), in {plan.log_folder}",
            flush=True,
        )
        task = ray.remote(train_run)
        tasks: dict[Any, Job] = {}
        states: dict[str, str] = {}
        for job in pending:
            pid = trainer_elsewhere(job)
            if pid is not None:
                print(f"{job.name}: trained by another process (pid {pid}), skipped", flush=True)
                continue
            options = {"num_cpus": job.num_threads, "max_retries": TASK_RETRIES, "retry_exceptions": False, "name": job.name}
            tasks[task.options(**options).remote(job.command()[1:], job.folder, os.getcwd())] = job

        # Ctrl-C / SIGTERM: the loop below cancels the tasks, so their runs save a checkpoint and stop (the
        # handler only notes it: an exception raised inside ray.wait does not reach this loop)
        stopping: list[int] = []
        signals = (signal.SIGTERM, signal.SIGINT)
        previous = {signum: signal.signal(signum, lambda n, _: stopping.append(n)) for signum in signals}
        try:
            last_report = last_table = 0.0
            table = write_status_table(plan, states)
            while tasks and not stopping:
                done, _ = ray.wait(list(tasks), num_returns=1, timeout=poll_s)
                for ref in done:
                    job = tasks.pop(ref)
                    try:
                        code, _host = ray.get(ref)
                    except ray.exceptions.RayError as error:  # lost more often than TASK_RETRIES, or cancelled
                        print(f"{job.name}: its Ray task ended: {str(error).strip().splitlines()[0]}", flush=True)
                        code = -1
                    report_end(job, code, states)
                report = time.time() - last_report >= report_every_s or not tasks
                if done or report or time.time() - last_table >= TABLE_EVERY_S:
                    table, last_table = write_status_table(plan, states), time.time()
                if report:
                    print(table, flush=True)
                    last_report = time.time()
            if stopping:
                for ref in tasks:
                    ray.cancel(ref)
                ray.wait(list(tasks), num_returns=len(tasks), timeout=STOP_WAIT_S)  # done once its run stopped
                raise SystemExit(128 + stopping[0])
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)
        return states
    finally:
        ray.shutdown()
