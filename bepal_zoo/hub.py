"""Hugging Face Hub plumbing shared by ``bepal_zoo.push_to_hub`` and ``bepal_zoo.load_from_hub``.

A model repo ``<org>/<algo>-<env>`` holds one run folder's files in the run-folder layout (``<env>.zip``,
``best_model.zip``, ``evaluations.npz``, ``progress.csv``, ``<env>/config.yml``, ``<env>/args.yml``,
``<env>/command.txt``) and a generated ``README.md`` model card.
"""

from __future__ import annotations

import os

from bepal_zoo.common.extras import missing_extra

try:
    import httpx2  # huggingface_hub's HTTP client
    from huggingface_hub import EvalResult, HfApi, ModelCardData, constants, snapshot_download
    from huggingface_hub.errors import (
        HFValidationError,
        HfHubHTTPError,
        LocalEntryNotFoundError,
        OfflineModeIsEnabled,
        RepositoryNotFoundError,
        RevisionNotFoundError,
    )
    from huggingface_hub.utils import validate_repo_id
except ImportError as error:
    raise missing_extra("the Hub", "hub", error) from None

__all__ = [
    "NETWORK_ERRORS",
    "EvalResult",
    "HfApi",
    "HfHubHTTPError",
    "LocalEntryNotFoundError",
    "ModelCardData",
    "RepositoryNotFoundError",
    "RevisionNotFoundError",
    "cached_repos",
    "hub_repos",
    "repo_id",
    "run_files",
    "snapshot_download",
]

#: raised when the Hub cannot be reached (``HF_HUB_OFFLINE=1``, no network, a timeout)
NETWORK_ERRORS = (OfflineModeIsEnabled, httpx2.TransportError)

#: the files of a run folder that a repo holds; ``{env}`` is the env id (checkpoints stay local)
RUN_FILES = (
    "{env}.zip",
    "best_model.zip",
    "evaluations.npz",
    "progress.csv",
    "{env}/config.yml",
    "{env}/args.yml",
    "{env}/command.txt",
)


def repo_id(organization: str, algo: str, env_id: str, repo_name: str | None = None) -> str:
    """``<organization>/<repo_name>`` (default name ``<algo>-<env_id>``), or a ValueError saying what is wrong."""
    name = repo_name or f"{algo}-{env_id}"
    if not organization or "/" in organization:
        raise ValueError(f"Bad -orga {organization!r}: a Hub user or organization name such as 'sb3', without '/'")
    try:
        validate_repo_id(f"{organization}/{name}")
    except HFValidationError as error:
        raise ValueError(f"Bad Hub repo {organization}/{name}: {error}") from error
    return f"{organization}/{name}"


def run_files(run: str, env_id: str) -> list[str]:
    """The ``RUN_FILES`` present in the run folder ``run``, as paths relative to it (``/``-separated)."""
    names = [pattern.format(env=env_id) for pattern in RUN_FILES]
    return [name for name in names if os.path.isfile(os.path.join(run, *name.split("/")))]


def cached_repos(organization: str, cache_dir: str | None = None) -> list[str]:
    """The model repos of ``organization`` in the Hugging Face cache (``models--<org>--<name>`` folders)."""
    prefix = f"models--{organization}--"
    cache = cache_dir or constants.HF_HUB_CACHE
    names = os.listdir(cache) if os.path.isdir(cache) else []
    return sorted(f"{organization}/{name[len(prefix) :]}" for name in names if name.startswith(prefix))


def hub_repos(organization: str, cache_dir: str | None = None, local_files_only: bool = False) -> str:
    """The bepal_zoo model repos of ``organization`` on the Hub (at most 100), else (offline or unreachable) those
    in the cache, as a phrase for an error message."""
    if not (local_files_only or constants.is_offline_mode()):
        try:
            found = sorted(m.id for m in HfApi().list_models(author=organization, filter="bepal_zoo", limit=100))
            return f"bepal_zoo repos of {organization} on the Hub: {', '.join(found) or 'none'}"
        except Exception:  # it only names an error's choices: any failure falls back to the cache
            pass
    cache = cache_dir or constants.HF_HUB_CACHE
    return f"repos of {organization} in the cache {cache}: {', '.join(cached_repos(organization, cache)) or 'none'}"
