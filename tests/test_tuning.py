import glob
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time

import optuna
import pytest
import yaml

from bepal_zoo.hyperparams_opt import convert_params, sample_params
from bepal_zoo.train import train
from bepal_zoo import tuning
from bepal_zoo.study_storage import make_storage

TINY = ["--hyperparams", "n_envs:4", "-n", "160", "--n-evaluations", "2", "--eval-episodes", "4", "--verbose", "0"]


def tune(tmp_path, *extra, algo="tarmac", env="tj-easy"):
    return train(["--algo", algo, "--env", env, "-optimize", "-f", str(tmp_path), *TINY, *extra])


def test_search_space_has_the_belief_weights_only_where_they_apply():
    study = optuna.create_study()
    bepal_pp = sample_params(study.ask(), "bepal", "pp")
    assert {"aux_coef", "vector_coef", "grid_coef", "learning_rate", "gae_lambda"} <= set(bepal_pp)
    assert "grid_coef" not in sample_params(study.ask(), "bepal", "tj-easy")  # no grid target in TJ
    assert "aux_coef" not in sample_params(study.ask(), "tarmac", "pp")
    kwargs = convert_params({"n_steps_pow": 5, "hidden_size": 32}, {"gate": False})
    assert kwargs == {"n_steps": 32, "policy_kwargs": {"gate": False, "hidden_size": 32}}


def test_graph_presets_also_tune_the_graph_attention_sizes():
    study = optuna.create_study()
    for algo in ("magic", "bepal_graph"):
        assert {"gat_hidden", "gat_heads", "hidden_size"} <= set(sample_params(study.ask(), algo, "pp"))
    assert "gat_hidden" not in sample_params(study.ask(), "tarmac", "pp")
    assert "gat_hidden" not in sample_params(study.ask(), "bepal_graph", "pp", "belief")
    kwargs = convert_params({"hidden_size": 128, "gat_hidden": 16, "gat_heads": 8}, {"comm_kwargs": {"graph": "complete"}})
    assert kwargs == {
        "policy_kwargs": {"hidden_size": 128, "comm_kwargs": {"graph": "complete", "gat_hidden": 16, "gat_heads": 8}}
    }


def test_belief_search_space_tunes_lambda_mu_nu_alone_and_a_resumed_study_draws_anew(tmp_path):
    study = optuna.create_study()
    assert set(sample_params(study.ask(), "bepal", "pp", "belief")) == {"aux_coef", "vector_coef", "grid_coef"}
    with pytest.raises(ValueError, match="tarmac has no belief loss"):
        sample_params(study.ask(), "tarmac", "pp", "belief")
    with pytest.raises(ValueError, match="Unknown search space 'rl'; valid choices: all, belief"):
        sample_params(study.ask(), "bepal", "pp", "rl")
    storage = f"{tmp_path}/journal.log"
    common = ["--search-space", "belief", "--sampler", "random", "--seed", "3", "--storage", storage, "--study-name", "b"]
    tune(tmp_path, "--n-trials", "1", *common, algo="bepal", env="tj-easy")
    tune(tmp_path, "--n-trials", "1", *common, algo="bepal", env="tj-easy")  # a restarted worker, same seed
    first, second = optuna.load_study(study_name="b", storage=make_storage(storage)).trials
    assert set(first.params) == {"aux_coef", "vector_coef"}  # the RL settings stay the YAML's
    assert first.params != second.params
    tune(tmp_path, "--max-total-trials", "3", *common, algo="bepal", env="tj-easy")  # runs the missing one only
    assert len(optuna.load_study(study_name="b", storage=make_storage(storage)).trials) == 3


def test_study_in_sqlite_report_pictures_and_trial_retraining(tmp_path, capsys):
    storage = f"sqlite:///{tmp_path}/study.db"
    tune(tmp_path, "--n-trials", "3", "--sampler", "random", "--storage", storage, "--study-name", "s")
    out = capsys.readouterr().out
    study = optuna.load_study(study_name="s", storage=storage)
    assert len(study.trials) == 3 and study.direction == optuna.study.StudyDirection.MAXIMIZE  # TJ success
    report = open(tmp_path / "tarmac" / "report_tj-easy_s.csv").read().splitlines()
    assert report[0].startswith("number,state,value") and len(report) == 4
    header, first = report[0].split(","), report[1].split(",")
    assert [float(first[header.index(f"eval_{k}")]) for k in (1, 2)] == [
        study.trials[0].intermediate_values[k] for k in (1, 2)
    ]
    assert os.path.getsize(tmp_path / "tarmac" / "s_history.png") > 1000
    best_block = yaml.safe_load(out[out.index("tj-easy:") :])
    assert set(best_block["tj-easy"]) >= {"learning_rate", "n_steps", "policy_kwargs"}
    # a second process on the same storage adds to the study
    tune(tmp_path, "--n-trials", "1", "--storage", storage, "--study-name", "s")
    assert len(optuna.load_study(study_name="s", storage=storage).trials) == 4
    # --trial-id retrains a stored trial's settings as a normal run
    retrain = ["--algo", "tarmac", "--env", "tj-easy", "-f", str(tmp_path), "--hyperparams", "n_envs:4", "-n", "160"]
    folder = train([*retrain, "--eval-freq", "-1", "--storage", storage, "--study-name", "s", "--trial-id", "1"])
    config = yaml.safe_load(open(os.path.join(folder, "tj-easy", "config.yml")))
    assert config["learning_rate"] == pytest.approx(study.trials[1].params["learning_rate"])


def test_pruned_and_failed_trials_do_not_stop_the_study(tmp_path, monkeypatch):
    from bepal_zoo import tuning

    calls = []
    original = tuning.Tuner.objective

    def flaky(self, trial):
        calls.append(trial.number)
        if trial.number == 0:
            raise FloatingPointError("diverged")  # a NaN trial
        if trial.number == 1:
            raise optuna.TrialPruned()
        return original(self, trial)

    monkeypatch.setattr(tuning.Tuner, "objective", flaky)
    tune(tmp_path, "--n-trials", "3", "--storage", f"{tmp_path}/journal.log", "--study-name", "f")
    study = optuna.load_study(study_name="f", storage=make_storage(f"{tmp_path}/journal.log"))
    states = [t.state for t in study.trials]
    State = optuna.trial.TrialState
    assert states == [State.FAIL, State.PRUNED, State.COMPLETE]


def test_the_median_pruner_spares_the_first_third_of_the_evaluations():
    study = optuna.create_study(direction="minimize", pruner=tuning.make_pruner("median", 1, 5))
    for _ in range(2):
        good = study.ask()
        for step in range(1, 6):
            good.report(20.0, step)
        study.tell(good, 20.0)
    bad = study.ask()
    bad.report(40.0, 1)  # the first of 5 evaluations: everything is near the untrained level
    assert not bad.should_prune()
    bad.report(40.0, 2)
    assert bad.should_prune()


def test_without_storage_a_warning_says_the_study_is_in_memory():
    with pytest.warns(UserWarning, match="in memory"):
        assert make_storage(None) is None


def run_two_workers(storage, study, tmp_path):
    argv = [sys.executable, "-m", "bepal_zoo.train", "--algo", "tarmac", "--env", "tj-easy", "-optimize"]
    argv += [*TINY, "--n-trials", "2", "--storage", storage, "--study-name", study, "--sampler", "random"]
    workers = [
        subprocess.Popen([*argv, "-f", str(tmp_path / f"w{i}")], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        for i in range(2)
    ]
    for worker in workers:
        output, _ = worker.communicate(timeout=600)
        assert worker.returncode == 0, output.decode()[-3000:]
    loaded = optuna.load_study(study_name=study, storage=make_storage(storage))
    numbers = [t.number for t in loaded.trials]
    assert len(loaded.trials) == 4 and sorted(numbers) == [0, 1, 2, 3]  # every trial once, unique numbers
    values = [t.value for t in loaded.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert loaded.best_value == max(values)


def test_two_workers_share_a_journal_file(tmp_path):
    run_two_workers(str(tmp_path / "study.log"), "journal", tmp_path)


def postgres_bin():
    found = shutil.which("initdb")
    if found:
        return os.path.dirname(found)
    candidates = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    return os.path.dirname(candidates[-1]) if candidates else None


@pytest.fixture
def postgres_url():
    """A throwaway PostgreSQL server on a Unix socket (run as the postgres user when we are root)."""
    bindir = postgres_bin()
    if bindir is None:
        pytest.skip("no PostgreSQL server binary (apt-get install postgresql; .ci/run does)")
    pytest.importorskip("psycopg")  # SQLAlchemy 2.1's default PostgreSQL driver
    root = tempfile.mkdtemp(prefix="bepal_pg_")
    os.chmod(root, 0o777)
    data, sockets = os.path.join(root, "data"), os.path.join(root, "sock")
    os.makedirs(sockets)
    os.chmod(sockets, 0o777)
    as_postgres = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    subprocess.run(
        [*as_postgres, f"{bindir}/initdb", "-D", data, "-U", "postgres", "--auth=trust"],
        check=True,
        capture_output=True,
        timeout=120,
    )
    options = f"-p {port} -k {sockets} -c listen_addresses=''"
    log = os.path.join(root, "server.log")  # the server must not inherit our pipes (pg_ctl would never return)
    subprocess.run(
        [*as_postgres, f"{bindir}/pg_ctl", "-D", data, "-o", options, "-l", log, "-w", "start"],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        timeout=60,
    )
    try:
        yield f"postgresql://postgres@/postgres?host={sockets}&port={port}"
    finally:
        subprocess.run(
            [*as_postgres, f"{bindir}/pg_ctl", "-D", data, "-m", "immediate", "stop"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            timeout=60,
        )
        time.sleep(0.5)
        shutil.rmtree(root, ignore_errors=True)


def test_two_workers_share_a_postgresql_study(tmp_path, postgres_url):
    run_two_workers(postgres_url, "pg", tmp_path)


def test_trials_can_continue_a_trained_model_with_their_belief_weights(tmp_path, monkeypatch):
    from bepal_zoo.bepal.bepal import BEPAL

    start = train(["--algo", "bepal", "--env", "tj-easy", "-f", str(tmp_path / "start"), "--eval-freq", "-1", *TINY[:4]])
    trained = BEPAL.load(os.path.join(start, "tj-easy.zip"))
    weights = {k: v.clone() for k, v in trained.policy.state_dict().items()}
    seen = []
    learn = BEPAL.learn

    def recording_learn(self, *args, **kwargs):
        same = all((self.policy.state_dict()[k] == v).all() for k, v in weights.items())
        seen.append((self.num_timesteps, same, self.aux_coef, self.vector_coef))
        return learn(self, *args, **kwargs)

    monkeypatch.setattr(BEPAL, "learn", recording_learn)
    storage = f"{tmp_path}/journal.log"
    common = ["--n-trials", "2", "--search-space", "belief", "--storage", storage, "--study-name", "w"]
    tune(tmp_path, "-i", os.path.join(start, "tj-easy.zip"), *common, algo="bepal", env="tj-easy")
    trials = optuna.load_study(study_name="w", storage=make_storage(storage)).trials
    assert [t.state for t in trials] == [optuna.trial.TrialState.COMPLETE] * 2
    # each trial starts where the model stopped, from its weights, with the trial's own belief weights
    assert [(steps, same) for steps, same, _, _ in seen] == [(trained.num_timesteps, True)] * 2
    assert [(a, v) for _, _, a, v in seen] == [(t.params["aux_coef"], t.params["vector_coef"]) for t in trials]
    with pytest.raises(ValueError, match="only the belief weights can be tuned: add --search-space belief"):
        tune(tmp_path, "-i", os.path.join(start, "tj-easy.zip"), "--n-trials", "1", algo="bepal", env="tj-easy")
    with pytest.raises(ValueError, match="is a tarmac"):  # a model of another preset
        tarmac = train(["--algo", "tarmac", "--env", "tj-easy", "-f", str(tmp_path / "t"), "--eval-freq", "-1", *TINY[:4]])
        tune(tmp_path, "-i", os.path.join(tarmac, "tj-easy.zip"), *common[:3], "belief", algo="bepal", env="tj-easy")
