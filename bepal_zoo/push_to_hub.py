"""Push a zoo run to the Hugging Face Hub with a model card, rl-baselines3-zoo style.

python -m bepal_zoo.push_to_hub --algo bepal --env pp -f logs -orga my-org -m "BEPAL on Predator-Prey"
python -m bepal_zoo.push_to_hub --algo tarmac --env tj-easy -f logs --exp-id 2 -orga my-org --repo-name tarmac-tj
python -m bepal_zoo.push_to_hub --algo bepal --env pp -f logs -orga my-org --local-repo hub/bepal-pp   # no upload

Packs the run folder ``<folder>/<algo>/<env>_<N>/`` (``--exp-id 0``: the latest) into the model repo
``<org>/<algo>-<env>`` (``--repo-name``): ``<env>.zip``, ``best_model.zip``, ``evaluations.npz``, ``progress.csv``,
``<env>/config.yml``, ``<env>/args.yml`` and ``<env>/command.txt`` where the run has them (checkpoints stay local),
in the run-folder layout, and a ``README.md`` model card with the final model's metrics over ``--n-episodes``
episodes (played as ``bepal_zoo.enjoy`` does), the training command and how to load it. The upload
(``HfApi.create_repo`` + ``upload_folder``) uses the token of ``hf auth login`` or ``HF_TOKEN`` (``--token``) and
replaces the repo's run files; ``--local-repo PATH`` writes the repo's files to PATH instead, to look at first.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from typing import Any, cast

import numpy as np
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import list_envs, make_vec_env
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.evaluation import evaluate_team_policy
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.cli_args import (
    add_env_packages_argument,
    env_id_type,
    exit_with_error,
    parse_command_line,
    positive_int,
    run_command,
)
from bepal_zoo.common.extras import MissingExtra

try:
    from bepal_zoo.hub import NETWORK_ERRORS, HfApi, HfHubHTTPError, repo_id, run_files
except MissingExtra as missing:  # huggingface_hub is an extra: one error line, as for a bad setting
    if __name__ == "__main__":
        exit_with_error(missing)
    raise
from bepal_zoo.model_card import model_card
from bepal_zoo.presets import ALGOS
from bepal_zoo.cli import command_name
from bepal_zoo.runs import run_model


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--algo", required=True, choices=list(ALGOS), help="algorithm preset")
    parser.add_argument("--env", required=True, type=env_id_type, metavar="ENV", help=f"one of {', '.join(list_envs())}")
    parser.add_argument("-f", "--folder", default="logs", help="root of the run folders")
    parser.add_argument("--exp-id", type=int, default=0, help="N of the run folder <env>_<N> (0: the latest)")
    parser.add_argument("-orga", "--organization", required=True, help="Hub user or organization of the repo")
    parser.add_argument("--repo-name", default=None, help="repo name (default <algo>-<env>)")
    parser.add_argument("-m", "--commit-message", default=None, help="commit message (default: names the run)")
    parser.add_argument("--local-repo", default=None, metavar="PATH", help="write the repo's files to PATH, no upload")
    parser.add_argument("--private", action="store_true", help="create the repo private")
    parser.add_argument("--token", default=None, help="Hub token (default: hf auth login's, or HF_TOKEN)")
    parser.add_argument("--n-episodes", type=positive_int, default=10, help="episodes played for the model card's metrics")
    parser.add_argument("--n-envs", type=int, default=0, help="games played at once (0: one per episode, <= 64)")
    parser.add_argument("--deterministic", action="store_true", help="greedy actions (default: sampled)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the evaluation games and actions")
    parser.add_argument("--num-threads", type=int, default=1, help="torch and BLAS threads (0: their defaults)")
    add_env_packages_argument(parser)
    return parser


def evaluate(model: BEPAL, env: str, env_kwargs: dict[str, Any], args: argparse.Namespace) -> dict[str, np.ndarray]:
    """Per-episode ``r``, ``l`` and metrics of ``model`` on ``args.n_episodes`` episodes (``evaluate_team_policy``)."""
    set_random_seed(args.seed)
    vec_env = make_vec_env(env, args.n_envs, seed=args.seed, **env_kwargs)
    try:
        policy = cast(CommActorCriticPolicy, model.policy)
        return evaluate_team_policy(policy, vec_env, args.n_episodes, args.deterministic)
    finally:
        vec_env.close()


def write_repo(run: str, env: str, card: str, target: str) -> list[str]:
    """Copy the run's files to ``target`` in the run-folder layout and write ``README.md``; returns the repo's files."""
    files = run_files(run, env)
    for name in files:
        os.makedirs(os.path.dirname(os.path.join(target, name)), exist_ok=True)
        shutil.copy2(os.path.join(run, name), os.path.join(target, name))
    with open(os.path.join(target, "README.md"), "w", encoding="utf-8") as file:
        file.write(card)
    return ["README.md", *files]


def writable_namespaces(api: Any) -> str:
    """What the token may write to, for an error message."""
    try:
        user = api.whoami()
    except Exception as error:  # no token, a bad one, offline: say how to log in
        return f"no usable token ({type(error).__name__}): log in with `hf auth login` or set HF_TOKEN (or pass --token)"
    names = [user["name"], *(org["name"] for org in user.get("orgs", []))]
    return f"your token ({user['name']}) can write to: {', '.join(names)} (pass one with -orga)"


def upload(folder: str, repo: str, env: str, message: str, private: bool = False, token: str | None = None) -> str:
    """Create ``repo`` if needed and commit ``folder`` to it, replacing its run files; returns the repo's URL."""
    api = HfApi(token=token)
    try:
        url = api.create_repo(repo, repo_type="model", private=private, exist_ok=True)
        api.upload_folder(
            repo_id=repo,
            folder_path=folder,
            repo_type="model",
            commit_message=message,
            delete_patterns=["*.zip", "*.npz", "*.csv", f"{env}/*"],  # a run's files, not other uploads
        )
    except HfHubHTTPError as error:
        raise PermissionError(
            f"Could not push to {repo} ({error}); {writable_namespaces(api)}; --local-repo PATH writes the files to PATH"
        ) from error
    except NETWORK_ERRORS as error:
        raise ConnectionError(f"Cannot reach the Hub to push {repo} ({error}); --local-repo PATH writes the files") from error
    return str(url)


def push_to_hub(argv: list[str] | None = None) -> str:
    """Run ``python -m bepal_zoo.push_to_hub`` with ``argv``; returns the repo's URL or the ``--local-repo`` path."""
    args = parse_command_line(build_parser, argv)
    if args.n_envs < 0:
        raise ValueError(f"--n-envs must be >= 0 (0: one game per episode), got {args.n_envs}")
    args.n_envs = args.n_envs or min(args.n_episodes, 64)
    repo = repo_id(args.organization, args.algo, args.env, args.repo_name)
    picked = run_model(args.folder, args.algo, args.env, args.exp_id)
    run, path = picked.run, picked.path
    if args.local_repo and os.path.isdir(args.local_repo) and os.listdir(args.local_repo):
        raise FileExistsError(f"--local-repo {args.local_repo} is not empty: pass a new or empty folder")
    for name in ("config.yml", "args.yml", "command.txt"):
        if not os.path.isfile(os.path.join(run, args.env, name)):
            print(f"No {os.path.join(run, args.env, name)}: the repo goes without it", file=sys.stderr)
    if args.num_threads > 0:
        set_num_threads(args.num_threads)
    print(f"Evaluating {path} over {args.n_episodes} episodes")
    model = picked.load()
    results = evaluate(model, args.env, picked.env_kwargs, args)
    card = model_card(repo, run, results, model.num_timesteps, vars(args))
    if args.local_repo:
        files = write_repo(run, args.env, card, args.local_repo)
        print(f"Wrote {repo} to {args.local_repo}: {', '.join(files)}")
        return args.local_repo
    message = args.commit_message or f"{args.algo} on {args.env}: {os.path.basename(run)}"
    with tempfile.TemporaryDirectory() as folder:
        files = write_repo(run, args.env, card, folder)
        print(f"Uploading {', '.join(files)} to {repo}")
        url = upload(folder, repo, args.env, message, args.private, args.token)
    print(f"Pushed to {url}")
    return url


if __name__ == "__main__":
    run_command(push_to_hub)
