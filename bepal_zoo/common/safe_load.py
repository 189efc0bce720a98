"""Loading a saved model without unpickling anything from it.

SB3 stores a model's settings in the zip's ``data`` member as JSON; what JSON cannot hold (the policy class,
the spaces, schedules, a ``policy_kwargs`` holding an optimizer class, ...) it stores as base64 cloudpickle,
and ``load`` unpickles it: a crafted zip runs any code it likes. SB3 skips every key given in
``custom_objects``, and the weights are read with ``torch.load(weights_only=True)``. So :func:`safe_custom_objects`
rebuilds every pickled key from the plain fields SB3 writes beside the pickle (a space's shape, dtype and
bounds, the policy's class name, the repr of each ``policy_kwargs`` item) and hands them in as
``custom_objects``; a pickled key it does not know is an error naming the key, not a guess.

A schedule that was a function (a ``learning_rate`` or ``teacher_prob`` given as a callable) cannot be
rebuilt from plain data: it loads as 0 with a warning (playing a model does not use it; ``train -i`` passes the
YAML's again); pass it to ``BEPAL.load`` to train the model further.
"""

from __future__ import annotations

import ast
import collections
import io
import json
import os
import re
import warnings
import zipfile
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces

OPTIMIZERS: dict[str, type[th.optim.Optimizer]] = {"Adam": th.optim.Adam, "RMSprop": th.optim.RMSprop, "SGD": th.optim.SGD}
#: keys SB3 recreates when a loaded model trains (their saved values are never used)
RESET_ON_LEARN = ("ep_info_buffer", "ep_success_buffer", "lr_schedule")
#: keys that may hold a schedule function: its starting value stands in for it
SCHEDULES = ("learning_rate", "teacher_prob", "imitation_coef", "clip_range", "clip_range_vf")


#: the most a model zip's members may unpack to: its settings (kilobytes in every zoo model) and the rest
#: (weights and optimizer state: megabytes), checked before anything is read, so a crafted zip cannot
#: make a load allocate gigabytes
MAX_DATA_BYTES = 16 * 2**20
MAX_MEMBER_BYTES = 2**30


def _read_checked(archive: zipfile.ZipFile, name: str) -> dict[str, Any]:
    for item in archive.infolist():
        limit = MAX_DATA_BYTES if item.filename == "data" else MAX_MEMBER_BYTES
        if item.file_size > limit:
            raise ValueError(
                f"{name}: its member {item.filename!r} unpacks to {item.file_size:,} bytes, over the {limit:,} a model may "
                "hold; not a model this code saved"
            )
    if "data" not in archive.namelist():
        raise ValueError(f"{name}: no 'data' member; not a model saved by BEPAL.save")
    for item in archive.infolist():  # a header that understates a size fails its CRC check here, in 1 MiB steps
        with archive.open(item) as member:  # (archive.read would inflate the whole member at once first)
            while member.read(2**20):
                pass
    try:
        data = json.loads(archive.read("data"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{name}: its 'data' member is not JSON ({error}); not a model saved by BEPAL.save") from None
    if not isinstance(data, dict):
        raise ValueError(f"{name}: its 'data' member is a JSON {type(data).__name__}, not the mapping BEPAL.save writes")
    return data


def read_data(path_or_file: Any) -> tuple[dict[str, Any], Any]:
    """The zip's ``data`` JSON, and what to hand SB3's ``load`` (a file object is read once and replayed)."""
    if hasattr(path_or_file, "read"):
        raw = path_or_file.read()
        try:
            with zipfile.ZipFile(io.BytesIO(raw)) as archive:
                return _read_checked(archive, "the model file"), io.BytesIO(raw)
        except zipfile.BadZipFile as error:
            raise ValueError(f"the model file is not a zip file ({error}); was it cut short?") from None
    path = str(path_or_file)
    if not path.endswith(".zip") and os.path.isfile(f"{path}.zip"):  # SB3 adds the suffix too
        path = f"{path}.zip"
    try:
        with zipfile.ZipFile(path) as archive:
            return _read_checked(archive, path), path
    except zipfile.BadZipFile as error:
        raise ValueError(f"{path} is not a zip file ({error}); was it cut short? Load another checkpoint") from None


def safe_custom_objects(data: dict[str, Any], policies: dict[str, type]) -> dict[str, Any]:
    """A replacement for every pickled key of ``data``, rebuilt from its plain fields.

    :param policies: the policy classes a model may hold, by name (an algorithm's ``policy_aliases``)
    """
    objects: dict[str, Any] = {}
    for key, item in data.items():
        if not (isinstance(item, dict) and ":serialized:" in item):
            continue
        if key == "policy_class":
            objects[key] = _policy_class(item, policies)
        elif key in ("observation_space", "action_space"):
            objects[key] = _space(key, item)
        elif key == "policy_kwargs":
            objects[key] = _policy_kwargs(item)
        elif key in RESET_ON_LEARN:
            objects[key] = collections.deque(maxlen=int(data.get("_stats_window_size", 100)))
            if key == "lr_schedule":
                objects[key] = None
        elif key in SCHEDULES:
            objects[key] = _schedule_start(key, data)
        else:
            raise ValueError(
                f"The model's {key!r} is stored as a pickle, which loading does not run; pass "
                f"custom_objects={{{key!r}: ...}} to BEPAL.load to supply it"
            )
    return objects


def _policy_class(item: dict[str, Any], policies: dict[str, type]) -> type:
    match = re.search(r"<function (\w+)\.__init__", str(item.get("__init__", "")))
    name = match.group(1) if match else None
    if name not in policies:
        raise ValueError(f"The model's policy class {name!r} is not one of {', '.join(policies)}")
    return policies[name]


def _array(text: str, shape: tuple[int, ...], dtype: Any) -> np.ndarray:
    """A numpy repr back to an array; a summarised one ("...") only if every value shown is the same."""
    tokens = re.findall(r"-?inf|-?nan|[-+]?\d+\.?\d*(?:[eE][-+]?\d+)?|True|False", text)
    values = [{"True": 1, "False": 0}.get(t, t) for t in tokens]
    array = np.asarray(values, dtype=np.float64)
    if array.size == int(np.prod(shape)):
        return array.reshape(shape).astype(dtype)
    if "..." in text and array.size and (array == array[0]).all():
        return np.full(shape, array[0], dtype=dtype)
    raise ValueError(f"Cannot read the model's space bounds from {text[:60]!r}")


def _space(key: str, item: dict[str, Any]) -> spaces.Space:
    kind = str(item.get(":type:", ""))
    shape = tuple(int(n) for n in re.findall(r"\d+", str(item.get("_shape", ""))))
    dtype = np.dtype(str(item.get("dtype", "float32")))
    if kind.endswith("Box'>"):
        low, high = _array(str(item["low"]), shape, dtype), _array(str(item["high"]), shape, dtype)
        return spaces.Box(low=low, high=high, shape=shape, dtype=dtype)  # type: ignore[arg-type]
    if kind.endswith("MultiDiscrete'>"):
        nvec = _array(str(item["nvec"]), shape, np.int64)
        start = _array(str(item.get("start", "[0]")), shape, np.int64) if "start" in item else None
        return spaces.MultiDiscrete(nvec, dtype=dtype, start=start)  # type: ignore[arg-type]
    if kind.endswith("Discrete'>"):
        return spaces.Discrete(int(item["n"]), start=int(item.get("start", 0)))
    raise ValueError(f"The model's {key} is a {kind}, which loading cannot rebuild without unpickling")


def _policy_kwargs(item: dict[str, Any]) -> dict[str, Any]:
    kwargs: dict[str, Any] = {}
    for name, text in item.items():
        if name.startswith(":"):
            continue
        if name == "optimizer_class":
            match = re.search(r"\.(\w+)'>", str(text))
            if not match or match.group(1) not in OPTIMIZERS:
                raise ValueError(f"The model's optimizer_class {text!r} is not one of {', '.join(OPTIMIZERS)}")
            kwargs[name] = OPTIMIZERS[match.group(1)]
        else:
            try:
                kwargs[name] = ast.literal_eval(str(text))  # numbers, strings, booleans, dicts and lists of them
            except (ValueError, SyntaxError) as error:
                raise ValueError(f"The model's policy_kwargs[{name!r}] = {text!r} is not plain data") from error
    return kwargs


def _schedule_start(key: str, data: dict[str, Any]) -> float:
    """A constant schedule's value; a function cannot be rebuilt: 0, with a warning to pass it again."""
    if key == "learning_rate" and isinstance(data.get("lr_schedule"), dict):
        match = re.search(r"val=([-+0-9.eE]+)", str(data["lr_schedule"].get("value_schedule", "")))
        if match:
            return float(match.group(1))
    warnings.warn(
        f"The model's {key} was a schedule, which cannot be rebuilt without unpickling: it loads as 0; pass "
        f"{key}=... to BEPAL.load to train the model further",
        stacklevel=4,
    )
    return 0.0
