"""Loading a model runs nothing stored in it: pickled settings are rebuilt from plain data."""

import base64
import glob
import json
import os
import pathlib
import zipfile

import cloudpickle
import pytest
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm

from bepal_envs import make_vec_env
from bepal_zoo import BEPAL

ZOO = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bepal-trained-agents")


class Payload:
    """Unpickling this touches a file: what a crafted zip could do with any command."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return pathlib.Path.touch, (pathlib.Path(self.marker),)


def rewrite_data(source, target, edit):
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w") as zout:
        for item in zin.infolist():
            content = zin.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                edit(data)
                content = json.dumps(data).encode()
            zout.writestr(item, content)


def pickled(obj):
    return {":type:": "<class 'object'>", ":serialized:": base64.b64encode(cloudpickle.dumps(obj)).decode()}


@pytest.fixture
def saved(tmp_path):
    kwargs = {
        "hidden_size": 16,
        "gate": False,
        "optimizer_class": th.optim.RMSprop,
        "optimizer_kwargs": {"alpha": 0.97, "eps": 1e-6},
        "comm_kwargs": {"authors_masking": True},
    }
    model = BEPAL(
        "TarMACPolicy",
        make_vec_env("pp", 2, seed=0),
        n_steps=8,
        learning_rate=lambda _: 3e-4,
        policy_kwargs=kwargs,
        aux_coef=0.0,
    )
    path = str(tmp_path / "model.zip")
    model.save(path)
    return path


def test_a_crafted_zip_runs_nothing_and_an_unknown_pickle_is_refused(saved, tmp_path):
    marker = tmp_path / "ran"
    crafted = str(tmp_path / "crafted.zip")

    def poison(data):
        data["observation_space"][":serialized:"] = pickled(Payload(str(marker)))[":serialized:"]
        data["policy_class"][":serialized:"] = pickled(Payload(str(marker)))[":serialized:"]

    rewrite_data(saved, crafted, poison)
    model = BEPAL.load(crafted)
    assert not marker.exists() and type(model.policy).__name__ == "TarMACPolicy"
    assert model.observation_space == BEPAL.load(saved).observation_space

    extra = str(tmp_path / "extra.zip")
    rewrite_data(saved, extra, lambda data: data.update(evil=pickled(Payload(str(marker)))))
    with pytest.raises(ValueError, match="The model's 'evil' is stored as a pickle"):
        BEPAL.load(extra)
    assert not marker.exists()
    BaseAlgorithm.load.__func__(BEPAL, extra)  # SB3's own load would have run it
    assert marker.exists()


def test_settings_come_back_as_saved(saved):
    with pytest.warns(UserWarning, match="learning_rate was a schedule"):
        model = BEPAL.load(saved)
    kwargs = model.policy_kwargs
    assert kwargs["optimizer_class"] is th.optim.RMSprop and kwargs["optimizer_kwargs"] == {"alpha": 0.97, "eps": 1e-6}
    assert kwargs["comm_kwargs"] == {"authors_masking": True} and kwargs["gate"] is False and model.policy.comm.authors_masking
    assert model.learning_rate == 0.0  # a function cannot be rebuilt: it is passed again to train on
    assert BEPAL.load(saved, learning_rate=1e-3).lr_schedule(1.0) == pytest.approx(1e-3)  # what training uses
    assert isinstance(model.policy.optimizer, th.optim.RMSprop)


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(ZOO, "*", "*", "*.zip"))))
def test_every_shipped_agent_loads_safely_as_it_did_before(path):
    safe, trusted = BEPAL.load(path), BaseAlgorithm.load.__func__(BEPAL, path)
    assert type(safe.policy) is type(trusted.policy)
    assert safe.observation_space == trusted.observation_space and safe.action_space == trusted.action_space
    for a, b in zip(safe.policy.state_dict().values(), trusted.policy.state_dict().values(), strict=True):
        assert th.equal(a, b)


def test_a_zip_whose_settings_unpack_to_too_much_is_refused_before_reading(saved, tmp_path):
    """A ``data`` member of 32 MB (16 KB packed) is refused from its header, before anything is unpacked."""
    bomb = str(tmp_path / "bomb.zip")
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as zout, zipfile.ZipFile(saved) as zin:
        for item in zin.infolist():
            content = zin.read(item.filename)
            if item.filename == "data":
                content = content[:-1] + b', "padding": "' + b" " * (32 * 2**20) + b'"}'
            zout.writestr(item.filename, content)
    assert os.path.getsize(bomb) < 2**20
    with pytest.raises(ValueError, match=r"its member 'data' unpacks to 33,5\d\d,\d\d\d bytes, over the 16,777,216"):
        BEPAL.load(bomb)


def test_a_model_file_cut_short_is_one_line_naming_it(saved, tmp_path):
    cut = tmp_path / "cut.zip"
    cut.write_bytes(open(saved, "rb").read()[:500])
    with pytest.raises(ValueError, match=r"cut.zip is not a zip file .*was it cut short"):
        BEPAL.load(str(cut))
