import os
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from bepal_zoo.plots import curves, panels
from bepal_zoo.plots.learning_curves import main
from bepal_zoo.plots.logged_curves import read_curve, running_mean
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
        steps_to_capture=np.full((3, 4), 40.0 - offset),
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
    monkeypatch.setattr("bepal_zoo.plots.learning_curves.plot_panels", lambda curves, *rest, **kw: drawn.update(curves["pp"]))
    roots = [str(tmp_path / "a"), str(tmp_path / "b")]
    main(["-f", *roots, "--algos", "tarmac", "magic", "--env", "pp", "--source", "train", "--key", "train/talk_rate"])
    assert [c[1].tolist() for c in drawn["tarmac"]] == [[0.1, 0.1]] and [c[1].tolist() for c in drawn["magic"]] == [[0.5, 0.5]]
    with pytest.raises(FileNotFoundError, match="No runs of bepal on pp under"):  # the command: one line (run_command)
        main(["-f", *roots, "--algos", "bepal", "--env", "pp"])
    drawn.clear()  # a campaign part-way through: the algorithms without runs are left out, with a warning
    with pytest.warns(UserWarning, match="No runs of bepal, commnet on pp under .*: left out"):
        main(
            [
                "-f",
                *roots,
                "--algos",
                "bepal",
                "magic",
                "commnet",
                "--env",
                "pp",
                "--source",
                "train",
                "--key",
                "train/talk_rate",
            ]
        )
    assert list(drawn) == ["magic"]


# two seeds evaluated at different steps: aligned on 50, 100, 150, 200 they are [1.5, 2, 2.5, 3] and [2, 2.5, 3, 5]
SEEDS = [(np.array([0, 100, 200]), np.array([1.0, 2.0, 3.0])), (np.array([50, 150, 200]), np.array([2.0, 3.0, 5.0]))]


@pytest.mark.parametrize(
    "band, legends, thin_lines, shaded",
    [
        ("std", ["BEPAL-Broadcast (2 seeds)", "tarmac (1 seed)"], 0, 2),
        ("iqm", ["BEPAL-Broadcast (2)", "tarmac (1)"], 0, 2),
        ("seeds", ["BEPAL-Broadcast (mean of 2 seeds)", "tarmac (1 seed)"], 3, 0),
    ],
)
def test_one_drawing_summarises_seeds_by_each_band_with_marks_and_levels_in_every_panel(band, legends, thin_lines, shaded):
    drawn = {"pp": {"bepal": SEEDS, "tarmac": SEEDS[:1]}, "tj-easy": {"tarmac": SEEDS[1:], "bepal": SEEDS}}
    figure = panels.plot_panels(
        drawn,
        {"pp": "steps", "tj-easy": "success"},
        [],  # drawn, not saved
        band,
        names={"bepal": "BEPAL-Broadcast"},
        order=["bepal", "tarmac"],
        marks=[(150.0, "teacher")],
        levels=[(0.5, "untrained")],
        reps=50,
    )
    first, second = figure.axes
    assert [first.get_title(), first.get_xlabel(), first.get_ylabel(), second.get_ylabel()] == [
        "pp",
        "env steps",
        "steps",
        "success",
    ]
    assert [t.get_text() for t in first.get_legend().get_texts()] == legends
    # each label's summary (and with "seeds" each seed as logged, thin), then the mark's and the level's lines
    assert len(first.lines) == 2 + thin_lines + 2 and len(first.collections) == shaded
    summary = next(line for line in first.lines if line.get_label() == legends[0])
    assert summary.get_xdata().tolist() == [50, 100, 150, 200]  # aligned: the range both seeds cover
    assert np.allclose(summary.get_ydata(), [1.75, 2.25, 2.75, 4.0])  # mean and IQM of two seeds alike
    if band == "seeds":
        assert first.lines[0].get_xdata().tolist() == [0, 100, 200]
    if band == "std":  # one standard deviation either side: 0.25 at 50, 1 at 200
        band_ys = first.collections[0].get_paths()[0].vertices[:, 1]
        assert np.isclose(band_ys.min(), 1.5) and np.isclose(band_ys.max(), 5.0)
    for ax in (first, second):
        assert [t.get_text() for t in ax.texts] == ["teacher", "untrained"]
        assert list(ax.lines[-2].get_xdata()) == [150.0, 150.0] and list(ax.lines[-1].get_ydata()) == [0.5, 0.5]
    colors = {ax: {line.get_label(): line.get_color() for line in ax.lines} for ax in (first, second)}
    assert colors[first][legends[0]] == colors[second][legends[0]] != colors[first][legends[1]]  # a label, one colour
    with pytest.raises(ValueError, match="band must be one of std, iqm, seeds, got 'median'"):
        panels.plot_panels(drawn, {"pp": "steps", "tj-easy": "success"}, [], "median")


def test_each_figure_keeps_its_files_titles_axis_labels_and_legends(tmp_path, monkeypatch):
    from bepal_zoo.benchmark_table import plot_training_curves

    for algo, seeds in (("bepal", 2), ("tarmac", 1)):
        for env in ("pp", "tj-easy"):
            for seed in range(1, seeds + 1):
                fake_run(tmp_path / algo / f"{env}_{seed}", seed)
    saved = []

    def record(figure, path, *args, **kwargs):
        axes = [ax for ax in figure.axes if ax.get_visible()]
        texts = [
            (ax.get_title(), ax.get_xlabel(), ax.get_ylabel(), [t.get_text() for t in ax.get_legend().get_texts()])
            for ax in axes
        ]
        saved.append((os.path.basename(path), figure._suptitle.get_text() if figure._suptitle else None, texts))

    monkeypatch.setattr(Figure, "savefig", record)
    curves.main(["-f", str(tmp_path), "--algos", "bepal", "tarmac", "--envs", "pp", "tj-easy", "-o", str(tmp_path / "c.png")])
    legends = ["BEPAL-Broadcast (2 seeds)", "TarMAC (1 seed)"]
    panels_of_curves = [
        ("pp", "env steps", "steps_to_capture (lower is better)", legends),
        ("tj-easy", "env steps", "success (higher is better)", legends),
    ]
    assert saved == [("c.png", None, panels_of_curves), ("c.pdf", None, panels_of_curves)]
    saved.clear()
    main(["-f", str(tmp_path), "--algos", "bepal", "tarmac", "--env", "pp", "--key", "success", "-o", str(tmp_path / "l.png")])
    assert saved == [("l.png", None, [("pp", "env steps", "success", ["bepal (mean of 2 seeds)", "tarmac (1 seed)"])])]
    saved.clear()
    cells = [
        SimpleNamespace(
            env=env, label=algo, runs=[SimpleNamespace(folder=str(tmp_path / algo / f"{env}_{s}")) for s in range(1, n + 1)]
        )
        for env in ("pp", "tj-easy")
        for algo, n in (("bepal", 2), ("tarmac", 1))
    ]
    plot_training_curves(cells, str(tmp_path / "curves.png"), 50)
    legends = ["BEPAL-Broadcast (2)", "TarMAC (1)"]
    assert saved == [
        (
            "curves.png",
            "Training evaluations: IQM over seeds, 95 % bootstrap band",
            [("pp", "env-steps", "steps to capture", legends), ("tj-easy", "env-steps", "success", legends)],
        )
    ]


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


def test_learning_curves_draw_the_band_asked_for(tmp_path, monkeypatch):
    folder = tmp_path / "tarmac" / "pp_1"
    os.makedirs(folder)
    (folder / "progress.csv").write_text("time/total_timesteps,train/talk_rate\n100,0.2\n200,0.4\n")
    bands = []
    draw = "bepal_zoo.plots.learning_curves.plot_panels"
    monkeypatch.setattr(draw, lambda curves, labels, paths, band, **kw: bands.append(band))
    argv = ["-f", str(tmp_path), "--algos", "tarmac", "--env", "pp", "--source", "train", "--key", "train/talk_rate"]
    main(argv)
    main([*argv, "--band", "std"])  # the paper's Figure 3: the mean and one standard deviation
    assert bands == ["seeds", "std"]
    with pytest.raises(SystemExit):
        main([*argv, "--band", "median"])


def test_learning_curves_draw_the_envs_score_unless_a_key_is_given(tmp_path, monkeypatch):
    folder = tmp_path / "bepal" / "rware_1"
    os.makedirs(folder)
    steps, episodes = np.array([100, 200]), np.ones((2, 4))
    np.savez(folder / "evaluations.npz", timesteps=steps, results=50 * episodes, ep_lengths=500 * episodes,
             deliveries_per_agent=12 * episodes)  # fmt: skip
    drawn = []
    monkeypatch.setattr(
        "bepal_zoo.plots.learning_curves.plot_panels",
        lambda curves, keys, *rest, **kw: drawn.append((keys["rware"], curves["rware"]["bepal"][0][1].tolist())),
    )
    main(["-f", str(tmp_path), "--algos", "bepal", "--env", "rware"])
    main(["-f", str(tmp_path), "--algos", "bepal", "--env", "rware", "--key", "r"])
    assert drawn == [("deliveries_per_agent", [12.0, 12.0]), ("r", [50.0, 50.0])]
