"""Training campaigns: many seeded runs from one plan file, resumable at any moment.

python -m bepal_zoo.campaign campaigns/pp.yml --jobs 2          # start, or continue, every run of the plan
python -m bepal_zoo.campaign campaigns/pp.yml --status          # the status table, without training (beside a
                                                                # campaign: its runs show as running)
python -m bepal_zoo.campaign campaigns/pp.yml --pack            # copy what a fresh machine needs into the plan's pack folder
python -m bepal_zoo.campaign campaigns/pp.yml --only bepal 'magic/pp_*' --jobs 2   # a part of the plan
python -m bepal_zoo.campaign campaigns/pp.yml --ray auto        # every run as a task of a Ray cluster
                                                                # (bepal_zoo.ray_campaign; local: a new one here)

A plan (YAML) names the campaign, its run folder root and the runs::

    name: pp-zoo
    log_folder: ~/bepal-runs/pp-zoo        # relative paths are relative to the current directory
    pack_folder: docs/results/pp-zoo/runs  # --pack writes here; a run missing locally is restored from here
    defaults: {seeds: [1, 2, 3], n_timesteps: 2000000, save_freq: 250000, eval_freq: 50000}
    runs:
      - {algo: tarmac, env: pp}
      - {algo: bepal, env: pp, hyperparams: {aux_coef: 2.0}, label: bepal-aux2}

Every (run, seed) trains with ``python -m bepal_zoo.train --run-folder <log_folder>/<label>/<env>_<seed>``
(label: the algo unless given), one thread each, up to ``--jobs`` at a time, started runs first, then seed by
seed. Called again, the campaign skips finished runs, continues the others from their latest checkpoint (one
continuous ``evaluations.npz``), and refuses a run whose settings or learning code changed, naming the difference.
Training processes die with the campaign (``kill -9`` included) and lose only the steps since their last
checkpoint. Progress (steps, env-steps/s, latest score, ETA) is printed every ``--report-every`` seconds and
written to ``<log_folder>/status.md``.
"""

from __future__ import annotations

import argparse
import csv
import ctypes
import dataclasses
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from typing import Any

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.common import run_folder
from bepal_zoo.cli import command_name
from bepal_zoo.campaign_plan import Job, Plan, read_plan, select_runs
from bepal_zoo.cli_args import command_status, run_command


# ------------------------------------------------------------------------------------------ progress
def job_progress(job: Job) -> dict[str, Any]:
    """Steps, target, env-steps/s, latest evaluation score and state of ``job`` from its run folder."""
    status = run_folder.read_status(job.folder)
    metric, _ = get_spec(job.env).game.score
    history = run_folder.load_evaluations(job.folder)
    score = float(np.mean(history[metric][-1])) if history.get(metric) else None
    latest = run_folder.latest_checkpoint(job.folder)
    steps = int(status.get("timesteps", latest[0] if latest else 0))
    target = int(status.get("n_timesteps") or job.planned_timesteps())
    finished = status.get("finished") is True and steps >= (job.n_timesteps or 0)
    trainer = None if finished else trainer_elsewhere(job)
    if not finished and steps and trainer is None:  # stopped: a resume starts from its checkpoint
        steps = latest[0] if latest else 0
    fps = float(status.get("fps", 0.0))
    eta = (target - steps) / fps if fps > 0 and target > steps else None
    return {
        "steps": steps,
        "target": target,
        "fps": fps,
        "score": score,
        "metric": metric,
        "eta_s": eta,
        "finished": finished,
        "trainer": trainer,  # the pid of a process that trains it now (here or on another node), else None
    }


def unfinished_in_training_order(jobs: list[Job]) -> list[Job]:
    """The unfinished runs of ``jobs`` in the order a campaign trains them: those already started first (a
    campaign continued after a stop finishes what it began before it spends cores on fresh runs), then the fresh
    ones; each part seed by seed, in plan order within a seed (every cell gets its first seed before any gets
    its second, so a setting that fails on one algorithm shows before its other seeds are spent)."""
    progress = {job.name: job_progress(job) for job in jobs}
    unfinished = [job for job in jobs if not progress[job.name]["finished"]]
    return sorted(unfinished, key=lambda job: (progress[job.name]["steps"] == 0, job.seed))


def trainer_elsewhere(job: Job) -> int | None:
    """The pid that ``job``'s status names where a process trains this run folder now (another campaign, a
    campaign's Ray task on another node, or a train command typed by hand), else None: ``--status`` shows the
    run as running, a campaign does not start it again. The run folder's lock tells (across the nodes of a
    shared filesystem too); on this machine a live process whose command line trains the folder does as well."""
    pid = run_folder.read_status(job.folder).get("pid")
    if run_folder.is_locked(job.folder):
        return int(pid) if isinstance(pid, int) else 0
    try:
        with open(f"/proc/{int(pid)}/cmdline", "rb") as file:  # type: ignore[arg-type]
            argv = file.read().decode(errors="replace").split("\0")
        cwd = os.readlink(f"/proc/{int(pid)}/cwd")  # type: ignore[arg-type]
    except (OSError, TypeError, ValueError):
        return None  # no such process (or a pid from another machine), or no /proc
    folders = [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == "--run-folder"]
    folders += [arg.split("=", 1)[1] for arg in argv if arg.startswith("--run-folder=")]
    own = os.path.realpath(job.folder)
    trains = any(os.path.realpath(os.path.join(cwd, os.path.expanduser(f))) == own for f in folders)
    return int(pid) if trains and any("bepal_zoo" in arg for arg in argv) else None  # type: ignore[arg-type]


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    hours, rest = divmod(int(seconds), 3600)
    return f"{hours}h{rest // 60:02d}" if hours else f"{rest // 60}m{rest % 60:02d}"


def status_table(plan: Plan, states: dict[str, str]) -> str:
    """The campaign as a Markdown table, a row per run."""
    lines = [
        f"# Campaign {plan.name}",
        "",
        "| run | state | env-steps | of | env-steps/s | latest score | ETA |",
        "|---|---|---|---|---|---|---|",
    ]
    progress = {}
    for job in plan.jobs:
        p = progress[job.name] = job_progress(job)
        state = "finished" if p["finished"] else states.get(job.name, "started" if p["steps"] else "waiting")
        if state in ("started", "waiting") and p["trainer"] is not None:
            state = "running"
        score = "-" if p["score"] is None else f"{p['metric']} {p['score']:.3g}"
        fps = f"{p['fps']:.0f}" if state == "running" else "-"
        eta = _duration(p["eta_s"]) if state == "running" else "-"
        lines.append(f"| {job.name} | {state} | {p['steps']:,} | {p['target']:,} | {fps} | {score} | {eta} |")
    return "\n".join([*lines, "", work_left(plan, progress)]) + "\n"


def work_left(plan: Plan, progress: dict[str, dict[str, Any]]) -> str:
    """One line for planning: the runs and env-steps left, and the run time they take (one run at a time; divide
    by ``--jobs``) at the speeds the plan's runs have trained at: a run's own last speed, else the mean of its
    env's runs; runs of an env that has not trained yet are counted apart."""
    by_env: dict[str, list[float]] = {}
    for job in plan.jobs:
        if progress[job.name]["fps"] > 0:
            by_env.setdefault(job.env, []).append(progress[job.name]["fps"])
    left = [job for job in plan.jobs if not progress[job.name]["finished"]]
    if not left:
        return f"Left: nothing ({len(plan.jobs)} runs finished)."
    steps = seconds = 0.0
    unknown = 0
    for job in left:
        p = progress[job.name]
        remaining = max(p["target"] - p["steps"], 0)
        fps = p["fps"] or (float(np.mean(by_env[job.env])) if job.env in by_env else 0.0)
        steps += remaining
        if fps > 0:
            seconds += remaining / fps
        else:
            unknown += 1
    time_left = f"about {_duration(seconds)} of run time at the speeds seen so far" if seconds else "no speed seen yet"
    rest = ""
    if unknown and seconds:
        rest = f" (and {unknown} run{'s of envs that have' if unknown > 1 else ' of an env that has'} not trained yet)"
    amount = f"{steps / 1e6:,.1f}M" if steps >= 100_000 else f"{steps:,.0f}"
    return f"Left: {len(left)} of {len(plan.jobs)} runs, {amount} env-steps, {time_left}{rest}."


def write_status_table(plan: Plan, states: dict[str, str]) -> str:
    table = status_table(plan, states)
    with run_folder.atomic_open(os.path.join(plan.log_folder, "status.md"), "w") as file:
        file.write(table)
    return table


# ------------------------------------------------------------------------------------------ running
def _die_with_parent() -> None:
    """In the child before exec: SIGKILL when the campaign process ends, however it ends (Linux)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def start(job: Job) -> subprocess.Popen:
    os.makedirs(job.folder, exist_ok=True)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with open(os.path.join(job.folder, "train.log"), "a") as log:  # the child keeps its own descriptor
        return subprocess.Popen(job.command(), stdout=log, stderr=subprocess.STDOUT, env=env, preexec_fn=_die_with_parent)


def _tail(path: str, n: int = 5) -> str:
    try:
        with open(path) as file:
            return "".join(file.readlines()[-n:]).rstrip()
    except FileNotFoundError:
        return ""


TABLE_EVERY_S = 30.0


def report_end(job: Job, returncode: int, states: dict[str, str]) -> None:
    """Record and print how ``job``'s train command ended: finished, failed (with its log's tail), or left to the
    process that holds its lock (another driver: the run is not this one's to report)."""
    if returncode == 0 and job_progress(job)["finished"]:
        states[job.name] = "finished"
        print(f"{job.name}: finished", flush=True)
    elif returncode == run_folder.LOCKED_EXIT:
        states.pop(job.name, None)  # the table shows it as the lock's holder leaves it
        print(f"{job.name}: trained by another driver, left to it", flush=True)
    else:
        states[job.name] = "failed"
        print(
            f"{job.name}: failed (exit {returncode}), {job.folder}/train.log ends:\n"
            f"{_tail(os.path.join(job.folder, 'train.log'))}",
            flush=True,
        )


def run_campaign(
    plan: Plan, n_jobs: int = 2, poll_s: float = 2.0, report_every_s: float = 300.0, only: list[Job] | None = None
) -> dict[str, str]:
    """Train every unfinished run of ``plan`` (of ``only``, a part of it, where given), ``n_jobs`` at a time;
    returns each run's final state. The status table keeps every run of the plan."""
    if n_jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {n_jobs}")
    jobs = plan.jobs if only is None else only
    restore(dataclasses.replace(plan, jobs=jobs))
    states: dict[str, str] = {}
    pending = unfinished_in_training_order(jobs)
    print(
        f"Campaign {plan.name}: {len(jobs) - len(pending)} of {len(jobs)} runs finished, "
        f"{len(pending)} to train, {n_jobs} at a time, in {plan.log_folder}",
        flush=True,
    )
    running: dict[str, tuple[Job, subprocess.Popen]] = {}
    last_report = last_table = 0.0

    def stop(signum: int, _frame: Any) -> None:  # Ctrl-C / SIGTERM: the runs save a checkpoint and stop
        for other in (signal.SIGTERM, signal.SIGINT):  # a second signal must not leave the runs unwaited
            signal.signal(other, signal.SIG_IGN)
        for _, process in running.values():
            process.send_signal(signal.SIGINT)
        for _, process in running.values():
            process.wait()
        names = ", ".join(running) or "none was running"
        print(
            f"Campaign {plan.name} stopped ({signal.Signals(signum).name}): runs checkpointed and left unfinished: "
            f"{names}; the same command continues them",
            file=sys.stderr,
            flush=True,
        )
        raise SystemExit(128 + signum)

    previous = {signum: signal.signal(signum, stop) for signum in (signal.SIGTERM, signal.SIGINT)}
    try:
        while pending or running:
            changed = False  # a run started or ended: the table is rewritten at once, else every TABLE_EVERY_S
            while pending and len(running) < n_jobs:
                job = pending.pop(0)
                pid = trainer_elsewhere(job)
                if pid is not None:  # another campaign trains it: its lock would fail this one
                    print(f"{job.name}: trained by another process (pid {pid}), skipped", flush=True)
                    continue
                running[job.name] = (job, start(job))
                states[job.name], changed = "running", True
            time.sleep(poll_s)
            for name, (job, process) in list(running.items()):
                if process.poll() is None:
                    continue
                del running[name]
                changed = True
                report_end(job, process.returncode, states)
            report = time.time() - last_report >= report_every_s or not (pending or running)
            if changed or report or time.time() - last_table >= TABLE_EVERY_S:  # reading every run's files costs I/O
                table, last_table = write_status_table(plan, states), time.time()
            if report:
                print(table, flush=True)
                last_report = time.time()
    finally:  # an in-process caller (a test, a notebook) gets its own handlers back
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return states


# ------------------------------------------------------------------------------------------ pack / restore
PACKED_FILES = ("evaluations.npz", run_folder.STATUS_FILE, run_folder.CODE_FILE)
PACKED_LOG = "progress.csv"
# A run that logs every update (the paper protocol: one update per 640 env-steps) writes ~8k rows (1.8 MB) in
# 5M env-steps; the packed copy keeps the shape of its curves in about this many rows.
PACKED_LOG_ROWS = 1000


def thin_log(source: str, target: str, max_rows: int = PACKED_LOG_ROWS) -> int:
    """Copy the CSV log ``source`` to ``target`` keeping every k-th row (k chosen so that about ``max_rows``
    remain), every row that holds an evaluation (an ``eval/`` column set) and the last row. Returns the
    number of rows written."""
    with open(source, newline="") as file:
        reader = csv.reader(file)
        header = next(reader, None)
        rows = list(reader)
    if header is None:
        shutil.copy2(source, target)
        return 0
    every = max(1, -(-len(rows) // max_rows))
    evaluated = [i for i, name in enumerate(header) if name.startswith("eval/")]
    kept = [
        row
        for index, row in enumerate(rows)
        if index % every == 0 or index == len(rows) - 1 or any(i < len(row) and row[i] for i in evaluated)
    ]
    with open(target, "w", newline="") as file:
        writer = csv.writer(file, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(kept)
    return len(kept)


def pack(plan: Plan) -> list[str]:
    """Copy into the plan's pack folder what continues or reports each run on another machine: the
    evaluations, log (thinned: :func:`thin_log`), settings, status and code record; the final model of a
    finished run (without its optimizer state), else its latest checkpoint (replacing the one packed before).
    A run whose pack is further along than this machine's run folder is left as packed, with a warning.
    Returns the runs packed."""
    if not plan.pack_folder:
        raise ValueError(f"plan {plan.name} has no pack_folder")
    packed = []
    for job in plan.jobs:
        latest = run_folder.latest_checkpoint(job.folder)
        if latest is None:
            continue
        target = packed_folder(plan, job)
        ahead, here = progress_of_pack(target, job)
        if ahead > here:
            # this machine's run is behind the pack (it went on from an older pack, or the pack folder was
            # committed elsewhere since): packing it would put hours of training back
            print(
                f"{job.name}: kept the packed run at {ahead:,} env-steps, ahead of this machine's ({here:,}); "
                "restore it first (campaign PLAN --status)",
                file=sys.stderr,
            )
            continue
        os.makedirs(target, exist_ok=True)
        for name in os.listdir(target):
            if name.endswith(".zip"):
                os.remove(os.path.join(target, name))
        for name in PACKED_FILES:
            if os.path.isfile(os.path.join(job.folder, name)):
                shutil.copy2(os.path.join(job.folder, name), target)
        if os.path.isfile(os.path.join(job.folder, PACKED_LOG)):
            thin_log(os.path.join(job.folder, PACKED_LOG), os.path.join(target, PACKED_LOG))
        shutil.copytree(os.path.join(job.folder, job.env), os.path.join(target, job.env), dirs_exist_ok=True)
        if job_progress(job)["finished"]:  # a finished run ships its final model, compact
            run_folder.compact_model(os.path.join(job.folder, f"{job.env}.zip"), os.path.join(target, f"{job.env}.zip"))
        else:  # with the best model as of that checkpoint, which a resume puts back (compact: it is not trained on)
            shutil.copy2(latest[1], target)
            best = run_folder.best_snapshot(latest[1])
            if os.path.isfile(best):
                run_folder.compact_model(best, os.path.join(target, os.path.basename(best)))
        packed.append(job.name)
    return packed


def packed_folder(plan: Plan, job: Job) -> str:
    assert plan.pack_folder
    return os.path.join(plan.pack_folder, job.label, f"{job.env}_{job.seed}")


def progress_of_pack(pack: str, job: Job) -> tuple[int, int]:
    """Env-steps of ``job``'s pack and of its run folder here (0 where there is none): where the pack's are more,
    :func:`restore` copies it and :func:`pack` leaves it as it is."""
    return int(run_folder.read_status(pack).get("timesteps", 0)), job_progress(job)["steps"]


def restore(plan: Plan) -> list[str]:
    """Copy packed runs that are further along than the local run folder (e.g. on a fresh machine)."""
    if not plan.pack_folder:
        return []
    restored = []
    for job in plan.jobs:
        source = packed_folder(plan, job)
        if not os.path.isdir(source):
            continue
        packed_steps, here = progress_of_pack(source, job)
        if packed_steps <= here:
            continue
        shutil.copytree(source, job.folder, dirs_exist_ok=True)
        final = os.path.join(job.folder, f"{job.env}.zip")
        if os.path.isfile(final) and run_folder.latest_checkpoint(job.folder) is None:
            shutil.copy2(final, os.path.join(job.folder, f"rl_model_{packed_steps}_steps.zip"))
        restored.append(job.name)
    if restored:
        print(f"Restored from {plan.pack_folder}: {', '.join(restored)}")
    return restored


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("plan", help="plan file (YAML), e.g. campaigns/pp.yml")
    parser.add_argument("--jobs", type=int, default=2, help="runs trained at the same time (one thread each)")
    parser.add_argument("--log-folder", default=None, help="root of the run folders (default: the plan's)")
    parser.add_argument("--report-every", type=float, default=300.0, help="seconds between printed status tables")
    parser.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help="train every run as a task of a Ray cluster instead (auto: the running cluster, local: one started in "
        "this process with --jobs CPUs, or HOST:PORT); the cluster's CPUs then decide how many train at once",
    )
    parser.add_argument(
        "--only",
        nargs="+",
        default=None,
        metavar="PATTERN",
        help="only the runs whose label or label/env_seed matches (shell patterns: bepal-paper, 'magic*/pp_1'; "
        "give the plan first)",
    )
    action = parser.add_mutually_exclusive_group()
    action.add_argument(
        "--status", action="store_true", help="print the status table and exit (restores packed runs first, as training does)"
    )
    action.add_argument("--pack", action="store_true", help="copy final models / latest checkpoints to the pack folder")
    action.add_argument("--dry-run", action="store_true", help="print each run's training command and exit")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return command_status(lambda: _run(args))


def _run(args: argparse.Namespace) -> int:
    full = read_plan(args.plan, args.log_folder)
    plan = select_runs(full, args.only) if args.only else full
    if args.status:
        restore(plan)
        print(status_table(plan, {}))
    elif args.pack:
        packed = pack(plan)
        print(f"Packed {len(packed)} runs into {plan.pack_folder}")
    elif args.dry_run:
        for job in plan.jobs:  # copy-pasteable: quoted where a value holds spaces (flow-style hyperparams)
            print(shlex.join(["python", *job.command()[1:]]))
    elif args.ray:
        run_folder.check_writable(full.log_folder)
        from bepal_zoo.ray_campaign import run_campaign_on_ray  # ray is an optional extra

        states = run_campaign_on_ray(full, args.ray, report_every_s=args.report_every, only=plan.jobs, local_cpus=args.jobs)
        return 1 if "failed" in states.values() else 0
    else:
        run_folder.check_writable(full.log_folder)
        states = run_campaign(full, args.jobs, report_every_s=args.report_every, only=plan.jobs)
        return 1 if "failed" in states.values() else 0
    return 0


if __name__ == "__main__":
    run_command(main)
