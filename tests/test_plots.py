import os

import numpy as np
import pytest
from matplotlib.axes import Axes

from bepal_zoo.plots.learning_curves import main, read_curve, running_mean
from bepal_zoo.plots.summary import summary_rows


def fake_run(folder, offset):
    os.makedirs(folder)
    steps = np.array([100, 200, 300])
    np.savez(
        os.path.join(folder, "evaluations.npz"),
        timesteps=steps,
        results=np.ones((3, 4)) * offset,
        ep_lengths=np.full((3, 4), 40),
        success=np.linspace(0, 1, 12).reshape(3, 4),
    )


def test_learning_curve_reads_runs_and_writes_a_picture(tmp_path, monkeypatch):
    for seed in (1, 2):
        fake_run(tmp_path / "bepal" / f"pp_{seed}", seed)
    steps, values = read_curve(str(tmp_path / "bepal" / "pp_1"), "success")
    assert steps.tolist() == [100, 200, 300] and np.allclose(values, np.linspace(0, 1, 12).reshape(3, 4).mean(1))
    out = tmp_path / "curve.png"
    main(["-f", str(tmp_path), "--algos", "bepal", "--env", "pp", "--key", "success", "-o", str(out)])
    assert out.stat().st_size > 1000
    marked = tmp_path / "marked.png"
    main(
        [
            "-f",
            str(tmp_path),
            "--algos",
            "bepal",
            "--env",
            "pp",
            "--key",
            "success",
            "--mark",
            "150",
            "teacher",
            "-o",
            str(marked),
        ]
    )
    assert marked.stat().st_size != out.stat().st_size  # the line and its label are drawn
    levelled = tmp_path / "levelled.png"
    base = ["-f", str(tmp_path), "--algos", "bepal", "--env", "pp", "--key", "success"]
    main([*base, "--level", "0.25", "untrained", "-o", str(levelled)])
    assert levelled.stat().st_size != out.stat().st_size
    drawn = []  # where the lines go, and which labels sit where
    for name in ("axvline", "axhline", "annotate"):
        original = getattr(Axes, name)

        def record(ax, first, *args, _name=name, _original=original, **kwargs):
            drawn.append((_name, first, *args[:1]))
            return _original(ax, first, *args, **kwargs)

        monkeypatch.setattr(Axes, name, record)
    main([*base, "--mark", "150", "teacher", "--level", "0.25", "untrained", "-o", str(levelled)])
    assert drawn == [
        ("axvline", 150.0),
        ("annotate", "teacher", (150.0, 1.0)),
        ("axhline", 0.25),
        ("annotate", "untrained", (0.0, 0.25)),
    ]


def test_training_curve_of_a_progress_column_smoothed(tmp_path):
    folder = tmp_path / "tarmac" / "pp_1"
    os.makedirs(folder)
    (folder / "progress.csv").write_text(
        "time/total_timesteps,train/talk_rate,rollout/ep_success_mean\n100,,0.5\n200,0.2,0.5\n300,0.4,\n400,0.9,1.0\n"
    )
    steps, values = read_curve(str(folder), "train/talk_rate", "train")  # rows without the value are skipped
    assert steps.tolist() == [200, 300, 400] and np.allclose(values, [0.2, 0.4, 0.9])
    assert read_curve(str(folder), "success", "train")[1].tolist() == [0.5, 0.5, 1.0]
    smooth_steps, smooth = running_mean(steps, values, 2)
    assert smooth_steps.tolist() == [300, 400] and np.allclose(smooth, [0.3, 0.65])
    short_steps, short = running_mean(steps, values, 5)  # fewer rows than the window: the mean of all of them
    assert short_steps.tolist() == [400] and np.allclose(short, [0.5])
    with pytest.raises(ValueError, match=r"No column 'train/gate'.*train/talk_rate"):
        read_curve(str(folder), "train/gate", "train")
    with pytest.raises(ValueError, match="at least 1 row, got 0"):
        running_mean(steps, values, 0)
    out = tmp_path / "talk.png"
    columns = ["--source", "train", "--key", "train/talk_rate", "--smooth", "2"]
    main(["-f", str(tmp_path), "--algos", "tarmac", "--env", "pp", *columns, "-o", str(out)])
    assert out.stat().st_size > 1000


def test_curves_of_algos_from_several_run_roots_each_from_the_first_root_that_has_it(tmp_path, monkeypatch):
    for root, algo, value in (("a", "tarmac", "0.1"), ("b", "tarmac", "0.9"), ("b", "magic", "0.5")):
        folder = tmp_path / root / algo / "pp_1"
        os.makedirs(folder)
        (folder / "progress.csv").write_text(f"time/total_timesteps,train/talk_rate\n100,{value}\n200,{value}\n")
    drawn = {}
    monkeypatch.setattr("bepal_zoo.plots.learning_curves.plot", lambda curves, *rest: drawn.update(curves))
    roots = [str(tmp_path / "a"), str(tmp_path / "b")]
    main(["-f", *roots, "--algos", "tarmac", "magic", "--env", "pp", "--source", "train", "--key", "train/talk_rate"])
    assert [c[1].tolist() for c in drawn["tarmac"]] == [[0.1, 0.1]] and [c[1].tolist() for c in drawn["magic"]] == [[0.5, 0.5]]
    with pytest.raises(FileNotFoundError, match="No runs of bepal on pp under"):  # the command: one line (run_command)
        main(["-f", *roots, "--algos", "bepal", "--env", "pp"])


def test_summary_table(tmp_path):
    fake_run(tmp_path / "tarmac" / "pp_1", 3)
    with open(tmp_path / "tarmac" / "pp_1" / "progress.csv", "w") as file:
        file.write("time/time_elapsed,time/total_timesteps\n60,100\n120,300\n")
    (row,) = summary_rows(str(tmp_path), ["tarmac"], "pp", "r", lower_is_better=False)
    assert row == ["tarmac", "pp_1", "?", "300", "2.0", "3.000", "3.000", "3.000"]
    fake_run(tmp_path / "tarmac" / "pp_2", 5)  # two runs: a mean row; steps_to_capture: lower is better
    (tmp_path / "tarmac" / "pp_2" / "progress.csv").write_text((tmp_path / "tarmac" / "pp_1" / "progress.csv").read_text())
    rows = summary_rows(str(tmp_path), ["tarmac"], "pp", "r", lower_is_better=True)
    assert rows[-1][:2] == ["tarmac", "mean"] and rows[-1][5] == "4.000" and rows[1][7] == "5.000"
