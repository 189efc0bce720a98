"""bepal_zoo.analysis.graphs: the statistics of the graphs a MAGIC-family model draws, on graphs of known form."""

import numpy as np
import pytest
import torch as th

from bepal_envs import make_vec_env
from bepal_zoo.analysis.graphs import graph_stats, main
from bepal_zoo.bepal.bepal import BEPAL

th.set_num_threads(1)
ENV_KWARGS = {"n_predators": 3, "grid_size": 6}


def magic_model(comm_kwargs: dict, n_games: int = 8) -> tuple[BEPAL, object]:
    env = make_vec_env("pp", n_games, seed=1, **ENV_KWARGS)
    policy_kwargs = {"hidden_size": 16, "comm_kwargs": {"gat_hidden": 4, "gat_heads": 2, **comm_kwargs}}
    return BEPAL("MAGICPolicy", env, n_steps=8, policy_kwargs=policy_kwargs, seed=1), env


def test_a_complete_graph_has_every_edge_and_every_seer_tells_its_teammates():
    model, env = magic_model({"graph": "complete"})
    stats = graph_stats(model, env, n_episodes=8)
    assert stats.edge_density == stats.seer_out_rate == stats.other_out_rate == 1.0
    assert stats.told_rate == 1.0  # whenever a teammate sees the prey, the others hear it
    assert stats.density_by_quarter == (1.0, 1.0, 1.0, 1.0)
    assert 0 < stats.steps_to_capture <= 40


def test_a_scheduler_that_switches_edges_off_draws_an_empty_graph():
    model, env = magic_model({})
    with th.no_grad():  # the edge logits say "off" far beyond the Gumbel noise, and self-loops stay out of the count
        model.policy.comm.edge.bias.copy_(th.tensor([50.0, -50.0]))
    stats = graph_stats(model, env, n_episodes=8)
    assert stats.edge_density == stats.other_out_rate == stats.told_rate == 0.0
    assert stats.seer_out_rate == 0.0 or np.isnan(stats.seer_out_rate)  # NaN: no predator saw the prey


def test_a_scheduler_that_only_lets_seers_talk_is_measured_as_such():
    model, env = magic_model({})
    comm = model.policy.comm
    draw = comm.adjacency

    def seers_only(hidden, senders, receivers, noise, living=None):
        draw(hidden, senders, receivers, noise, living)  # the scheduler still runs, its graph is replaced
        sees = th.as_tensor(env.game.entity_visibility()[:, :, -1])
        graph = (receivers.unsqueeze(-1) & (senders & sees).unsqueeze(1)).float()
        comm.last_adjacency = graph
        return graph, graph

    comm.adjacency = seers_only
    stats = graph_stats(model, env, n_episodes=16)
    assert stats.seer_out_rate == 1.0 and stats.other_out_rate == 0.0 and stats.told_rate == 1.0
    assert 0.0 < stats.edge_density < 1.0


def test_the_command_writes_one_row_per_model_and_rejects_other_policies(tmp_path, capsys):
    model, env = magic_model({"graph": "complete"})
    path = str(tmp_path / "magic.zip")
    model.save(path)
    out = tmp_path / "graphs.md"
    sizes = ["--env-kwargs", "n_predators:3", "grid_size:6"]
    main(["--env", "pp", *sizes, "--models", path, path, "--episodes", "8", "--games", "8", "-o", str(out)])
    rows = [line for line in out.read_text().splitlines() if line.startswith(f"| {path}")]
    assert len(rows) == 2 and "| 1.000 |" in rows[0]
    tarmac = BEPAL("TarMACPolicy", env, n_steps=8, policy_kwargs={"hidden_size": 16}, seed=1)
    tarmac_path = str(tmp_path / "tarmac.zip")
    tarmac.save(tarmac_path)
    with pytest.raises(SystemExit):
        main(["--env", "pp", *sizes, "--models", tarmac_path, "--episodes", "8", "--games", "8"])
    assert "MAGIC-family model" in capsys.readouterr().err


def test_training_logs_the_drawn_graphs_density_and_the_schedulers_gradient(tmp_path):
    import csv
    import os

    from bepal_zoo.train import train

    def run(label, *extra):
        folder = str(tmp_path / label)
        argv = ["--algo", "magic", "--env", "pp", "-n", "640", "--eval-freq", "-1", "--verbose", "0", "--num-threads", "1"]
        train([*argv, "--run-folder", folder, "--hyperparams", "n_envs:8", "n_steps:40", "batch_size:4", *extra])
        with open(os.path.join(folder, "progress.csv")) as file:
            return [row for row in csv.DictReader(file) if row.get("train/grad_norm")]

    learned = run("learned")
    assert learned and all(0.0 <= float(r["rollout/edge_density"]) <= 1.0 for r in learned)
    assert all(float(r["train/scheduler_grad_norm"]) > 0 for r in learned)  # the schedulers learn
    complete = run("complete", "policy_kwargs:{hidden_size: 16, comm_kwargs: {graph: complete}}")
    assert all(float(r["rollout/edge_density"]) == 1.0 for r in complete)
    assert not any(r.get("train/scheduler_grad_norm") for r in complete)  # no scheduler in use: nothing logged
