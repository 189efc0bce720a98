"""bepal_zoo.push_to_hub and bepal_zoo.load_from_hub on a tiny real run, against a local stand-in of the Hub.

No test reaches the network: huggingface_hub runs in offline mode, which refuses every request. Pushes write the
repo to a folder (``--local-repo``) or go to recording stand-ins of ``HfApi.create_repo`` / ``upload_folder``;
downloads run the real ``snapshot_download`` on a Hugging Face cache built from the pushed folder.
"""

import hashlib
import os
import shutil
import types
from pathlib import Path

import numpy as np
import pytest
import torch as th

pytest.importorskip("huggingface_hub", reason="the Hub commands need huggingface_hub: pip install -e '.[hub]'")

from huggingface_hub import HfApi, ModelCard, constants
from huggingface_hub.errors import HfHubHTTPError, LocalTokenNotFoundError
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import make_vec_env
from bepal_zoo import BEPAL
from bepal_zoo.common.evaluation import evaluate_team_policy
from bepal_zoo.enjoy import enjoy
from bepal_zoo.runs import run_env_kwargs
from bepal_zoo.load_from_hub import load_from_hub
from bepal_zoo.push_to_hub import push_to_hub
from bepal_zoo.train import train

th.set_num_threads(1)

ORG = "test-org"
RUN_FILES = {"pp.zip", "best_model.zip", "evaluations.npz", "progress.csv", "pp/config.yml", "pp/args.yml", "pp/command.txt"}


@pytest.fixture(scope="module", autouse=True)
def offline():
    """huggingface_hub refuses every request (``HF_HUB_OFFLINE=1``), so a test that would reach the Hub fails."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(constants, "HF_HUB_OFFLINE", True)
        assert constants.is_offline_mode()  # what huggingface_hub's request hook checks
        yield


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A tiny real run: logs/bepal/pp_1."""
    folder = tmp_path_factory.mktemp("logs")
    argv = ["--algo", "bepal", "--env", "pp", "-n", "640", "--hyperparams", "n_envs:8", "--eval-freq", "320"]
    train([*argv, "--eval-episodes", "4", "--verbose", "0", "--num-threads", "1", "-f", str(folder)])
    return folder


@pytest.fixture(scope="module")
def hub(logs, tmp_path_factory):
    """``test-org/bepal-pp`` pushed with --local-repo (HfApi must stay unused) and in a Hugging Face cache."""
    local = tmp_path_factory.mktemp("local") / "bepal-pp"
    with pytest.MonkeyPatch.context() as patch:
        for name in ("create_repo", "upload_folder"):
            patch.setattr(HfApi, name, lambda *args, **kwargs: pytest.fail("--local-repo uploaded"))
        argv = ["--algo", "bepal", "--env", "pp", "-f", str(logs), "-orga", ORG, "--local-repo", str(local)]
        assert push_to_hub([*argv, "--n-episodes", "4"]) == str(local)
    cache = tmp_path_factory.mktemp("hf-cache")
    commit = cache_repo(local, cache, f"{ORG}/bepal-pp")
    return types.SimpleNamespace(local=local, cache=cache, commit=commit)


def tree(folder):
    """``{relative path: bytes}`` of the files under ``folder``."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def cache_repo(folder, cache, repo):
    """Lay out ``folder`` as ``snapshot_download`` leaves a download in ``cache``: content-addressed blobs, a
    snapshot of links to them and ``refs/main`` naming the snapshot's commit."""
    storage = cache / f"models--{repo.replace('/', '--')}"
    files = tree(folder)
    commit = hashlib.sha1(b"".join(files.values())).hexdigest()
    for name, data in files.items():
        blob = storage / "blobs" / hashlib.sha256(data).hexdigest()
        blob.parent.mkdir(parents=True, exist_ok=True)
        blob.write_bytes(data)
        link = storage / "snapshots" / commit / name
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(os.path.relpath(blob, link.parent))
    (storage / "refs").mkdir()
    (storage / "refs" / "main").write_text(commit)
    return commit


def evaluation(run, n_episodes=4):
    """The final model's episodes as push_to_hub plays them for the card (seed 0, one game per episode)."""
    model = BEPAL.load(os.path.join(run, "pp.zip"), device="cpu")
    set_random_seed(0)
    env = make_vec_env("pp", n_episodes, seed=0, **run_env_kwargs(str(run), "pp"))
    return evaluate_team_policy(model.policy, env, n_episodes)


def test_push_writes_the_run_and_a_model_card(logs, hub):
    run = logs / "bepal" / "pp_1"
    files = tree(hub.local)
    assert set(files) == {"README.md", *RUN_FILES}
    assert all(files[name] == (run / name).read_bytes() for name in RUN_FILES)
    card = ModelCard.load(hub.local / "README.md")
    assert card.data.library_name == "bepal_zoo" and {"reinforcement-learning", "bepal", "pp"} <= set(card.data.tags)
    (result,) = card.data.eval_results
    values = evaluation(run)["steps_to_capture"]
    assert (result.dataset_name, result.metric_type) == ("pp", "steps_to_capture")
    assert result.metric_value == f"{values.mean():.2f} +/- {values.std():.2f}"
    assert f"| **steps_to_capture** (score, lower is better) | **{values.mean():.3f} ± {values.std():.3f}** |" in card.text
    assert (run / "pp" / "command.txt").read_text().strip() in card.text
    assert f"python -m bepal_zoo.load_from_hub --algo bepal --env pp -orga {ORG} -f logs" in card.text
    assert f'hf_hub_download("{ORG}/bepal-pp", "pp.zip")' in card.text
    assert "n_timesteps: 640" in card.text and "for 640 env-steps" in card.text


def test_load_from_hub_makes_a_run_folder_that_enjoy_plays(logs, hub, tmp_path, capsys):
    zoo = tmp_path / "zoo"
    argv = ["--algo", "bepal", "--env", "pp", "-orga", ORG, "-f", str(zoo), "--cache-dir", str(hub.cache)]
    run = load_from_hub(argv)  # offline: snapshot_download falls back to the cache
    assert run == str(zoo / "bepal" / "pp_1")
    assert f"enjoy --algo bepal --env pp -f {zoo} --exp-id 1" in capsys.readouterr().out
    trained = tree(logs / "bepal" / "pp_1")
    assert tree(zoo / "bepal" / "pp_1") == {name: trained[name] for name in RUN_FILES}
    assert not any(p.is_symlink() for p in (zoo / "bepal" / "pp_1").rglob("*"))  # copies, not links into the cache
    play = ["--algo", "bepal", "--env", "pp", "--n-episodes", "4", "--n-envs", "4", "--no-render"]
    played, original = enjoy([*play, "-f", str(zoo)]), enjoy([*play, "-f", str(logs)])
    assert set(played) == {"r", "l", "success", "steps_to_capture"}
    assert all(np.array_equal(played[key], original[key]) for key in original)  # the same model on the same games
    assert load_from_hub([*argv, "--local-files-only", "--revision", hub.commit]) == str(zoo / "bepal" / "pp_2")
    with pytest.raises(FileExistsError, match=r"--force replaces it, --exp-id 0 takes the next free id \(3\)"):
        load_from_hub([*argv, "--exp-id", "1"])
    (zoo / "bepal" / "pp_1" / "stale.txt").write_text("from before")
    assert load_from_hub([*argv, "--exp-id", "1", "--force"]) == str(zoo / "bepal" / "pp_1")
    assert not (zoo / "bepal" / "pp_1" / "stale.txt").exists() and (zoo / "bepal" / "pp_1" / "pp.zip").is_file()


def test_push_uploads_with_the_hub_api(logs, tmp_path, monkeypatch):
    repo = f"{ORG}/bepal-pp-tiny"
    argv = ["--algo", "bepal", "--env", "pp", "-f", str(logs), "-orga", ORG, "--repo-name", "bepal-pp-tiny"]
    argv += ["--n-episodes", "1"]
    with pytest.raises(ConnectionError, match=r"Cannot reach the Hub to push .*offline mode.*--local-repo PATH"):
        push_to_hub(argv)  # the real HfApi.create_repo, stopped by huggingface_hub's offline mode
    calls = {}

    def create_repo(self, repo_id, **kwargs):
        calls["create_repo"] = (repo_id, kwargs)
        return f"https://huggingface.co/{repo_id}"

    def upload_folder(self, **kwargs):
        calls["upload_folder"] = {**kwargs, "files": tree(Path(kwargs["folder_path"]))}  # the folder goes afterwards

    monkeypatch.setattr(HfApi, "create_repo", create_repo)
    monkeypatch.setattr(HfApi, "upload_folder", upload_folder)
    url = push_to_hub([*argv, "-m", "a tiny run", "--private"])
    assert url == f"https://huggingface.co/{repo}"
    assert calls["create_repo"] == (repo, {"repo_type": "model", "private": True, "exist_ok": True})
    upload = calls["upload_folder"]
    assert (upload["repo_id"], upload["repo_type"], upload["commit_message"]) == (repo, "model", "a tiny run")
    assert "pp/*" in upload["delete_patterns"] and "*.zip" in upload["delete_patterns"]
    assert set(upload["files"]) == {"README.md", *RUN_FILES}
    assert upload["files"]["pp.zip"] == (logs / "bepal" / "pp_1" / "pp.zip").read_bytes()
    assert b"-orga test-org --repo-name bepal-pp-tiny -f logs" in upload["files"]["README.md"]

    def forbidden(self, repo_id, **kwargs):
        raise HfHubHTTPError("403 Forbidden", response=types.SimpleNamespace(headers={}, request=None, status_code=403))

    monkeypatch.setattr(HfApi, "create_repo", forbidden)
    monkeypatch.setattr(HfApi, "whoami", lambda self: {"name": "alice", "orgs": [{"name": "alice-lab"}]})
    with pytest.raises(PermissionError, match=r"403 Forbidden.*token \(alice\) can write to: alice, alice-lab \(pass"):
        push_to_hub(argv)

    def no_token(self):
        raise LocalTokenNotFoundError("no token")

    monkeypatch.setattr(HfApi, "whoami", no_token)
    with pytest.raises(PermissionError, match=r"no usable token.*hf auth login.*--local-repo PATH"):
        push_to_hub(argv)


def test_errors_name_the_valid_choices(logs, hub, tmp_path, capsys):
    push = ["--algo", "bepal", "-f", str(logs), "--local-repo", str(tmp_path / "repo"), "--n-episodes", "1"]
    with pytest.raises(ValueError, match="Bad -orga 'my/org'"):
        push_to_hub([*push, "--env", "pp", "-orga", "my/org"])
    with pytest.raises(ValueError, match="Bad Hub repo my org/bepal-pp"):
        push_to_hub([*push, "--env", "pp", "-orga", "my org"])
    with pytest.raises(FileNotFoundError, match="bepal has runs on: pp"):
        push_to_hub([*push, "--env", "tj-easy", "-orga", ORG])
    with pytest.raises(FileNotFoundError, match="valid --exp-id: 1"):
        push_to_hub([*push, "--env", "pp", "-orga", ORG, "--exp-id", "4"])
    with pytest.raises(SystemExit):
        push_to_hub([*push, "--env", "ppp", "-orga", ORG])
    assert "pp-moving" in capsys.readouterr().err  # argparse names the env ids
    with pytest.raises(FileExistsError, match="is not empty"):
        push_to_hub([*push[:-2], "--local-repo", str(hub.local), "--env", "pp", "-orga", ORG])

    load = ["-f", str(tmp_path / "zoo"), "--cache-dir", str(hub.cache)]
    cached = rf"Cannot get {ORG}/tarmac-pp .*repos of {ORG} in the cache .*: {ORG}/bepal-pp$"
    for offline_only in ([], ["--local-files-only"]):
        with pytest.raises(FileNotFoundError, match=cached):
            load_from_hub(["--algo", "tarmac", "--env", "pp", "-orga", ORG, *load, *offline_only])
    with pytest.raises(FileNotFoundError, match=r"repos of nobody in the cache .*: none"):
        load_from_hub(["--algo", "bepal", "--env", "pp", "-orga", "nobody", *load])
    with pytest.raises(FileNotFoundError, match=rf"{ORG}/bepal-pp has no pp-moving\.zip.*its models: best_model.zip, pp.zip"):
        load_from_hub(["--algo", "bepal", "--env", "pp-moving", "-orga", ORG, "--repo-name", "bepal-pp", *load])
    with pytest.raises(ValueError, match="Bad Hub repo"):
        load_from_hub(["--algo", "bepal", "--env", "pp", "-orga", "a..b", *load])
    assert not (tmp_path / "zoo").exists()  # a failed download leaves no run folder


def test_a_crafted_cache_whose_links_lead_outside_it_is_refused(hub, tmp_path):
    """A snapshot's files link to its repo's blobs; one that leads elsewhere (a file of this machine) would be
    copied into the run folder: refused, naming it, and nothing is copied."""
    cache = tmp_path / "cache"
    commit = cache_repo(hub.local, cache, f"{ORG}/bepal-pp")
    secret = tmp_path / "secret.txt"
    secret.write_text("not the Hub's")
    link = cache / f"models--{ORG}--bepal-pp" / "snapshots" / commit / "progress.csv"
    link.unlink()
    link.symlink_to(secret)
    zoo = tmp_path / "zoo"
    argv = ["--algo", "bepal", "--env", "pp", "-orga", ORG, "-f", str(zoo), "--cache-dir", str(cache)]
    with pytest.raises(ValueError, match=r"progress.csv of the cached snapshot .* leads to .*secret.txt, outside"):
        load_from_hub(argv)
    assert not (zoo / "bepal").exists() or not any((zoo / "bepal").rglob("*.csv"))


def test_a_cached_snapshot_that_is_itself_a_link_is_refused(hub, tmp_path):
    """The snapshot folder linked elsewhere would carry the repo's cache folder along (its files would all look
    inside it): refused, and nothing is copied."""
    cache = tmp_path / "cache"
    commit = cache_repo(hub.local, cache, f"{ORG}/bepal-pp")
    snapshot = cache / f"models--{ORG}--bepal-pp" / "snapshots" / commit
    elsewhere = tmp_path / "elsewhere"
    shutil.copytree(snapshot, elsewhere)  # the files themselves, outside the cache
    (elsewhere / "progress.csv").write_text("not the Hub's")
    shutil.rmtree(snapshot)
    snapshot.symlink_to(elsewhere, target_is_directory=True)
    zoo = tmp_path / "zoo"
    argv = ["--algo", "bepal", "--env", "pp", "-orga", ORG, "-f", str(zoo), "--cache-dir", str(cache)]
    with pytest.raises(ValueError, match=r"the cached snapshot .* is a link"):
        load_from_hub(argv)
    assert not any(zoo.rglob("*.csv")) if zoo.exists() else True
