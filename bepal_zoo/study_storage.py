"""Where a study lives and who runs its trials: storage URLs and journal files, the ``host:pid`` of a trial's
worker, failing the trials of killed workers, and reading a stored trial's settings (``--trial-id``)."""

from __future__ import annotations

import os
import random
import socket
import time
import warnings
from typing import Any

import optuna
import yaml
from optuna.storages import BaseStorage, JournalStorage, RDBStorage
from optuna.storages.journal import JournalFileBackend

from bepal_zoo.hyperparams_opt import convert_params


def worker_name() -> str:
    """``host:pid`` of this process, stored with each trial it runs."""
    return f"{socket.gethostname()}:{os.getpid()}"


def fail_orphaned_trials(study: optuna.Study) -> list[int]:
    """Mark failed the RUNNING trials of this host whose process is gone (killed); return their numbers.

    A killed worker's trial would otherwise stay RUNNING: forever in a journal file, for the heartbeat's grace
    period in a database. Trials of other hosts are left to their heartbeat.
    """
    host, failed = socket.gethostname(), []
    for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        owner = str(trial.user_attrs.get("worker", ""))
        name, _, pid = owner.rpartition(":")
        if name != host or not pid.isdigit() or _process_alive(int(pid)):
            continue
        # Optuna has no public call to fail another process's trial; its own stale-trial check does this
        study._storage.set_trial_state_values(trial._trial_id, state=optuna.trial.TrialState.FAIL)
        failed.append(trial.number)
    return failed


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


STORAGE_SCHEMES = ("sqlite", "postgresql", "mysql")


def check_storage_url(url: str | None) -> None:
    """Raise a one-line ``ValueError`` for a storage URL no storage would open (before any trial runs)."""
    if url and "://" in url:
        scheme = url.split("://", 1)[0].split("+", 1)[0]  # postgresql+psycopg://...
        if scheme not in STORAGE_SCHEMES:
            raise ValueError(
                f"--storage {url!r}: unknown database {scheme!r}; use {', '.join(s + '://...' for s in STORAGE_SCHEMES)} "
                "or a journal file path"
            )


def make_storage(url: str | None) -> BaseStorage | None:
    """An SQLAlchemy URL (SQLite, PostgreSQL, ...) or a journal file path; None: in memory, with a warning.
    A storage that cannot be opened (no server, a missing folder, a folder as the journal) is one ``ValueError``."""
    from sqlalchemy.exc import SQLAlchemyError

    if not url:
        warnings.warn("No --storage: the study lives in memory and is lost when this process ends", stacklevel=2)
        return None
    try:
        if "://" in url:
            return _rdb_storage(url)
        if os.path.isdir(url):
            raise IsADirectoryError(f"{url} is a folder; a journal storage is a file path")
        return JournalStorage(JournalFileBackend(url))
    except (SQLAlchemyError, OSError) as error:
        reason = str(getattr(error, "orig", None) or error).strip().splitlines()[0][:200]
        raise ValueError(f"--storage {url!r} cannot be opened: {reason}") from None


def _rdb_storage(url: str, attempts: int = 5) -> RDBStorage:
    """RDBStorage, retried: workers starting together race to create the schema (a unique violation)."""
    from sqlalchemy.exc import SQLAlchemyError

    for attempt in range(attempts):
        try:
            return RDBStorage(url, heartbeat_interval=60, grace_period=120)
        except SQLAlchemyError:
            if attempt == attempts - 1:
                raise
            time.sleep(0.5 + random.random() * (attempt + 1))
    raise AssertionError("unreachable")


def trial_hyperparams(storage: str, study_name: str, trial_id: int) -> dict[str, Any]:
    """The converted settings of trial ``trial_id`` of a stored study (``--trial-id``)."""
    try:
        study = optuna.load_study(study_name=study_name, storage=make_storage(storage) or storage)
    except KeyError:  # Optuna: "Record does not exist."
        raise ValueError(f"--study-name {study_name!r}: no such study in --storage {storage}") from None
    matches = [t for t in study.trials if t.number == trial_id]
    if not matches:
        raise ValueError(f"Study {study_name!r} has no trial {trial_id}; it has 0..{len(study.trials) - 1}")
    trial = matches[0]
    return yaml.safe_load(trial.user_attrs.get("hyperparams", "{}")) or convert_params(trial.params)
