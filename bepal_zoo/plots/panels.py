"""The one drawing of learning curves: a panel per env, a line per label summarising its seeds.

Every learning-curve figure is drawn here: ``plots.curves`` (``band="std"``), ``plots.learning_curves``
(``band="seeds"``) and the benchmark page's ``curves.png`` (``band="iqm"``). The band says how a label's seeds
become its line and what is shaded around it:

- ``"std"``: their mean, shaded one standard deviation over seeds (``ddof=0``) either side;
- ``"iqm"``: their interquartile mean at each step, shaded with its 95 % bootstrap band
  (``analysis.statistics.iqm_curve``);
- ``"seeds"``: every seed as logged, thin, and their mean.

Whatever the band, the seeds are first put on common steps by ``logged_curves.align`` (interpolated onto the
union of their steps, within the range all of them cover), so the figures never disagree on that. Vertical
marks (where a teacher warm-up ends) and horizontal levels (the score of untrained play) go into every panel.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from bepal_zoo.analysis.statistics import iqm_curve
from bepal_zoo.common.extras import pyplot
from bepal_zoo.plots.logged_curves import Curve, align

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: the legend text of a label's line for each band, from its name and number of seeds: what the line is
LEGENDS: dict[str, Callable[[str, int], str]] = {
    "std": lambda name, n: f"{name} ({n} seed{'s' if n > 1 else ''})",
    "iqm": lambda name, n: f"{name} ({n})",
    "seeds": lambda name, n: f"{name} (mean of {n} seeds)" if n > 1 else f"{name} (1 seed)",
}
BANDS = tuple(LEGENDS)
#: the panels in a row, and each panel's size in inches; more envs than a row holds wrap onto the next
MAX_COLUMNS, PANEL_SIZE, DPI = 4, (4.8, 3.6), 150


def steps_label(steps: float) -> str:
    """Tick label of an env-step count: 0, 500k, 1.5M."""
    if abs(steps) >= 1e6:
        return f"{steps / 1e6:g}M"
    return f"{steps / 1e3:g}k" if steps else "0"


def summarise(values: np.ndarray, band: str, reps: int = 2000) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """The line of aligned seeds ``values`` (n_seeds, T) and the low and high edges of its shading (None: the
    band shades nothing; ``reps``: bootstrap replications of the IQM band)."""
    if band == "iqm":
        return iqm_curve(values, reps)
    mean = values.mean(0)
    if band == "std":
        std = values.std(0)
        return mean, mean - std, mean + std
    return mean, None, None


def plot_panels(
    curves: Mapping[str, Mapping[str, Sequence[Curve]]],
    ylabels: Mapping[str, str],
    paths: Sequence[str],
    band: str = "std",
    *,
    names: Mapping[str, str] | None = None,
    order: Sequence[str] | None = None,
    marks: Sequence[tuple[float, str]] = (),
    levels: Sequence[tuple[float, str]] = (),
    xlabel: str = "env steps",
    suptitle: str | None = None,
    reps: int = 2000,
) -> Figure:
    """Draw a panel per ``curves[title]``, a line per ``curves[title][label]`` (the seeds' curves), and save the
    figure to each of ``paths`` (its format from the file's suffix). Returns the figure, closed.

    :param ylabels: the y-axis label of each panel
    :param band: how seeds are summarised, one of ``BANDS`` (see the module's docstring)
    :param names: the legend name of a label (default: the label itself)
    :param order: the order of the colours (default: as the labels first appear); a label has the same colour
        in every panel
    :param marks: ``(steps, text)`` of each vertical line
    :param levels: ``(value, text)`` of each horizontal line
    :param reps: bootstrap replications of the ``"iqm"`` band
    """
    if band not in BANDS:
        raise ValueError(f"band must be one of {', '.join(BANDS)}, got {band!r}")
    if not curves:
        raise ValueError("no panels to draw")
    plt = pyplot()
    labels = dict.fromkeys([*(order or []), *(label for runs in curves.values() for label in runs)])
    palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    if len(labels) > len(palette):  # one colour per label across the panels: past the cycle, a larger palette
        palette = [plt.get_cmap("tab20")(i) for i in range(20)]
    colors = {label: palette[i % len(palette)] for i, label in enumerate(labels)}
    ncols = min(len(curves), MAX_COLUMNS)
    nrows = -(-len(curves) // ncols)
    figure, axes = plt.subplots(nrows, ncols, figsize=(PANEL_SIZE[0] * ncols, PANEL_SIZE[1] * nrows), squeeze=False)
    for ax, (title, runs) in zip(axes.flat, curves.items(), strict=False):
        _draw_lines(ax, title, runs, band, reps, colors, names or {})
        _draw_marks(ax, marks, levels)
        ax.set_title(title)
        ax.set_xlabel(xlabel)
        ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: steps_label(x)))
        ax.set_ylabel(ylabels[title])
        ax.grid(alpha=0.3)
        if runs:
            ax.legend(fontsize="small")
        else:
            ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes, color="gray")
    for ax in list(axes.flat)[len(curves) :]:
        ax.set_visible(False)
    if suptitle:
        figure.suptitle(suptitle, fontsize=9)
    figure.tight_layout()
    for path in paths:
        figure.savefig(path, dpi=DPI)
    plt.close(figure)
    return figure


def _draw_lines(
    ax: Axes,
    title: str,
    runs: Mapping[str, Sequence[Curve]],
    band: str,
    reps: int,
    colors: Mapping[str, Any],
    names: Mapping[str, str],
) -> None:
    """Each label's line in panel ``title``: its seeds aligned and summarised by ``band``, with the band's shading."""
    for label, seeds in runs.items():
        try:
            steps, values = align(list(seeds))  # seeds log at different steps (the paper protocol's updates vary)
        except ValueError as error:
            raise ValueError(f"{label} on {title}: {error}") from None
        if band == "seeds":
            for seed_steps, seed_values in seeds:  # as logged: each seed at its own steps
                ax.plot(seed_steps, seed_values, color=colors[label], alpha=0.35, linewidth=0.8)
        line, low, high = summarise(values, band, reps)
        legend = LEGENDS[band](names.get(label, label), len(seeds))
        ax.plot(steps, line, color=colors[label], linewidth=1.8, label=legend, marker="o" if len(steps) == 1 else None)
        if low is not None and high is not None:
            ax.fill_between(steps, low, high, color=colors[label], alpha=0.2, linewidth=0)


def _draw_marks(ax: Axes, marks: Sequence[tuple[float, str]], levels: Sequence[tuple[float, str]]) -> None:
    """Each mark a dashed vertical line, its text at the top; each level a dotted horizontal one, its text at the left."""
    for position, text in marks:  # e.g. where a teacher warm-up ends
        ax.axvline(position, color="gray", linestyle="--", linewidth=1)
        ax.annotate(text, (position, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12), textcoords="offset points")
    for value, text in levels:  # e.g. the score of untrained play
        ax.axhline(value, color="black", linestyle=":", linewidth=1)
        ax.annotate(text, (0.0, value), xycoords=("axes fraction", "data"), xytext=(3, 3), textcoords="offset points")
