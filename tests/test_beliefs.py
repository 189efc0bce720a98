"""The belief analyses (bepal_zoo.analysis: beliefs, belief_correlation, their shared decoding) on tiny real runs."""

import argparse
import contextlib
import importlib.util
import io
import os
import re

import matplotlib
import numpy as np
import pytest
import torch as th
from PIL import Image

from bepal_envs import make_vec_env
from bepal_zoo.analysis.decoding import load_run, play_and_decode
from bepal_zoo.analysis.belief_correlation import average_ranks, belief_correlation
from bepal_zoo.analysis.beliefs import beliefs, draw_step
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.type_aliases import TeamState
from bepal_zoo.train import train

matplotlib.use("Agg")
th.set_num_threads(1)

# small enough that untrained teams sometimes catch the prey, so steps_to_capture varies between episodes
ENV_KWARGS = {"belief_grid": True, "belief_grid_size": 6, "n_predators": 2, "grid_size": 6}
D, HORIZON, SEED, AGENT, STEPS = 6, 5, 3, 1, 5


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """bepal/pp_1 (vector and grid decoders) and tarmac/pp_1 (none), trained for a few rollouts."""
    folder = str(tmp_path_factory.mktemp("zoo"))
    kwargs = "env_kwargs:{" + ", ".join(f"{k}: {str(v).lower()}" for k, v in ENV_KWARGS.items()) + "}"
    for algo, steps in (("bepal", "640"), ("tarmac", "320")):
        argv = ["--algo", algo, "--env", "pp", "-n", steps, "--hyperparams", "n_envs:8", kwargs, "--eval-freq", "-1"]
        train([*argv, "--verbose", "0", "--num-threads", "1", "-f", folder])
    return folder


@pytest.fixture(scope="module")
def drawn(root, tmp_path_factory):
    """What ``python -m bepal_zoo.analysis.beliefs`` returns and prints, and its output folder."""
    out = str(tmp_path_factory.mktemp("beliefs"))
    argv = ["--algo", "bepal", "--env", "pp", "-f", root, "--agent", str(AGENT), "--seed", str(SEED), "--steps", str(STEPS)]
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        result = beliefs([*argv, "-o", out])
    return result, printed.getvalue(), out


def run_args(root):
    run = {"folder": root, "algo": "bepal", "env": "pp", "exp_id": 0, "load_best": False, "load_checkpoint": None}
    return argparse.Namespace(**run, seed=SEED, device="cpu", num_threads=1)


def replay_targets(actions):
    """True ``(T, E, 4)`` targets of the episode replayed with its actions, by hand: ``[p(t), (p(t + 5) - p(t)) / 5]``."""
    env = make_vec_env("pp", 1, seed=SEED, **ENV_KWARGS)
    env.seed(SEED)  # as load_run seeds the game
    env.reset()
    positions = []
    for action in actions:
        positions.append(env.get_extras()["positions"][0])
        env.step(action[None])
    positions = np.asarray(positions)
    T = len(positions)
    ahead = positions[[min(t + HORIZON, T - 1) for t in range(T)]]
    return np.concatenate([positions, (ahead - positions) / HORIZON], axis=-1)


def test_beliefs_writes_a_png_per_step_and_a_gif_of_them(drawn):
    result, printed, out = drawn
    pngs = sorted(name for name in os.listdir(out) if name.endswith(".png"))
    assert pngs == [f"step_{t:03d}.png" for t in range(STEPS)]
    assert result["paths"] == [os.path.join(out, name) for name in [*pngs, "beliefs.gif"]]
    gif = Image.open(os.path.join(out, "beliefs.gif"))
    assert gif.n_frames == STEPS and gif.size == Image.open(os.path.join(out, pngs[0])).size
    assert len(result["episode"].targets) == 40  # the whole episode is played, the first STEPS drawn
    assert f"Saved {STEPS} PNGs" in printed


def test_decoded_beliefs_are_the_policys_vector_decoder_on_its_hidden_states(root, drawn):
    episode = drawn[0]["episode"]
    model, env = load_run(run_args(root), 1)
    env.close()
    policy = model.policy
    T = len(episode.targets)

    def seq(array, dtype=th.float32):
        return th.as_tensor(array[:, None], dtype=dtype)

    # every step: training's re-run of the stored trajectory (evaluate_sequence) decodes the same beliefs
    out = policy.evaluate_sequence(
        seq(episode.observations),
        policy.initial_state(1),
        seq(episode.starts, th.bool),
        seq(episode.alive, th.bool),
        seq(episode.actions, th.long),
        seq(episode.gates, th.long),
        decode=True,
    )
    np.testing.assert_allclose(out.vector[:, 0].detach().numpy(), episode.predictions, atol=1e-5)
    # one step by hand: run the LSTM core to step t, then the decoder's two layers in numpy
    t = 3
    state = policy.initial_state(1)
    with th.no_grad():
        for k in range(t + 1):
            alive = th.as_tensor(episode.alive[k][None])
            _, state = policy.core(th.as_tensor(episode.observations[k][None]), state, alive)
            state = TeamState(state.hidden, state.cell, th.as_tensor(episode.gates[k][None], dtype=th.float32))
    hidden = state.hidden[0].numpy()
    first, last = policy.vector_decoder.net[0], policy.vector_decoder.net[2]
    layer = np.maximum(hidden @ first.weight.detach().numpy().T + first.bias.detach().numpy(), 0)
    decoded = (layer @ last.weight.detach().numpy().T + last.bias.detach().numpy()).reshape(2, 3, 4)
    np.testing.assert_allclose(episode.predictions[t], decoded, atol=1e-5)
    # the markers drawn for step t sit at the decoded cells (x = col, y = row), de-normalised by D - 1
    import matplotlib.pyplot as plt

    fig = plt.figure()
    ax = draw_step(fig, episode, t, AGENT, D, 1, HORIZON)
    markers = {c.get_gid(): c.get_offsets() for c in ax.collections if c.get_gid()}
    plt.close(fig)
    np.testing.assert_allclose(markers["belief_prey"], decoded[AGENT, -1, [1, 0]][None] * (D - 1), atol=1e-4)
    np.testing.assert_allclose(markers["belief_predators"], decoded[AGENT, :-1][:, [1, 0]] * (D - 1), atol=1e-4)
    # and the targets are the replayed game's positions and 5-step motion
    np.testing.assert_allclose(episode.targets, replay_targets(episode.actions), atol=1e-6)
    assert T == 40


def test_printed_belief_errors_match_an_independent_computation(drawn):
    result, printed, _ = drawn
    episode = result["episode"]
    targets = replay_targets(episode.actions)
    expected = ((episode.predictions[:, AGENT] - targets) ** 2).mean(axis=(1, 2))[:STEPS]
    lines = re.findall(r"step +(\d+) +belief error ([0-9.]+)", printed)
    assert [int(t) for t, _ in lines] == list(range(STEPS))
    np.testing.assert_allclose([float(e) for _, e in lines], expected, atol=2e-6)
    np.testing.assert_allclose(result["errors"], expected, rtol=1e-5)


def test_average_ranks_share_ties():
    np.testing.assert_array_equal(average_ranks(np.array([10, 20, 20, 5, 20])), [2, 4, 4, 1, 4])


def test_belief_correlation_reports_pearson_and_spearman_of_its_episodes(root, tmp_path, capsys):
    output = str(tmp_path / "scatter.png")
    argv = ["--algo", "bepal", "--env", "pp", "-f", root, "--n-episodes", "24", "--n-envs", "8", "--seed", str(SEED)]
    result = belief_correlation([*argv, "-o", output])
    printed = capsys.readouterr().out
    errors, scores = result["errors"], result["scores"]
    assert result["metric"] == "steps_to_capture" and result["higher_is_better"] is False
    assert len(errors) == len(scores) == 24 and np.ptp(scores) > 0 and len(np.unique(scores)) < 24  # varied, with ties
    # the per-episode errors: the same episodes, decoded again, averaged by hand
    model, env = load_run(run_args(root), 8)
    episodes = play_and_decode(model, env, 24)
    env.close()
    np.testing.assert_allclose(errors, [((e.predictions - e.targets[:, None]) ** 2).mean() for e in episodes], rtol=1e-5)
    np.testing.assert_array_equal(scores, [e.metrics["steps_to_capture"] for e in episodes])
    # Pearson and Spearman (average ranks for ties), computed independently
    assert result["pearson"] == pytest.approx(np.corrcoef(errors, scores)[0, 1], abs=1e-10)

    def ranks(x):
        return np.array([np.mean([1 + j for j in range(len(x)) if sorted(x)[j] == v]) for v in x])

    assert result["spearman"] == pytest.approx(np.corrcoef(ranks(list(errors)), ranks(list(scores)))[0, 1], abs=1e-10)
    if importlib.util.find_spec("scipy"):
        from scipy import stats

        assert result["pearson"] == pytest.approx(stats.pearsonr(errors, scores)[0], abs=1e-10)
        assert result["spearman"] == pytest.approx(stats.spearmanr(errors, scores)[0], abs=1e-10)
    assert f"| Pearson Corr | {result['pearson']:.2f} |" in printed
    assert f"| Spearman Corr | {result['spearman']:.2f} |" in printed
    assert os.path.getsize(output) > 0
    rows = (tmp_path / "scatter.csv").read_text().splitlines()
    assert rows[0] == "episode,belief_error,steps_to_capture" and len(rows) == 25


def test_models_without_belief_decoders_fail_clearly(root, tmp_path):
    common = ["--env", "pp", "-f", root, "-o", str(tmp_path / "out")]
    with pytest.raises(ValueError, match=r"tarmac.*no vector belief decoder.*decode a bepal or bepal_graph run"):
        beliefs(["--algo", "tarmac", *common])
    with pytest.raises(ValueError, match="no vector belief decoder"):
        belief_correlation(["--algo", "tarmac", *common, "--n-episodes", "4"])
    model = BEPAL.load(os.path.join(root, "bepal", "pp_1", "pp.zip"))  # without an env: no decoders
    env = make_vec_env("pp", 1, **ENV_KWARGS)
    with pytest.raises(ValueError, match="loaded without an env"):
        play_and_decode(model, env, 1)
    assert not os.path.exists(tmp_path / "out")
