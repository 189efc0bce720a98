"""Play a trained zoo agent: watch it as text, record a GIF, and report its episode metrics, rl-baselines3-zoo style.

python -m bepal_zoo.enjoy --algo bepal --env pp -f logs                    # the latest run, printed step by step
python -m bepal_zoo.enjoy --algo bepal --env pp -f logs --exp-id 2 --load-best --n-episodes 64 --n-envs 64
python -m bepal_zoo.enjoy --algo tarmac --env tj-easy -f logs --load-checkpoint 400000 --no-render
python -m bepal_zoo.enjoy --algo bepal --env pp -f logs --no-render --gif pp.gif   # game 0's first episode

Loads ``<folder>/<algo>/<env>_<N>/<env>.zip`` (``--load-best``: ``best_model.zip``, ``--load-checkpoint S``:
``rl_model_S_steps.zip``; ``--exp-id 0``: the latest run) and plays it on ``--n-envs`` games made with the
run's ``env_kwargs`` from ``<env>/config.yml`` (as training's evaluation env; ``n_workers``, which only sets
processes, stays at the env's default) until ``--n-episodes`` episodes have finished (or ``-n`` steps of the
batched env have passed). Actions are sampled, as in training's evaluations, unless ``--deterministic``.
Text rendering (the game's ANSI picture before every step and a line per finished episode) is on with one
game (``--n-envs 1``, the default) unless ``--no-render``; with more games only the metrics are printed.
``--gif`` / ``--video`` record game 0 from its first state until its first episode ends (the game resets on
the step it ends, so the terminal state is not in the frames); ``--video`` (mp4) needs imageio and
imageio-ffmpeg, ``--gif`` only Pillow (installed with matplotlib).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, cast

import numpy as np
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import make_vec_env
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.evaluation import METRIC_NAMES, EpisodeQuota, check_obs, play_team_policy
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.cli_args import (
    add_env_packages_argument,
    add_run_arguments,
    non_negative_int,
    parse_command_line,
    positive_float,
    positive_int,
    run_command,
)
from bepal_zoo.media import check_video, write_gif, write_video
from bepal_zoo.cli import command_name
from bepal_zoo.runs import run_model


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_run_arguments(parser)
    parser.add_argument(
        "-n", "--n-timesteps", type=non_negative_int, default=0, help="stop after this many steps (0: no limit)"
    )
    parser.add_argument("--n-episodes", type=positive_int, default=10, help="episodes to play")
    parser.add_argument("--n-envs", type=positive_int, default=1, help="games played at once")
    parser.add_argument("--no-render", action="store_true", help="do not print the game as text")
    parser.add_argument("--gif", default=None, metavar="PATH", help="record game 0's first episode as a GIF")
    parser.add_argument("--video", default=None, metavar="PATH", help="the same as mp4 (needs imageio and imageio-ffmpeg)")
    parser.add_argument("--fps", type=positive_float, default=5.0, help="frames per second of --gif and --video")
    add_env_packages_argument(parser)
    return parser


def format_metrics(results: dict[str, np.ndarray]) -> str:
    """One line per metric: mean ± standard deviation over the episodes."""
    names = {key: METRIC_NAMES.get(key, key) for key in results}
    width = max(map(len, names.values()), default=0)
    return "\n".join(f"  {names[key]:<{width}}  {values.mean():10.3f} ± {values.std():.3f}" for key, values in results.items())


def play(model: BEPAL, env: Any, args: argparse.Namespace) -> tuple[dict[str, np.ndarray], list[np.ndarray]]:
    """Play until ``args.n_episodes`` have finished and game 0's first episode is recorded (or ``-n`` steps).

    :return: the finished episodes' metrics and the frames of game 0 (empty without ``--gif`` / ``--video``)
    """
    obs = env.reset()
    text = not args.no_render and env.num_envs == 1
    recording = bool(args.gif or args.video)
    frames = [env.game.render_rgb(0)] if recording else []
    episode = 1  # of game 0
    if text:
        print(f"episode {episode}  {env.render('ansi')}\n")
    quota = EpisodeQuota(args.n_episodes, env.num_envs)
    steps = 0
    policy = cast(CommActorCriticPolicy, model.policy)
    for dones, infos in play_team_policy(policy, env, obs, args.deterministic):
        steps += 1
        quota.add(dones, infos)
        if dones[0]:
            recording = False
            episode += 1
            if text:
                line = "  ".join(f"{k}={v:.3f}" for k, v in infos[0]["episode"].items())
                print(f"episode {episode - 1} done: {line}\n")
        if recording:
            frames.append(env.game.render_rgb(0))
        if text and not quota.full:
            print(f"episode {episode}  {env.render('ansi')}\n")
        if (quota.full and not recording) or (args.n_timesteps > 0 and steps >= args.n_timesteps):
            break
    if recording:
        print(f"Game 0's first episode did not end within -n {args.n_timesteps} steps: recorded its start", file=sys.stderr)
    return quota.results(), frames


def enjoy(argv: list[str] | None = None) -> dict[str, np.ndarray]:
    """Run ``python -m bepal_zoo.enjoy`` with ``argv``.

    :return: ``{"r": team returns, "l": lengths, <metric>: values}`` of the finished episodes, in the order
        they finished
    """
    args = parse_command_line(build_parser, argv)
    if args.video:
        check_video()
    picked = run_model(args.folder, args.algo, args.env, args.exp_id, args.load_best, args.load_checkpoint)
    if args.num_threads > 0:
        set_num_threads(args.num_threads)
    set_random_seed(args.seed)
    model = picked.load(args.device)
    env = make_vec_env(args.env, args.n_envs, seed=args.seed, **picked.env_kwargs)
    try:
        check_obs(model, env, picked.path, args.env)  # a model of another env: name both sizes, not a matmul error
        results, frames = play(model, env, args)
    finally:
        env.close()
    for target, writer in ((args.gif, write_gif), (args.video, write_video)):
        if target and frames:
            writer(frames, target, args.fps)
            print(f"Saved {target} ({len(frames)} frames of game 0)")
    finished = len(results["r"]) if results else 0
    mode = "greedy" if args.deterministic else "sampled"
    print(f"{args.algo} on {args.env}, {finished} episode{'s' if finished != 1 else ''} ({mode} actions):")
    if finished < args.n_episodes:
        print(f"  only {finished} of {args.n_episodes} episodes finished within -n {args.n_timesteps} steps")
    print(format_metrics(results))
    return results


if __name__ == "__main__":
    run_command(enjoy)
