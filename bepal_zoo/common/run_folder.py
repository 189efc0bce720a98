"""Resumable run folders: atomic saves, the latest checkpoint, the run's record of settings and code.

``python -m bepal_zoo.train ... --run-folder DIR`` trains into ``DIR``; called again on the same folder it
continues from the newest ``rl_model_<steps>_steps.zip``, keeping ``evaluations.npz`` and ``progress.csv``
up to that step, so a run killed at any moment (``kill -9``, a machine that goes away) loses only the steps
since its last checkpoint and keeps one continuous curve. Every file is written to a temporary name and
renamed (``os.replace`` is atomic on POSIX), so a kill never leaves a truncated file under a final name.

The folder records what it was started with (``<env>/config.yml``: the hyperparameters; ``code.yml``: a
fingerprint of the modules that shape learning) and refuses to continue if either changed, naming what.
``status.json`` holds the run's progress (steps, env-steps/s, finished), for ``bepal_zoo.campaign``.
"""

from __future__ import annotations

import contextlib
import errno
import csv
import fcntl
import io
import json
import os
import re
import tempfile
import time
import zipfile
from collections.abc import Iterator
from typing import IO, Any

import numpy as np
import yaml
from stable_baselines3.common.logger import CSVOutputFormat

from bepal_zoo.common.learning_code import same_learning
from bepal_zoo.common.yaml_files import read_yaml_mapping

CHECKPOINT_PATTERN = re.compile(r"rl_model_(\d+)_steps\.zip")
STATUS_FILE, CODE_FILE, LOCK_FILE = "status.json", "code.yml", ".lock"


# ----------------------------------------------------------------------------------------- atomic writes
@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held back while the block writes files that must agree (an evaluation and its best
    model): their handlers run as the block ends. (Handlers swapped, not a signal mask: a mask holds only the
    main thread's signals, and torch's threads would take them.) A no-op off the main thread."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous: dict[int, Any] = {
        s: signal.signal(s, lambda signum, _frame: pending.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if pending:
            handler = previous[pending[0]]
            if callable(handler):
                handler(pending[0], None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), pending[0])


@contextlib.contextmanager
def atomic_open(path: str, mode: str = "wb") -> Iterator[IO[Any]]:
    """A file object whose content appears under ``path`` only once it is complete (temp file + rename)."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as file:
            yield file
            file.flush()
            os.fsync(file.fileno())
        os.replace(tmp, path)
    except BaseException as error:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        if isinstance(error, OSError) and error.filename is None:
            error.filename = path  # a failed write names no file (a full disk): name the one it was for
        raise


def atomic_save_model(model: Any, path: str) -> str:
    """``model.save`` to ``path`` (``.zip`` added as SB3 does) through a temporary file; returns the path."""
    path = path if path.endswith(".zip") else f"{path}.zip"
    buffer = io.BytesIO()
    model.save(buffer)
    with atomic_open(path) as file:
        file.write(buffer.getvalue())
    return path


def compact_model(source: str, target: str) -> None:
    """Copy a saved model without its optimizer state (two thirds of the file): it plays and evaluates the
    same; training it further starts the optimizer afresh."""
    with zipfile.ZipFile(source) as zin, atomic_open(target) as file, zipfile.ZipFile(file, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename != "policy.optimizer.pth":
                zout.writestr(item, zin.read(item.filename))


def atomic_copy(source: str, target: str) -> None:
    """Copy ``source`` to ``target`` through a temporary file (a kill leaves the old ``target`` or the new one)."""
    with open(source, "rb") as file_in, atomic_open(target) as file_out:
        file_out.write(file_in.read())


def atomic_savez(path: str, **arrays: np.ndarray) -> None:
    with atomic_open(path) as file:
        np.savez(file, **arrays)  # type: ignore[arg-type]


def write_status(folder: str, **status: Any) -> None:
    with atomic_open(os.path.join(folder, STATUS_FILE), "w") as file:
        json.dump(status, file, indent=1)


def read_status(folder: str) -> dict[str, Any]:
    try:
        with open(os.path.join(folder, STATUS_FILE)) as file:
            return dict(json.load(file))
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


# ------------------------------------------------------------------------------------------ checkpoints
def checkpoints(folder: str) -> list[tuple[int, str]]:
    """``(steps, path)`` of every ``rl_model_<steps>_steps.zip`` in ``folder``, oldest first."""
    if not os.path.isdir(folder):
        return []
    found = [
        (int(m.group(1)), os.path.join(folder, name))
        for name in os.listdir(folder)
        if (m := CHECKPOINT_PATTERN.fullmatch(name))
    ]
    return sorted(found)


def latest_checkpoint(folder: str) -> tuple[int, str] | None:
    found = checkpoints(folder)
    return found[-1] if found else None


BEST_MODEL = "best_model.zip"


def best_snapshot(checkpoint: str) -> str:
    """Where the best model as of ``checkpoint`` (``rl_model_<steps>_steps.zip``) is kept beside it."""
    return checkpoint.removesuffix(".zip") + ".best.zip"


def snapshot_best(folder: str, checkpoint: str) -> None:
    """Keep the folder's ``best_model.zip`` as it is at ``checkpoint``, so a resume from that checkpoint can
    put it back (a hard link: no copy until the best model is replaced; a copy where links are not allowed)."""
    best = os.path.join(folder, BEST_MODEL)
    if not os.path.isfile(best):
        return
    target = best_snapshot(checkpoint)
    with contextlib.suppress(FileNotFoundError):
        os.remove(target)
    try:
        os.link(best, target)
    except OSError:
        atomic_copy(best, target)


def roll_back_best(folder: str, checkpoint: tuple[int, str]) -> str | None:
    """Put back the best model as it was at ``checkpoint`` (``(steps, path)``: the evaluations are cut back to
    it, so a best model saved after it would be one whose score the run no longer records); returns what was
    done, if anything."""
    steps, path = checkpoint
    best, snapshot = os.path.join(folder, BEST_MODEL), best_snapshot(path)
    if os.path.isfile(snapshot):
        atomic_copy(snapshot, best)
        return None
    if os.path.isfile(best) and model_timesteps(best) > steps:
        os.remove(best)  # saved after the checkpoint, with nothing of the checkpoint's time to put back
        return f"{BEST_MODEL} was saved after the checkpoint the run continues from: removed"
    return None


def model_timesteps(path: str) -> int:
    """The env-steps a saved model had trained (its ``num_timesteps``), read without loading it."""
    with zipfile.ZipFile(path) as archive:
        return int(json.loads(archive.read("data")).get("num_timesteps", 0))


def readable_checkpoint(folder: str) -> tuple[tuple[int, str] | None, list[str]]:
    """The newest checkpoint of ``folder`` that is a whole zip file, and the damaged newer ones (renamed
    ``*.damaged`` so they are not tried again; a copy cut short by a full disk or a lost node, say)."""
    damaged: list[str] = []
    for steps, path in reversed(checkpoints(folder)):
        try:
            with zipfile.ZipFile(path) as archive:
                if archive.testzip() is None and "data" in archive.namelist() and _weights_load(archive):
                    return (steps, path), damaged
        except (zipfile.BadZipFile, OSError, EOFError):
            pass
        os.replace(path, path + ".damaged")
        damaged.append(os.path.basename(path))
    return None, damaged


def _weights_load(archive: zipfile.ZipFile) -> bool:
    """Whether the checkpoint's policy weights load as plain tensors (``torch.load(weights_only=True)``, as
    ``BEPAL.load`` reads them): a pickle there is refused by loading, so the checkpoint cannot be resumed."""
    import pickle

    import torch as th

    if "policy.pth" not in archive.namelist():
        return False
    try:
        th.load(io.BytesIO(archive.read("policy.pth")), map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError):
        return False
    return True


def load_evaluations(folder: str, until: int | None = None) -> dict[str, list[Any]]:
    """``evaluations.npz`` of ``folder`` as :class:`TeamEvalCallback` history lists, cut to steps <= ``until``."""
    path = os.path.join(folder, "evaluations.npz")
    if not os.path.isfile(path):
        return {"timesteps": []}
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
        if "timesteps" not in arrays:
            raise ValueError("it has no 'timesteps' array")
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
        reason = "it holds Python objects, which are not read" if "pickled" in str(error) else str(error).splitlines()[0]
        raise ValueError(
            f"{path} cannot be read ({reason}): restore it, or move it away to start the run's curve anew"
        ) from None
    keep = arrays["timesteps"] <= (np.inf if until is None else until)
    names = {"results": "r", "ep_lengths": "l"}
    return {names.get(key, key): list(values[keep]) for key, values in arrays.items()}


def truncate_progress(path: str, until: int) -> None:
    """Drop the rows of ``progress.csv`` logged after step ``until`` (they belong to the lost steps)."""
    if not os.path.isfile(path):
        return
    with open(path, newline="") as file:
        rows = list(csv.reader(file))
    if not rows:
        return
    header, body = rows[0], rows[1:]
    column = header.index("time/total_timesteps") if "time/total_timesteps" in header else None
    body = [row for row in body if len(row) == len(header)]  # a row cut short when the run was killed: its step is lost
    if column is not None:
        body = [row for row in body if row[column] == "" or _step_of(row[column]) <= until]
    with atomic_open(path, "w") as file:
        csv.writer(file, lineterminator="\n").writerows([header, *body])


def _step_of(text: str) -> float:
    """A logged step count; a garbled one counts as after every checkpoint (its row is dropped)."""
    try:
        return float(text)
    except ValueError:
        return float("inf")


class AppendingCSVOutputFormat(CSVOutputFormat):
    """SB3's CSV log, continued: rows are appended to an existing file under its header."""

    def __init__(self, filename: str) -> None:
        if not os.path.isfile(filename) or os.path.getsize(filename) == 0:
            super().__init__(filename)
            return
        self.file = open(filename, "r+")
        self.keys = self.file.readline().rstrip("\n").split(",")
        self.file.seek(0, os.SEEK_END)
        self.separator, self.quotechar = ",", '"'


# ------------------------------------------------------------------------------------- what was started
def differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    """Human-readable differences between two nested mappings: ``key: old -> new``."""
    out = []
    for key in sorted(set(old) | set(new), key=str):
        a, b = old.get(key, "<absent>"), new.get(key, "<absent>")
        if isinstance(a, dict) and isinstance(b, dict):
            out += differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}: {a!r} -> {b!r}")
    return out


def check_unchanged(
    folder: str, config_path: str, config: dict[str, Any], code: dict[str, str], may_change: tuple[str, ...] = ("n_timesteps",)
) -> None:
    """Raise if the run in ``folder`` was started with other settings (``config``) or learning ``code``.

    :param may_change: settings a continued run may change (its length: a finished run can be extended)
    """
    problems = []
    if os.path.isfile(config_path):
        old = {k: v for k, v in read_yaml_mapping(config_path, "the run's settings").items() if k not in may_change}
        problems += [f"setting {d}" for d in differences(old, {k: v for k, v in config.items() if k not in may_change})]
    code_path = os.path.join(folder, CODE_FILE)
    if os.path.isfile(code_path):
        old_code = read_yaml_mapping(code_path, "the run's code record")
        # a module that no longer counts as learning code (or was merged away) is not compared
        changed = [name for name in sorted(code) if not same_learning(name, old_code.get(name), code[name])]
        problems += [f"code {name} changed" for name in changed]
    if problems:
        raise ValueError(f"Run {folder} was started otherwise; refusing to continue it: {'; '.join(problems)}")


def save_code_fingerprint(folder: str, code: dict[str, str]) -> None:
    with atomic_open(os.path.join(folder, CODE_FILE), "w") as file:
        yaml.safe_dump(code, file)


#: what writing to a folder that cannot take a file fails with: read-only, full, not ours, over quota, locked
#: (``chattr +i``), or a file where the folder should be (a file given as -f or --run-folder)
UNWRITABLE = (errno.EROFS, errno.ENOSPC, errno.EACCES, errno.EDQUOT, errno.EPERM, errno.ENOTDIR, errno.EEXIST, errno.EISDIR)


def unwritable(error: BaseException) -> str | None:
    """The one line for ``error`` where a folder could not take a file (see :data:`UNWRITABLE`), else None.
    Every file of a run is written whole or not at all (:func:`atomic_open`), so what is there stays usable."""
    if not isinstance(error, OSError) or error.errno not in UNWRITABLE:
        return None
    where = f" {error.filename}" if error.filename else ""
    return (
        f"cannot write{where}: {error.strerror}; what was written before is whole (a run continues from its"
        " last checkpoint): free space or choose a folder that can be written, then run the command again"
    )


def error_line(error: ValueError | OSError) -> str | None:
    """A command's one error line for ``error``: a bad setting, a missing file or an OSError the code raised
    with its own message (no errno: a folder that is not empty, a Hub that cannot be reached) as it reads, a
    folder that cannot take a file as :func:`unwritable` words it; None for any other OSError (a fault: let it
    raise)."""
    if isinstance(error, (ValueError, FileNotFoundError)) or (isinstance(error, OSError) and error.errno is None):
        return str(error)
    return unwritable(error)


def model_env(path: str) -> str | None:
    """The env id a model file of a run folder was trained on: ``<env>.zip`` (a final model) or, for a
    checkpoint, the run's ``<env>/config.yml`` beside it; None where neither tells."""
    from bepal_envs import get_spec

    folder, stem = os.path.split(os.path.abspath(path))
    runs = sorted(name for name in os.listdir(folder) if os.path.isfile(os.path.join(folder, name, "config.yml")))
    names = [stem.removesuffix(".zip"), *runs]
    for name in names:
        try:
            get_spec(name)
            return name
        except ValueError:
            continue
    return None


def check_writable(folder: str) -> None:
    """Make ``folder`` and write a file there, or raise the OSError that writing would (before work that
    would be lost at its end: a page's evaluations, a campaign's runs)."""
    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-probe-"):
            pass
    except OSError as error:
        error.filename = folder
        raise


#: the exit status of ``bepal_zoo.train`` when another process holds the run folder's lock (EX_TEMPFAIL):
#: a campaign then reports the run as trained elsewhere, not as failed
LOCKED_EXIT = 75


class RunLocked(RuntimeError):
    """Another process (on this machine, or on another node of a shared filesystem) trains the run."""


@contextlib.contextmanager
def run_lock(folder: str, wait_s: float = 0.0) -> Iterator[None]:
    """Hold ``folder``'s lock while training: a second process on the same run fails (after ``wait_s``, the time
    a status probe (:func:`is_locked`) or a trainer that is just ending may hold it). ``flock`` is honoured
    across the nodes of an NFS mount (Linux emulates it with NFS byte-range locks)."""
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, LOCK_FILE), "w") as file:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                fcntl.flock(file, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise RunLocked(f"Run {folder} is being trained by another process") from None
                time.sleep(0.05)
        yield


def is_locked(folder: str) -> bool:
    """Whether a process holds ``folder``'s lock now (a trainer, here or on another node); probes it without
    creating anything."""
    try:
        fd = os.open(os.path.join(folder, LOCK_FILE), os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # closing the descriptor releases a probe's lock
    return False
