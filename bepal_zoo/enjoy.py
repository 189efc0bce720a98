"""Play a trained zoo agent: watch it as text, record a GIF, and report its episode metrics, rl-baselines3-zoo style.

python -m bepal_zoo.enjoy --algo bepal --env pp -f logs                    # the latest run, printed step by step
python -m bepal_zoo.enjoy --algo bepal --env pp -f logs --exp-id 2 --load-best --n-episodes 64 --n-envs 64
python -m bepal_zoo.enjoy --algo tarmac --env tj-easy -f logs --load-checkpoint 500000 --no-render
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
import os
import sys
from typing import Any, cast

import numpy as np
import yaml
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import list_envs, make_vec_env
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.bepal.policies import CommActorCriticPolicy
from bepal_zoo.common import run_folder
from bepal_zoo.common.evaluation import EpisodeQuota, check_obs, play_team_policy
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.plots.learning_curves import run_folders
from bepal_zoo.train import env_id
from bepal_zoo.utils import ALGOS, get_latest_run_id

DEFAULT_FOLDER = "bepal-trained-agents"
# the zoo of the checkout this package runs from (an editable install), found from any working directory
CHECKOUT_ZOO = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), DEFAULT_FOLDER)
METRIC_NAMES = {"r": "r (team return)", "l": "l (length)"}


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags that pick a run's model and play it (shared by enjoy and the belief analyses)."""
    parser.add_argument("--algo", required=True, choices=list(ALGOS), help="algorithm preset")
    parser.add_argument("--env", required=True, type=env_id, metavar="ENV", help=f"one of {', '.join(list_envs())}")
    parser.add_argument("-f", "--folder", default=DEFAULT_FOLDER, help="root of the run folders (bepal_zoo.train: logs)")
    parser.add_argument("--exp-id", type=int, default=0, help="N of the run folder <env>_<N> (0: the latest)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--load-best", action="store_true", help="load best_model.zip instead of the final model")
    which.add_argument("--load-checkpoint", type=int, metavar="STEPS", help="load rl_model_<STEPS>_steps.zip")
    parser.add_argument("--seed", type=int, default=0, help="seed of the games and of the sampled actions")
    parser.add_argument("--deterministic", action="store_true", help="greedy actions (default: sampled)")
    parser.add_argument("--device", default="cpu", help="torch device of the policy")
    parser.add_argument("--num-threads", type=int, default=1, help="torch and BLAS threads (0: their defaults)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(parser)
    parser.add_argument("-n", "--n-timesteps", type=int, default=0, help="stop after this many steps (0: no limit)")
    parser.add_argument("--n-episodes", type=int, default=10, help="episodes to play")
    parser.add_argument("--n-envs", type=int, default=1, help="games played at once")
    parser.add_argument("--no-render", action="store_true", help="do not print the game as text")
    parser.add_argument("--gif", default=None, metavar="PATH", help="record game 0's first episode as a GIF")
    parser.add_argument("--video", default=None, metavar="PATH", help="the same as mp4 (needs imageio and imageio-ffmpeg)")
    parser.add_argument("--fps", type=float, default=5.0, help="frames per second of --gif and --video")
    return parser


def find_run(folder: str, algo: str, env_id: str, exp_id: int = 0) -> str:
    """The run folder ``<folder>/<algo>/<env_id>_<exp_id>`` (``exp_id`` 0: the latest), or an error naming what exists.

    The default folder, ``bepal-trained-agents``, is looked for in the working directory, then in the checkout
    the package runs from.
    """
    if folder == DEFAULT_FOLDER and not os.path.isdir(folder) and os.path.isdir(CHECKOUT_ZOO):
        folder = CHECKOUT_ZOO
    if not os.path.isdir(folder):
        hint = (
            f"download an agent with python -m bepal_zoo.load_from_hub --algo {algo} --env {env_id} (it writes "
            f"{DEFAULT_FOLDER}/), or pass your run folders with -f (bepal_zoo.train writes them to logs: -f logs)"
        )
        raise FileNotFoundError(f"No folder {folder!r} here or in a checkout: {hint}")
    runs = {int(suffix): path for path in run_folders(folder, algo, env_id) if (suffix := path.rsplit("_", 1)[1]).isdigit()}
    if not runs:
        algos = [name for name in ALGOS if run_folders(folder, name, env_id)]
        algo_dir = os.path.join(folder, algo)
        names = os.listdir(algo_dir) if os.path.isdir(algo_dir) else []
        envs = sorted({name.rsplit("_", 1)[0] for name in names if "_" in name and name.rsplit("_", 1)[1].isdigit()})
        raise FileNotFoundError(
            f"No runs of {algo} on {env_id} under {folder}; {algo} has runs on: {', '.join(envs) or 'nothing'}; "
            f"algos with {env_id} runs: {', '.join(algos) or 'none'}"
        )
    if exp_id < 0:
        raise ValueError(f"--exp-id must be >= 0 (0: the latest run), got {exp_id}")
    exp_id = exp_id or get_latest_run_id(os.path.join(folder, algo), env_id)
    if exp_id not in runs:
        raise FileNotFoundError(
            f"No run folder {os.path.join(folder, algo, f'{env_id}_{exp_id}')}; "
            f"valid --exp-id: {', '.join(map(str, sorted(runs)))} (0: the latest)"
        )
    return runs[exp_id]


def model_path(run: str, env_id: str, load_best: bool = False, load_checkpoint: int | None = None) -> str:
    """The model file to load from ``run``, or an error naming the models there."""
    steps = [step for step, _ in run_folder.checkpoints(run)]
    listed = f"checkpoints (--load-checkpoint): {', '.join(map(str, steps))}" if steps else "no checkpoints (--save-freq)"
    if load_checkpoint is not None:
        path = os.path.join(run, f"rl_model_{load_checkpoint}_steps.zip")
        if not os.path.isfile(path):
            raise FileNotFoundError(f"No checkpoint of {load_checkpoint} steps in {run}; {listed}")
        return path
    name = "best_model.zip" if load_best else f"{env_id}.zip"
    path = os.path.join(run, name)
    if not os.path.isfile(path):
        others = [n for n in ("best_model.zip", f"{env_id}.zip") if n != name and os.path.isfile(os.path.join(run, n))]
        why = "it is saved at evaluations (--eval-freq)" if load_best else "the run may still be training"
        raise FileNotFoundError(f"No {name} in {run} ({why}); there: {', '.join(others) or 'no other model'}; {listed}")
    return path


def run_env_kwargs(run: str, env_id: str) -> dict[str, Any]:
    """The ``env_kwargs`` the run trained with (``<run>/<env_id>/config.yml``), less ``n_workers``."""
    path = os.path.join(run, env_id, "config.yml")
    if not os.path.isfile(path):
        print(f"No {path}: playing {env_id} with its default settings", file=sys.stderr)
        return {}
    with open(path) as file:
        config = yaml.safe_load(file) or {}
    kwargs = dict(config.get("env_kwargs") or {})
    kwargs.pop("n_workers", None)
    return kwargs


def check_video() -> None:
    """Fail before playing when ``--video`` cannot be written."""
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
    except ImportError as error:
        raise RuntimeError(
            f"--video needs imageio and imageio-ffmpeg ({error}): pip install imageio imageio-ffmpeg; "
            "--gif PATH records an animated GIF without them"
        ) from error


def write_gif(frames: list[np.ndarray], path: str, fps: float = 5.0) -> None:
    """Animated GIF of ``(H, W, 3)`` uint8 frames, looping (Pillow merges identical consecutive frames)."""
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)


def write_video(frames: list[np.ndarray], path: str, fps: float = 5.0) -> None:
    """mp4 of ``(H, W, 3)`` uint8 frames with imageio's ffmpeg writer."""
    check_video()
    import imageio.v2 as imageio

    imageio.mimwrite(path, frames, fps=fps)  # type: ignore[arg-type]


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
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    if args.n_episodes < 1 or args.n_envs < 1:
        raise ValueError(f"--n-episodes and --n-envs must be >= 1, got {args.n_episodes} and {args.n_envs}")
    if args.video:
        check_video()
    run = find_run(args.folder, args.algo, args.env, args.exp_id)
    path = model_path(run, args.env, args.load_best, args.load_checkpoint)
    if args.num_threads > 0:
        set_num_threads(args.num_threads)
    set_random_seed(args.seed)
    kwargs = run_env_kwargs(run, args.env)
    print(f"Loading {path}" + (f" (env_kwargs: {kwargs})" if kwargs else ""))
    model = BEPAL.load(path, device=args.device)
    env = make_vec_env(args.env, args.n_envs, seed=args.seed, **kwargs)
    try:
        check_obs(model, env, path, args.env)  # a model of another env: name both sizes, not a matmul error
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
    try:
        enjoy()
    except (FileNotFoundError, ValueError, RuntimeError) as error:
        sys.exit(f"error: {error}")
