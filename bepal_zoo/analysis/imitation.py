"""How well models imitate an env's teacher (Robotic Warehouse, Football): each alone against the teacher alone.

python -m bepal_zoo.analysis.imitation --env rware --models run/rl_model_1000000_steps.zip run/rware.zip
python -m bepal_zoo.analysis.imitation --env rware --models run/rware.zip --episodes 128 --memoryless-bound

Plays the teacher alone on ``--episodes`` fresh games, then each model alone (no teacher), with sampled and
with greedy actions, and reports the env's score and its share of the teacher's. On the model's own (sampled)
states it also measures agreement, the share of agent-steps at which the model's sampled action is the one the
teacher would take there (the imitation measured where the model itself goes, not on the teacher's states
where a warm-up without DAgger labels measures it).

``--memoryless-bound`` fits a network without memory or messages (an MLP on one agent's observation) to the
teacher's actions on teacher-driven games and reports its agreement and NLL on held-out games: how far the
observation alone pins down what the teacher does, against what a trained model reaches.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import get_spec, make_vec_env
from bepal_zoo.cli import command_name
from bepal_zoo.cli_args import (
    add_env_packages_argument,
    add_model_files_arguments,
    check_model_files,
    exit_with_error,
    non_negative_int,
    parse_command_line,
    parse_key_values,
    positive_int,
    print_table,
    run_command,
)
from bepal_zoo.common.evaluation import EpisodeQuota, evaluate_team_policy, play_team_policy
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.plots import markdown_table
from bepal_zoo.runs import load_model


def play_teacher(env: Any, n_episodes: int) -> dict[str, np.ndarray]:
    """The teacher alone on every game of ``env`` until ``n_episodes`` episodes end (each game its share)."""
    quota = EpisodeQuota(n_episodes, env.num_envs)
    env.reset()
    while not quota.full:
        _, _, dones, infos = env.step(env.get_extras(belief_grid=False, teacher=True)["teacher_action"])
        quota.add(dones, infos)
    return quota.results()


@th.no_grad()
def agreement(model: Any, env: Any, n_steps: int) -> float:
    """The share of agent-steps at which ``model``, playing alone with sampled actions for ``n_steps`` steps of
    every game of ``env``, takes the action the teacher would take in that state."""
    agree: list[np.ndarray] = []

    def record(obs: np.ndarray, out: Any, extras: dict[str, Any], starts: np.ndarray) -> None:
        teacher = env.get_extras(belief_grid=False, teacher=True)["teacher_action"]
        agree.append((out.actions.cpu().numpy() == teacher)[extras["alive"]])

    steps = play_team_policy(model.policy, env, env.reset(), before_step=record)
    for _ in range(n_steps):
        next(steps)
    return float(np.concatenate(agree).mean())


def teacher_data(env: Any, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Observations ``(n_steps, B, N, obs_dim)`` and teacher actions ``(n_steps, B, N)`` of teacher-driven games."""
    obs, observations, actions = env.reset(), [], []
    for _ in range(n_steps):
        teacher = env.get_extras(belief_grid=False, teacher=True)["teacher_action"]
        observations.append(obs)
        actions.append(teacher)
        obs, _, _, _ = env.step(teacher)
    return np.stack(observations), np.stack(actions)


def memoryless_bound(
    observations: np.ndarray, actions: np.ndarray, epochs: int = 30, hidden: int = 256, seed: int = 0
) -> tuple[float, float]:
    """Fit an MLP (two ReLU layers of ``hidden`` units; 0: a linear model) from one agent's observation to the
    teacher's action on the first 3/4 of the games and return its (agreement, NLL) on the last quarter: what the
    observation alone tells about the teacher's choice."""
    th.manual_seed(seed)
    n_games, n_actions = observations.shape[1], int(actions.max()) + 1
    split = max(1, n_games * 3 // 4)
    if split == n_games:
        raise ValueError(f"--memoryless-bound needs >= 2 games to hold some out, got {n_games}")

    def flat(games: slice) -> tuple[th.Tensor, th.Tensor]:
        x = observations[:, games]
        return th.as_tensor(x.reshape(-1, x.shape[-1])), th.as_tensor(actions[:, games].reshape(-1))

    (x_fit, y_fit), (x_test, y_test) = flat(slice(0, split)), flat(slice(split, n_games))
    n_out = max(n_actions, 2)
    net: th.nn.Module = (  # hidden 0: a linear model, to see how much the fit needs a network's width
        th.nn.Linear(x_fit.shape[1], n_out)
        if hidden == 0
        else th.nn.Sequential(
            th.nn.Linear(x_fit.shape[1], hidden),
            th.nn.ReLU(),
            th.nn.Linear(hidden, hidden),
            th.nn.ReLU(),
            th.nn.Linear(hidden, n_out),
        )
    )
    optimizer = th.optim.Adam(net.parameters(), lr=1e-3)
    for _ in range(epochs):
        for batch in th.randperm(len(x_fit)).split(512):
            loss = th.nn.functional.cross_entropy(net(x_fit[batch]), y_fit[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with th.no_grad():
        logits = net(x_test)
        return float((logits.argmax(1) == y_test).float().mean()), float(th.nn.functional.cross_entropy(logits, y_test))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_model_files_arguments(parser, "an env id with a teacher", episodes=64, games=32, models_required=False)
    parser.add_argument("--agreement-steps", type=positive_int, default=500, help="steps per game for the agreement")
    parser.add_argument("--memoryless-bound", action="store_true", help="also fit the memoryless imitator (about a minute)")
    parser.add_argument("--bound-hidden", type=non_negative_int, default=256, help="its two layers' width (0: linear)")
    add_env_packages_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> None:
    args = parse_command_line(build_parser, argv)
    env_kwargs = parse_key_values(args.env_kwargs, "--env-kwargs")
    if not get_spec(args.env).game.has_teacher:
        exit_with_error(f"--env {args.env} has no teacher (Robotic Warehouse and Football ids have one)")
    check_model_files(args.models)
    set_num_threads(args.num_threads)
    metric, _ = get_spec(args.env).game.score

    def fresh_env() -> Any:
        env = make_vec_env(args.env, args.games, seed=args.seed, **env_kwargs)
        env.seed(args.seed)
        set_random_seed(args.seed)
        return env

    env = fresh_env()
    teacher = float(play_teacher(env, args.episodes)[metric].mean())
    rows = [["the teacher", f"{teacher:.2f}", "1.00", "-", "-", "-"]]
    if args.memoryless_bound:
        env = fresh_env()
        rate, nll = memoryless_bound(*teacher_data(env, args.agreement_steps), hidden=args.bound_hidden)
        width = f"2 x {args.bound_hidden} units" if args.bound_hidden else "linear"
        rows.append(
            [
                f"memoryless imitator ({width}, held-out teacher games)",
                "-",
                "-",
                "-",
                "-",
                f"{rate:.3f} (NLL {nll:.3f})",
            ]
        )
    for path in args.models:
        try:
            model = load_model(path)  # without an env: no belief decoders, which play no part here
            scores = []
            for deterministic in (False, True):
                env = fresh_env()
                scores.append(float(evaluate_team_policy(model.policy, env, args.episodes, deterministic)[metric].mean()))
            rate = agreement(model, fresh_env(), args.agreement_steps)
        except ValueError as error:
            exit_with_error(f"{path}: {error}")
        share = [score / teacher if teacher else float("nan") for score in scores]
        rows.append([path, f"{scores[0]:.2f}", f"{share[0]:.2f}", f"{scores[1]:.2f}", f"{share[1]:.2f}", f"{rate:.3f}"])
    header = [
        "player",
        f"{metric} (sampled)",
        "of the teacher's",
        f"{metric} (greedy)",
        "of the teacher's",
        "agreement with the teacher",
    ]
    print_table(markdown_table(header, rows), args.output)


if __name__ == "__main__":
    run_command(main)
