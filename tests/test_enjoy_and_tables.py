"""bepal_zoo.enjoy, bepal_zoo.plots.curves and bepal_zoo.plots.table on tiny real training runs."""

import csv
import importlib.util
import os
import shutil

import numpy as np
import pytest
import torch as th
import yaml
from PIL import Image

from bepal_zoo import runs
from bepal_zoo.common.extras import MissingExtra
from bepal_zoo.enjoy import enjoy
from bepal_zoo.runs import run_env_kwargs
from bepal_zoo.plots import curves, table
from bepal_zoo.plots.logged_curves import align
from bepal_zoo.train import train

th.set_num_threads(1)


# Predator-Prey small enough that untrained teams capture the prey now and then, so steps_to_capture varies
PP = "n_predators: 2, grid_size: 6"
BELIEF_PP = f"belief_grid: true, belief_grid_size: 6, {PP}"


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """bepal/pp_1, pp_2 and tarmac/pp_1, pp_2 (seeds 0, 1; tarmac seed 1 evaluated once more), tarmac/tj-easy_1."""
    folder = str(tmp_path_factory.mktemp("zoo"))
    common = ["--verbose", "0", "--num-threads", "1", "-f", folder, "--save-freq", "320", "--eval-episodes", "4"]
    for algo, env, seed, steps, eval_freq, env_kwargs in [
        ("bepal", "pp", 0, 640, 320, BELIEF_PP),
        ("bepal", "pp", 1, 640, 320, BELIEF_PP),
        ("tarmac", "pp", 0, 640, 320, PP),
        ("tarmac", "pp", 1, 960, 320, PP),
        ("tarmac", "tj-easy", 0, 320, 160, ""),
    ]:
        argv = ["--algo", algo, "--env", env, "--seed", str(seed), "-n", str(steps), "--eval-freq", str(eval_freq)]
        train([*argv, *common, "--hyperparams", "n_envs:8", f"env_kwargs:{{{env_kwargs}}}"])
    return folder


def score(folder, key, last):
    """Mean over the evaluations of a run folder's last ``last`` evaluations, straight from evaluations.npz."""
    data = np.load(os.path.join(folder, "evaluations.npz"))
    return data[key].mean(axis=1)[-last:].mean()


def test_enjoy_plays_the_latest_run_and_reports_metrics(root, capsys):
    results = enjoy(["--algo", "bepal", "--env", "pp", "-f", root, "--n-episodes", "3"])
    out = capsys.readouterr().out
    assert os.path.join(root, "bepal", "pp_2", "pp.zip") in out  # --exp-id 0: the latest run
    assert set(results) == {"r", "l", "success", "steps_to_capture"} and all(len(v) == 3 for v in results.values())
    assert "episode 1  t=0" in out and "episode 3 done" in out  # one game: the ANSI picture at every step
    values = results["steps_to_capture"]
    assert f"steps_to_capture  {values.mean():10.3f} ± {values.std():.3f}" in out
    batched = enjoy(["--algo", "tarmac", "--env", "pp", "-f", root, "--n-envs", "4", "--n-episodes", "6", "--exp-id", "1"])
    out = capsys.readouterr().out
    assert len(batched["r"]) == 6 and "t=0" not in out and "6 episodes" in out  # several games: metrics only


def test_enjoy_makes_the_env_of_the_run(root, tmp_path):
    run = tmp_path / "bepal" / "pp_1"
    shutil.copytree(os.path.join(root, "bepal", "pp_1"), run)
    config = yaml.safe_load((run / "pp" / "config.yml").read_text())
    config["env_kwargs"] = {**config["env_kwargs"], "max_steps": 10, "n_workers": 4}  # pp has no n_workers field
    (run / "pp" / "config.yml").write_text(yaml.safe_dump(config))
    expected = {"belief_grid": True, "belief_grid_size": 6, "n_predators": 2, "grid_size": 6, "max_steps": 10}
    assert run_env_kwargs(str(run), "pp") == expected
    results = enjoy(["--algo", "bepal", "--env", "pp", "-f", str(tmp_path), "--n-episodes", "4", "--no-render"])
    assert results["l"].max() == 10


def test_enjoy_loads_the_best_model_and_checkpoints(root, monkeypatch):
    loaded, load_model = [], runs.load_model

    def recorder(path, *args, **kwargs):
        model = load_model(path, *args, **kwargs)
        loaded.append((os.path.relpath(path, root), model.num_timesteps))
        return model

    monkeypatch.setattr(runs, "load_model", recorder)
    argv = ["--algo", "tarmac", "--env", "pp", "-f", root, "--n-episodes", "1", "--no-render"]
    enjoy([*argv, "--load-best"])
    enjoy([*argv, "--load-checkpoint", "320"])
    enjoy([*argv, "--exp-id", "1"])
    monkeypatch.undo()
    assert loaded[0][0] == os.path.join("tarmac", "pp_2", "best_model.zip")
    assert loaded[1] == (os.path.join("tarmac", "pp_2", "rl_model_320_steps.zip"), 320)
    assert loaded[2] == (os.path.join("tarmac", "pp_1", "pp.zip"), 640)


def test_enjoy_errors_name_the_valid_choices(root, tmp_path, monkeypatch, capsys):
    argv = ["--algo", "bepal", "--env", "pp", "-f", root, "--no-render"]
    with pytest.raises(FileNotFoundError, match=r"checkpoints \(--load-checkpoint\): 320, 640"):
        enjoy([*argv, "--load-checkpoint", "100"])
    with pytest.raises(FileNotFoundError, match="valid --exp-id: 1, 2"):
        enjoy([*argv, "--exp-id", "7"])
    with pytest.raises(FileNotFoundError, match="algos with pp runs: bepal, tarmac"):
        enjoy(["--algo", "magic", "--env", "pp", "-f", root])
    monkeypatch.chdir(tmp_path)  # no bepal-trained-agents folder here, nor in the checkout
    monkeypatch.setattr("bepal_zoo.runs.CHECKOUT_ZOO", str(tmp_path / "absent"))
    with pytest.raises(FileNotFoundError, match=r"load_from_hub --algo bepal --env pp .* -f logs"):
        enjoy(["--algo", "bepal", "--env", "pp"])
    with pytest.raises(SystemExit):
        enjoy(["--algo", "bepl", "--env", "pp", "-f", root])
    error = capsys.readouterr().err.splitlines()[-1]
    assert "'bepl'" in error and "bepal" in error  # argparse's invalid choice, with the choices
    video = str(tmp_path / "game.mp4")
    if importlib.util.find_spec("imageio") and importlib.util.find_spec("imageio_ffmpeg"):
        enjoy([*argv, "--n-episodes", "1", "--video", video])
        assert os.path.getsize(video) > 0
    else:
        with pytest.raises(MissingExtra, match=r"--video needs imageio.*bepal_zoo\[video\]"):
            enjoy([*argv, "--video", video])


def test_enjoy_records_a_gif_of_game_0(root, tmp_path, capsys):
    path = str(tmp_path / "game.gif")
    results = enjoy(["--algo", "bepal", "--env", "pp", "-f", root, "--n-episodes", "1", "--no-render", "--gif", path])
    assert f"({int(results['l'][0])} frames of game 0)" in capsys.readouterr().out
    with Image.open(path) as gif:
        assert gif.format == "GIF" and gif.n_frames > 1 and gif.size == (72, 72)  # 6 cells of 12 pixels


def test_curves_align_seeds_and_write_png_and_pdf(root, tmp_path):
    steps, values = align([(np.array([0, 10]), np.array([0.0, 1.0])), (np.array([5, 15]), np.array([2.0, 3.0]))])
    assert steps.tolist() == [5, 10] and np.allclose(values, [[0.5, 1.0], [2.0, 2.5]])  # no extrapolation
    steps, values = align([(np.array([1, 2]), np.array([1.0, 2.0])), (np.array([1, 2, 3]), np.array([3.0, 4.0, 5.0]))])
    assert steps.tolist() == [1, 2] and values.tolist() == [[1.0, 2.0], [3.0, 4.0]]
    out = tmp_path / "fig.png"
    paths = curves.main(["-f", root, "--algos", "bepal", "tarmac", "--envs", "pp", "tj-easy", "-o", str(out)])
    assert paths == [str(out), str(tmp_path / "fig.pdf")]
    assert (tmp_path / "fig.pdf").read_bytes().startswith(b"%PDF")
    with Image.open(out) as png:
        assert png.format == "PNG" and png.size == (1440, 540)  # two panels of 4.8 x 3.6 inches at 150 dpi
    with pytest.raises(FileNotFoundError, match="No evaluated runs"):
        curves.main(["-f", root, "--algos", "magic", "--envs", "pp", "-o", str(out)])


def test_table_holds_the_final_scores_and_improvements(root, tmp_path, capsys):
    out = tmp_path / "table.md"
    text = table.main(["-f", root, "--envs", "pp", "tj-easy", "--last", "1", "-o", str(out)])
    bepal = np.mean([score(os.path.join(root, "bepal", f"pp_{i}"), "steps_to_capture", 1) for i in (1, 2)])
    tarmac = np.mean([score(os.path.join(root, "tarmac", f"pp_{i}"), "steps_to_capture", 1) for i in (1, 2)])
    success = score(os.path.join(root, "tarmac", "tj-easy_1"), "success", 1)
    assert bepal != np.mean([score(os.path.join(root, "bepal", f"pp_{i}"), "steps_to_capture", 2) for i in (1, 2)])
    lines = out.read_text().splitlines()
    assert text in capsys.readouterr().out and out.read_text() == text
    assert lines[0] == "| method | pp: steps_to_capture ↓ | tj-easy: success ↑ |"
    assert lines[2] == f"| BEPAL-Broadcast | {bepal:.3f} | n/a |"
    assert lines[3] == f"| TarMAC | {tarmac:.3f} | {success:.3f} |"
    assert bepal != tarmac and lines[4] == f"| Improvement | {tarmac - bepal:+.3f} | n/a |"  # fewer steps is better
    assert lines[5:8] == ["| BEPAL-GraphComm | n/a | n/a |", "| MAGIC | n/a | n/a |", "| Improvement | n/a | n/a |"]
    rows = list(csv.reader(open(tmp_path / "table.csv", encoding="utf-8")))
    assert rows[0] == ["method", "pp: steps_to_capture ↓", "tj-easy: success ↑"] and len(rows) == 7
    assert float(rows[1][1]) == pytest.approx(bepal, abs=1e-6) and float(rows[2][2]) == pytest.approx(success, abs=1e-6)
    assert float(rows[3][1]) == pytest.approx(tarmac - bepal, abs=1e-6) and rows[3][2] == "n/a"
    # the team return: higher is better, so the improvement changes sign
    text = table.main(["-f", root, "--envs", "pp", "--pairs", "bepal:tarmac", "--key", "r"])
    bepal = np.mean([score(os.path.join(root, "bepal", f"pp_{i}"), "results", 3) for i in (1, 2)])
    tarmac = np.mean([score(os.path.join(root, "tarmac", f"pp_{i}"), "results", 3) for i in (1, 2)])
    assert bepal != tarmac and text.splitlines()[:5] == [
        "| method | pp: r ↑ |",
        "|---|---:|",
        f"| BEPAL-Broadcast | {bepal:.3f} |",
        f"| TarMAC | {tarmac:.3f} |",
        f"| Improvement | {bepal - tarmac:+.3f} |",
    ]


def test_a_model_of_another_env_is_an_error_naming_both_observation_sizes(tmp_path):
    zoo = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bepal-trained-agents")
    run = tmp_path / "bepal" / "tj-easy_1"
    run.mkdir(parents=True)
    shutil.copy(os.path.join(zoo, "bepal", "pp_1", "pp.zip"), run / "tj-easy.zip")
    with pytest.raises(ValueError, match=r"reads observations of 5 agents x \d+ dims, but tj-easy .* gives"):
        enjoy(["--algo", "bepal", "--env", "tj-easy", "-f", str(tmp_path), "--n-episodes", "1", "--no-render"])
