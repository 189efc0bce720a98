"""Download a zoo run from the Hugging Face Hub into a run folder, rl-baselines3-zoo style.

python -m bepal_zoo.load_from_hub --algo bepal --env pp -orga my-org -f logs          # then: enjoy ... -f logs
python -m bepal_zoo.load_from_hub --algo tarmac --env tj-easy -orga my-org --repo-name tarmac-tj -f logs --exp-id 3 --force

Downloads the model repo ``<org>/<algo>-<env>`` (``--repo-name``) with ``snapshot_download`` (cached in the
Hugging Face cache, ``--cache-dir``; ``--local-files-only`` or ``HF_HUB_OFFLINE=1``: the cached copy only) and copies
its run files into ``<folder>/<algo>/<env>_<N>/`` (``--exp-id 0``, the default: the next free N; an existing
folder only with ``--force``), so ``python -m bepal_zoo.enjoy --algo <algo> --env <env> -f <folder>`` plays it.
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil

from bepal_envs import list_envs
from bepal_zoo.cli_args import add_env_packages_argument, env_id_type, exit_with_error, parse_command_line, run_command
from bepal_zoo.runs import DEFAULT_FOLDER
from bepal_zoo.common.extras import MissingExtra

try:
    from bepal_zoo.hub import (
        LocalEntryNotFoundError,
        RepositoryNotFoundError,
        RevisionNotFoundError,
        hub_repos,
        repo_id,
        snapshot_download,
    )
except MissingExtra as missing:  # huggingface_hub is an extra: one error line, as for a bad setting
    if __name__ == "__main__":
        exit_with_error(missing)
    raise
from bepal_zoo.presets import ALGOS
from bepal_zoo.runs import get_latest_run_id, reserve_run_folder
from bepal_zoo.cli import command_name


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--algo", required=True, choices=list(ALGOS), help="algorithm preset")
    parser.add_argument("--env", required=True, type=env_id_type, metavar="ENV", help=f"one of {', '.join(list_envs())}")
    parser.add_argument("-orga", "--organization", required=True, help="Hub user or organization of the repo")
    parser.add_argument("--repo-name", default=None, help="repo name (default <algo>-<env>)")
    parser.add_argument("-f", "--folder", default=DEFAULT_FOLDER, help="root of the run folders (enjoy's -f)")
    parser.add_argument("--exp-id", type=int, default=0, help="N of the run folder <env>_<N> (0: the next free one)")
    parser.add_argument("--force", action="store_true", help="replace the run folder of --exp-id if it exists")
    parser.add_argument("--revision", default=None, help="branch, tag or commit of the repo (default main)")
    parser.add_argument("--cache-dir", default=None, help="Hugging Face cache (default HF_HUB_CACHE)")
    parser.add_argument("--local-files-only", action="store_true", help="use the cached copy, no network")
    parser.add_argument("--token", default=None, help="Hub token for private repos (default: hf auth login's, or HF_TOKEN)")
    add_env_packages_argument(parser)
    return parser


def download(repo: str, args: argparse.Namespace) -> str:
    """``snapshot_download`` of ``repo``: the snapshot folder, or an error naming the repos there are."""
    try:
        return snapshot_download(
            repo,
            repo_type="model",
            revision=args.revision,
            cache_dir=args.cache_dir,
            local_files_only=args.local_files_only,
            token=args.token,
        )
    except RevisionNotFoundError as error:
        raise ValueError(f"{repo} has no revision {args.revision!r}") from error
    except (RepositoryNotFoundError, LocalEntryNotFoundError) as error:
        reason = str(error).splitlines()[0]
        repos = hub_repos(args.organization, args.cache_dir, args.local_files_only)
        raise FileNotFoundError(f"Cannot get {repo} ({type(error).__name__}: {reason}); {repos}") from error


def repo_files(snapshot: str) -> list[str]:
    """The files of a downloaded repo, ``/``-separated, less the model card and hidden files."""
    files = []
    for root, dirs, names in os.walk(snapshot):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        rel = os.path.relpath(root, snapshot)
        files += [name if rel == "." else f"{rel}/{name}" for name in sorted(names) if not name.startswith(".")]
    return [name for name in files if name != "README.md"]


def cached_file(snapshot: str, name: str) -> str:
    """The real path of the snapshot's file ``name``: a snapshot's files are links to the blobs of its repo's
    cache folder (``models--<org>--<name>``), and a link that leads anywhere else (a crafted cache) is refused."""
    snapshot = os.path.normpath(snapshot)
    # the repo folder from the snapshot's own path, not through it: a snapshot folder that is itself a link
    # would carry the "repo folder" along to wherever it leads
    repo_folder = os.path.realpath(os.path.dirname(os.path.dirname(snapshot)))
    if os.path.islink(snapshot):
        raise ValueError(
            f"the cached snapshot {snapshot} is a link (to {os.path.realpath(snapshot)}), not a folder the Hub wrote: "
            "delete the cache folder and download again"
        )
    path = os.path.realpath(os.path.join(snapshot, *name.split("/")))
    if not path.startswith(repo_folder + os.sep) or not os.path.isfile(path):
        raise ValueError(
            f"{name} of the cached snapshot {snapshot} leads to {path}, outside its repo's cache folder "
            f"{repo_folder}: not a file the Hub downloaded; delete the cache folder and download again"
        )
    return path


def run_folder(folder: str, algo: str, env: str, exp_id: int, force: bool) -> str:
    """The new run folder ``<folder>/<algo>/<env>_<N>`` (``exp_id`` 0: the next free N), created empty."""
    log_path = os.path.join(folder, algo)
    if exp_id < 0:
        raise ValueError(f"--exp-id must be >= 0 (0: the next free id), got {exp_id}")
    if exp_id == 0:
        return reserve_run_folder(log_path, env)
    run = os.path.join(log_path, f"{env}_{exp_id}")
    if os.path.exists(run):
        if not force:
            free = get_latest_run_id(log_path, env) + 1
            raise FileExistsError(f"{run} exists: --force replaces it, --exp-id 0 takes the next free id ({free})")
        shutil.rmtree(run)
    os.makedirs(run)
    return run


def load_from_hub(argv: list[str] | None = None) -> str:
    """Run ``python -m bepal_zoo.load_from_hub`` with ``argv``; returns the run folder."""
    args = parse_command_line(build_parser, argv)
    repo = repo_id(args.organization, args.algo, args.env, args.repo_name)
    print(f"Downloading {repo}")
    snapshot = download(repo, args)
    files = repo_files(snapshot)
    if f"{args.env}.zip" not in files:
        models = [name for name in files if name.endswith(".zip")]
        raise FileNotFoundError(
            f"{repo} has no {args.env}.zip, so it is no bepal_zoo run of {args.env}; its models: {', '.join(models) or 'none'}"
        )
    sources = {name: cached_file(snapshot, name) for name in files}  # all checked before anything is copied
    run = run_folder(args.folder, args.algo, args.env, args.exp_id, args.force)
    for name, source in sources.items():
        target = os.path.join(run, *name.split("/"))
        os.makedirs(os.path.dirname(target), exist_ok=True)
        shutil.copyfile(source, target)
    enjoy = f"python -m bepal_zoo.enjoy --algo {args.algo} --env {args.env} -f {shlex.quote(args.folder)}"
    print(f"Saved {repo} to {run}: {', '.join(files)}")
    print(f"Play it: {enjoy} --exp-id {run.rsplit('_', 1)[1]}")
    return run


if __name__ == "__main__":
    run_command(load_from_hub)
