"""Campaigns: a plan's runs trained in parallel, killed with ``kill -9`` and continued, packed and restored."""

import glob
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
import types

import numpy as np
import pytest
import yaml

from bepal_zoo import campaign
from bepal_zoo.common import run_folder
from bepal_zoo.cli_args import parse_key_values

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = {"n_envs": 8, "batch_size": 4}


def write_plan(tmp_path, runs, **defaults):
    plan = {
        "name": "tiny",
        "log_folder": str(tmp_path / "runs"),
        "pack_folder": str(tmp_path / "pack"),
        "defaults": {
            "seeds": [1],
            "n_timesteps": 6400,
            "save_freq": 960,
            "eval_freq": 640,
            "eval_episodes": 8,
            "hyperparams": TINY,
            **defaults,
        },
        "runs": runs,
    }
    path = tmp_path / "plan.yml"
    path.write_text(yaml.safe_dump(plan))
    return str(path)


def wait_for(condition, timeout=120.0):
    end = time.time() + timeout
    while time.time() < end:
        if condition():
            return
        time.sleep(0.2)
    raise TimeoutError("condition not met")


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as file:  # a zombie is dead
        return file.read().split(")")[-1].split()[0] != "Z"


def test_kill_9_mid_run_then_the_same_command_continues_every_run_with_one_curve(tmp_path):
    plan_path = write_plan(tmp_path, [{"algo": "tarmac", "env": "pp", "seeds": [1, 2]}])
    plan = campaign.read_plan(plan_path)
    command = [sys.executable, "-m", "bepal_zoo.campaign", plan_path, "--jobs", "2"]
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    wait_for(lambda: all(run_folder.latest_checkpoint(job.folder) for job in plan.jobs))
    pids = [run_folder.read_status(job.folder)["pid"] for job in plan.jobs]
    os.kill(first.pid, signal.SIGKILL)
    first.wait()
    wait_for(lambda: not any(alive(pid) for pid in pids), timeout=10)  # the runs die with the campaign
    assert not any(run_folder.read_status(job.folder)["finished"] for job in plan.jobs)

    assert subprocess.run(command, capture_output=True, timeout=300).returncode == 0
    for job in plan.jobs:
        steps = list(np.load(os.path.join(job.folder, "evaluations.npz"))["timesteps"])
        assert steps == list(range(640, 6401, 640))  # one continuous curve, every evaluation once
        assert run_folder.read_status(job.folder)["finished"]
    table = open(os.path.join(plan.log_folder, "status.md")).read()
    assert "| tarmac/pp_1 | finished | 6,400 | 6,400 |" in table and "steps_to_capture" in table


def test_finished_runs_are_not_retrained_changed_ones_are_refused_and_packs_restore(tmp_path, capsys):
    plan_path = write_plan(tmp_path, [{"algo": "tarmac", "env": "pp"}], n_timesteps=1920)
    plan = campaign.read_plan(plan_path)
    assert campaign.main([plan_path, "--jobs", "1", "--report-every", "0"]) == 0
    (job,) = plan.jobs
    stamp = os.path.getmtime(os.path.join(job.folder, "pp.zip"))
    assert campaign.main([plan_path]) == 0
    assert os.path.getmtime(os.path.join(job.folder, "pp.zip")) == stamp
    assert "1 of 1 runs finished, 0 to train" in capsys.readouterr().out

    assert campaign.main([plan_path, "--pack"]) == 0
    packed = os.path.join(tmp_path, "pack", "tarmac", "pp_1")
    assert {"pp.zip", "evaluations.npz", "progress.csv", "status.json", "code.yml", "pp"} <= set(os.listdir(packed))

    fresh = campaign.read_plan(plan_path, log_folder=str(tmp_path / "elsewhere"))  # a fresh machine
    assert campaign.restore(fresh) == ["tarmac/pp_1"]
    assert campaign.job_progress(fresh.jobs[0])["finished"]

    # a machine whose run went on from an older pack is behind it: packing it there changes nothing
    behind = campaign.read_plan(plan_path, log_folder=str(tmp_path / "behind")).jobs[0]
    shutil.copytree(job.folder, behind.folder)
    (first, _), *later = run_folder.checkpoints(behind.folder)
    for _, path in later:
        os.remove(path)
    os.remove(os.path.join(behind.folder, "pp.zip"))
    status = {**run_folder.read_status(behind.folder), "finished": False, "timesteps": first}
    with open(os.path.join(behind.folder, run_folder.STATUS_FILE), "w") as file:
        json.dump(status, file)
    before = {name: os.path.getmtime(os.path.join(packed, name)) for name in os.listdir(packed)}
    capsys.readouterr()
    assert campaign.pack(campaign.read_plan(plan_path, log_folder=str(tmp_path / "behind"))) == []
    assert "tarmac/pp_1: kept the packed run at 1,9" in capsys.readouterr().err
    assert {name: os.path.getmtime(os.path.join(packed, name)) for name in os.listdir(packed)} == before

    changed = write_plan(
        tmp_path, [{"algo": "tarmac", "env": "pp", "hyperparams": {**TINY, "ent_coef": 0.05}}], n_timesteps=3200
    )
    assert campaign.main([changed, "--jobs", "1"]) == 1
    out = capsys.readouterr().out
    assert "tarmac/pp_1: failed" in out and "setting ent_coef: 0.01 -> 0.05" in out


@pytest.mark.parametrize(
    ("runs", "message"),
    [
        ([{"algo": "ppo", "env": "pp"}], "Unknown algo of run 0 'ppo'"),
        ([{"algo": "bepal", "env": "pp", "lr": 1}], "Unknown key in run 0"),
        ([{"algo": "bepal", "env": "pp"}, {"algo": "bepal", "env": "pp"}], "lists these runs twice"),
        ([{"env": "pp"}], "has no 'algo'"),
        ([{"algo": "bepal", "env": "pp", "seeds": 3}], "seeds of run 0 of"),
        ([{"algo": "bepal", "env": "pp", "seeds": []}], "must be a non-empty list of integers"),
        ([{"algo": "bepal", "env": "pp", "n_timesteps": "2e6"}], "n_timesteps of run 0 of"),
        ([{"algo": "bepal", "env": "pp", "hyperparams": [1]}], "hyperparams of run 0 of"),
        ([{"algo": "bepal", "env": "pp", "label": "../x"}], "must be a plain folder name, got '../x'"),
    ],
)
def test_bad_plans_fail_with_one_line_naming_the_problem(tmp_path, runs, message, capsys):
    assert campaign.main([write_plan(tmp_path, runs), "--status"]) == 2
    assert message in capsys.readouterr().err


def test_plan_hyperparams_reach_train_unchanged(tmp_path, capsys):
    hyperparams = {
        "learning_rate": 1e-6,
        "policy_kwargs": {"optimizer_kwargs": {"eps": 1e-06}, "gate": False},
        "clip_range": None,
    }
    plan = campaign.read_plan(
        write_plan(tmp_path, [{"algo": "bepal", "env": "pp", "protocol": "paper", "hyperparams": hyperparams}])
    )
    command = plan.jobs[0].command()
    items = command[command.index("--hyperparams") + 1 :]
    assert parse_key_values(items) == {**TINY, **hyperparams}  # a run's hyperparams add to the defaults'
    assert TINY and "learning_rate" not in TINY
    assert command[command.index("--protocol") + 1] == "paper"
    plan_path = write_plan(tmp_path, [{"algo": "bepal", "env": "pp", "hyperparams": hyperparams}])
    assert campaign.main([plan_path, "--dry-run"]) == 0
    printed = shlex.split(capsys.readouterr().out.splitlines()[0])  # the printed command, as a shell reads it
    assert printed[:3] == ["python", "-m", "bepal_zoo.train"]
    assert parse_key_values(printed[printed.index("--hyperparams") + 1 :]) == {**TINY, **hyperparams}
    with pytest.raises(ValueError, match="Unknown protocol of run 0 'authors'"):
        campaign.read_plan(write_plan(tmp_path, [{"algo": "bepal", "env": "pp", "protocol": "authors"}]))


def test_only_selects_runs_by_label_or_name_and_names_a_pattern_that_matches_none(tmp_path, capsys):
    runs = [{"algo": "tarmac", "env": "pp", "seeds": [1, 2]}, {"algo": "bepal", "env": "pp-moving", "label": "bepal-x"}]
    plan_path = write_plan(tmp_path, runs)

    def trained(*patterns):
        assert campaign.main([plan_path, "--dry-run", "--only", *patterns]) == 0
        commands = [shlex.split(line) for line in capsys.readouterr().out.splitlines()]
        return [os.path.relpath(c[c.index("--run-folder") + 1], tmp_path / "runs") for c in commands]

    assert trained("bepal-x") == ["bepal-x/pp-moving_1"]
    assert trained("tarmac/pp_2", "bepal*") == ["tarmac/pp_2", "bepal-x/pp-moving_1"]  # in plan order
    assert trained("*") == ["tarmac/pp_1", "tarmac/pp_2", "bepal-x/pp-moving_1"]
    assert campaign.main([plan_path, "--dry-run", "--only", "magic"]) == 2
    assert "--only 'magic' matches no run of the plan; its labels: tarmac, bepal-x" in capsys.readouterr().err


def test_a_packed_log_is_thinned_but_keeps_every_evaluation_and_the_last_row(tmp_path):
    source, target = tmp_path / "progress.csv", tmp_path / "packed.csv"
    header = "rollout/ep_rew_mean,time/total_timesteps,eval/mean_reward"
    rows = [f"{-i / 7},{640 * (i + 1)},{i if i % 157 == 0 else ''}" for i in range(5003)]
    source.write_text("\n".join([header, *rows]) + "\n")

    assert campaign.thin_log(str(source), str(target), max_rows=500) == len(target.read_text().splitlines()) - 1
    header_out, *kept = target.read_text().splitlines()
    assert header_out == header
    assert 250 <= len(kept) <= 500 + 5003 // 157 + 2  # at most max_rows, plus evaluations and the last row
    assert set(kept) <= set(rows) and kept == sorted(kept, key=rows.index)  # rows unchanged, in order
    assert kept[0] == rows[0] and kept[-1] == rows[-1]
    assert [r for r in rows if r.split(",")[2]] == [r for r in kept if r.split(",")[2]]  # every evaluation

    small = tmp_path / "small.csv"
    campaign.thin_log(str(source), str(small), max_rows=10_000)
    assert small.read_text() == source.read_text()  # a short log is packed whole


def test_status_shows_a_run_another_process_trains_as_running(tmp_path, capsys):
    """``--status`` beside a campaign (or a train command typed by hand): the run is running, not started."""
    plan_path = write_plan(tmp_path, [{"algo": "tarmac", "env": "pp", "seeds": [1]}])
    plan = campaign.read_plan(plan_path)
    (job,) = plan.jobs
    assert campaign.main([plan_path, "--status"]) == 0  # the command: the table, nothing trained
    assert f"| {job.name} | waiting | 0 |" in capsys.readouterr().out and not os.path.exists(job.folder)
    os.makedirs(job.folder)
    # a process whose command line trains this run folder, as `python -m bepal_zoo.train --run-folder ...`
    trainer = subprocess.Popen(
        [sys.executable, "-c", "import time; time.sleep(60)", "bepal_zoo.train", "--run-folder", job.folder]
    )
    try:
        run_folder.write_status(job.folder, timesteps=640, n_timesteps=3200, fps=100.0, pid=trainer.pid, finished=False)
        assert campaign.trainer_elsewhere(job) == trainer.pid
        assert f"| {job.name} | running | 640 | 3,200 | 100 |" in campaign.status_table(plan, {})
    finally:
        trainer.kill()
        trainer.wait()
    assert campaign.trainer_elsewhere(job) is None  # the pid is gone, and with it the steps since no checkpoint
    assert f"| {job.name} | waiting | 0 |" in campaign.status_table(plan, {})
    run_folder.write_status(job.folder, timesteps=640, pid=os.getpid(), finished=False)  # a live pid, another command
    assert campaign.trainer_elsewhere(job) is None
    # a relative --run-folder=... given in the trainer's own working directory names the same run
    relative = os.path.relpath(job.folder, tmp_path)
    trainer = subprocess.Popen(
        [sys.executable, "-c", "import time; time.sleep(60)", "-m", "bepal_zoo.train", f"--run-folder={relative}"],
        cwd=tmp_path,
    )
    try:
        run_folder.write_status(job.folder, timesteps=0, pid=trainer.pid, finished=False)
        assert campaign.trainer_elsewhere(job) == trainer.pid
        assert f"| {job.name} | running | 0 |" in campaign.status_table(plan, {})  # just started: not "waiting"
        # and a campaign does not start it a second time (its lock would fail the run)
        assert campaign.run_campaign(plan, poll_s=0.01) == {}
    finally:
        trainer.kill()
        trainer.wait()


def test_a_campaign_of_some_runs_keeps_every_run_in_its_status_table(tmp_path):
    runs = [{"algo": "tarmac", "env": "pp"}, {"algo": "bepal", "env": "pp", "label": "bepal-x"}]
    plan_path = write_plan(tmp_path, runs, n_timesteps=640, save_freq=640, eval_freq=640)
    assert campaign.main([plan_path, "--only", "bepal-x", "--report-every", "0"]) == 0
    table = (tmp_path / "runs" / "status.md").read_text()
    assert "| bepal-x/pp_1 | finished |" in table and "| tarmac/pp_1 | waiting | 0 |" in table


def test_a_run_without_a_budget_in_the_plan_shows_its_yamls_in_the_status_table(tmp_path):
    from bepal_zoo.presets import read_hyperparams

    runs = [{"algo": "bepal", "env": "pp-moving"}, {"algo": "tarmac", "env": "pp", "hyperparams": {"n_timesteps": 1234}}]
    plan = campaign.read_plan(write_plan(tmp_path, runs, n_timesteps=None))
    table = campaign.status_table(plan, {})
    assert f"| bepal/pp-moving_1 | waiting | 0 | {read_hyperparams('bepal', 'pp-moving')['n_timesteps']:,} |" in table
    assert "| tarmac/pp_1 | waiting | 0 | 1,234 |" in table


def test_a_run_whose_lock_another_process_holds_is_left_to_it_never_failed(tmp_path, capsys):
    """The lock is what tells, on any node: ``--status`` shows the run as running, a driver skips it, and a
    train command that finds it taken exits with LOCKED_EXIT, which a driver reports as trained elsewhere."""
    plan_path = write_plan(tmp_path, [{"algo": "tarmac", "env": "pp", "seeds": [1]}], n_timesteps=640)
    plan = campaign.read_plan(plan_path)
    (job,) = plan.jobs
    with run_folder.run_lock(job.folder):  # as a trainer on another node holds it
        assert run_folder.is_locked(job.folder)
        assert f"| {job.name} | running |" in campaign.status_table(plan, {})
        assert campaign.run_campaign(plan, poll_s=0.01) == {}
        trained = subprocess.run(job.command(), capture_output=True, text=True, timeout=300)
        assert trained.returncode == run_folder.LOCKED_EXIT, trained.stderr
        expected = f"bepal_zoo train: Run {job.folder} is being trained by another process"
        assert trained.stderr.strip().splitlines() == [expected]
        states: dict[str, str] = {}
        campaign.report_end(job, trained.returncode, states)
        assert states == {} and "trained by another driver" in capsys.readouterr().out
    assert not run_folder.is_locked(job.folder)
    assert f"| {job.name} | waiting |" in campaign.status_table(plan, {})


def test_a_stopped_run_shows_the_steps_its_resume_starts_from(tmp_path):
    """After a kill the status file may be ahead of the last checkpoint: the table shows the checkpoint's steps;
    a status that says ``finished`` in anything but ``true`` is not finished."""
    plan_path = write_plan(tmp_path, [{"algo": "tarmac", "env": "pp", "seeds": [1]}], n_timesteps=3200)
    plan = campaign.read_plan(plan_path)
    (job,) = plan.jobs
    os.makedirs(job.folder)
    open(os.path.join(job.folder, "rl_model_960_steps.zip"), "wb").close()
    run_folder.write_status(job.folder, timesteps=1500, n_timesteps=3200, fps=10.0, pid=None, finished=False)
    assert f"| {job.name} | started | 960 | 3,200 |" in campaign.status_table(plan, {})
    run_folder.write_status(job.folder, timesteps=3200, n_timesteps=3200, fps=10.0, pid=None, finished="no")
    assert not campaign.job_progress(job)["finished"]


def test_a_dry_run_piped_into_head_stops_quietly(tmp_path):
    plan_path = write_plan(tmp_path, [{"algo": "tarmac", "env": "pp", "seeds": list(range(1, 400))}])
    shell = f"{sys.executable} -m bepal_zoo.campaign {plan_path} --dry-run | head -1"
    result = subprocess.run(shell, shell=True, capture_output=True, text=True, timeout=120)
    assert result.stdout.startswith("python -m bepal_zoo.train") and result.stderr == "", result.stderr


def test_a_stopped_campaign_checkpoints_its_runs_and_says_so(tmp_path):
    plan_path = write_plan(tmp_path, [{"algo": "tarmac", "env": "pp", "n_timesteps": 400_000}])
    (job,) = campaign.read_plan(plan_path).jobs
    driver = subprocess.Popen(
        [sys.executable, "-m", "bepal_zoo.campaign", plan_path, "--jobs", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    wait_for(lambda: run_folder.read_status(job.folder).get("pid"))
    time.sleep(1.0)
    driver.send_signal(signal.SIGTERM)
    _, err = driver.communicate(timeout=200)
    assert driver.returncode == 128 + signal.SIGTERM, err
    last = err.strip().splitlines()[-1]
    assert "stopped (SIGTERM): runs checkpointed and left unfinished: tarmac/pp_1" in last, last
    assert run_folder.read_status(job.folder)["finished"] is False and run_folder.latest_checkpoint(job.folder)


def test_a_continued_campaign_trains_the_runs_it_started_before_fresh_ones_then_seed_by_seed(tmp_path):
    """After a stop the runs with a checkpoint go first, then the fresh ones; each part seed by seed, in plan
    order within a seed; finished runs not at all."""
    runs = [{"algo": "tarmac", "env": "pp", "seeds": [1, 2, 3]}, {"algo": "bepal", "env": "pp", "seeds": [1, 2]}]
    plan = campaign.read_plan(write_plan(tmp_path, runs, n_timesteps=3200))
    tarmac_1, tarmac_2, tarmac_3, bepal_1, bepal_2 = plan.jobs
    for job in (tarmac_3, bepal_2):  # stopped part-way
        os.makedirs(job.folder)
        open(os.path.join(job.folder, "rl_model_960_steps.zip"), "wb").close()
        run_folder.write_status(job.folder, timesteps=960, n_timesteps=3200, fps=10.0, pid=None, finished=False)
    os.makedirs(tarmac_1.folder)
    run_folder.write_status(tarmac_1.folder, timesteps=3200, n_timesteps=3200, fps=10.0, pid=None, finished=True)
    order = [job.name for job in campaign.unfinished_in_training_order(plan.jobs)]
    assert order == [bepal_2.name, tarmac_3.name, bepal_1.name, tarmac_2.name]


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(ROOT, "campaigns", "*.yml"))), ids=os.path.basename)
def test_every_shipped_plan_reads_and_its_runs_pack_apart(path):
    """A plan that fails to read is found here, not hours into a session; two runs of one plan in one folder
    would overwrite each other."""
    plan = campaign.read_plan(path)
    folders = [job.folder for job in plan.jobs]
    assert plan.jobs and len(set(folders)) == len(folders)


def test_the_status_says_what_is_left_and_how_long_it_takes_at_the_speeds_seen(tmp_path):
    plan_path = write_plan(
        tmp_path,
        [
            {"algo": "tarmac", "env": "pp", "seeds": [1, 2], "n_timesteps": 3600},
            {"algo": "tarmac", "env": "tj-easy", "seeds": [1], "n_timesteps": 1000},
        ],
    )
    plan = campaign.read_plan(plan_path)
    assert plan.jobs[0].env == "pp" and plan.jobs[2].env == "tj-easy"
    assert campaign.status_table(plan, {}).rstrip().endswith("Left: 3 of 3 runs, 8,200 env-steps, no speed seen yet.")
    os.makedirs(plan.jobs[0].folder)
    run_folder.write_status(plan.jobs[0].folder, timesteps=0, n_timesteps=3600, fps=60.0, finished=False)
    # pp: each of the 2 runs 3,600 env-steps at the 60/s pp has trained at: 2 minutes; tj-easy's speed is unknown
    line = campaign.status_table(plan, {}).rstrip().splitlines()[-1]
    assert line == (
        "Left: 3 of 3 runs, 8,200 env-steps, about 2m00 of run time at the speeds seen so far "
        "(and 1 run of an env that has not trained yet)."
    )


@pytest.fixture
def repo_of_a_tiny_campaign(tmp_path):
    """A git repository of this checkout's code with a plan of one long ``tarmac`` run listed in progress at its
    one commit: its ``git``, ``script`` (``scripts/campaigns.sh``), ``commit`` and ``plan``. Whatever the test
    started is stopped after it."""
    repo = tmp_path / "repo"
    for part in ("bepal_zoo", "envs", "hyperparams", "scripts"):
        shutil.copytree(os.path.join(ROOT, part), repo / part, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    os.makedirs(repo / "campaigns")
    plan = yaml.safe_load(open(write_plan(tmp_path, [{"algo": "tarmac", "env": "pp"}], n_timesteps=640000)))
    plan["pack_folder"] = "packs/tiny"
    (repo / "campaigns" / "tiny.yml").write_text(yaml.safe_dump(plan))
    env = {
        **os.environ,
        "BEPAL_FROZEN": str(tmp_path / "frozen"),
        "BEPAL_DRIVER_LOGS": str(tmp_path / "logs"),
        "BEPAL_PACK_EVERY": "3600",
        **{f"GIT_{who}_{what}": value for who in ("AUTHOR", "COMMITTER") for what, value in (("NAME", "t"), ("EMAIL", "t@t"))},
    }

    def git(*args):
        return subprocess.run(["git", *args], cwd=repo, env=env, check=True, capture_output=True, text=True).stdout

    git("init", "-q")
    git("add", "-A")
    git("commit", "-q", "-m", "code")
    commit = git("rev-parse", "HEAD").strip()
    (repo / "campaigns" / "in-progress.txt").write_text(f"# plan commit jobs\ncampaigns/tiny.yml {commit[:7]} 1\n")

    def script(action):
        return subprocess.run(["bash", "scripts/campaigns.sh", action], cwd=repo, env=env, capture_output=True, text=True)

    yield types.SimpleNamespace(git=git, script=script, commit=commit, plan=plan)
    subprocess.run(["pkill", "-f", "bepal_zoo.campaign campaigns/tiny.yml"])
    subprocess.run(["pkill", "-f", str(tmp_path)])


def test_the_campaign_script_trains_from_a_frozen_commit_and_stops_into_a_committed_pack(repo_of_a_tiny_campaign, tmp_path):
    """``scripts/campaigns.sh``: start trains each listed plan from a worktree of its commit (not the checkout
    itself, which moves on); stop SIGTERMs the drivers (the run checkpoints its step, unfinished) and commits
    the pack."""
    repo = repo_of_a_tiny_campaign
    git, commit, plan = repo.git, repo.commit, repo.plan
    frozen = str(tmp_path / "frozen" / commit[:7])
    started = repo.script("start")
    assert started.returncode == 0, started.stderr
    assert f"campaigns/tiny.yml: started from {commit[:7]} in {frozen}" in started.stdout
    folder = os.path.join(plan["log_folder"], "tarmac", "pp_1")
    wait_for(lambda: run_folder.latest_checkpoint(folder) is not None and run_folder.read_status(folder).get("pid"))
    assert os.readlink(f"/proc/{run_folder.read_status(folder)['pid']}/cwd") == frozen

    stopped = repo.script("stop")
    assert stopped.returncode == 0, stopped.stderr
    assert "stopped 1 drivers" in stopped.stdout
    status = run_folder.read_status(folder)
    assert not status["finished"] and not alive(status["pid"])
    steps = run_folder.latest_checkpoint(folder)[0]
    assert steps == status["timesteps"]  # the interrupt checkpoint: nothing trained since is lost
    assert "packed" in git("log", "-1", "--format=%s")
    assert f"packs/tiny/tarmac/pp_1/rl_model_{steps}_steps.zip" in git("ls-files", "packs").split()
    assert not git("status", "--porcelain", "packs")
