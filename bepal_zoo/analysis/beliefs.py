"""Draw one agent's decoded beliefs over a Predator-Prey episode, step by step (the paper's Figure 4).

python -m bepal_zoo.analysis.beliefs --algo bepal --env pp-moving -f logs --agent 1 -o beliefs/
python -m bepal_zoo.analysis.beliefs --algo bepal --env pp -f logs --exp-id 2 --seed 3 --steps 10 --deterministic -o beliefs/

Plays game 0's first episode (``--seed`` seeds the game and the sampled actions) with the run's model and
its vector belief decoder, and writes per step ``step_<t>.png`` and all steps as ``beliefs.gif`` to ``-o``:
the true grid (walls, predators numbered, the prey red; green predators are on the prey), agent K's vision
window (dashed), and K's belief: the predicted cell of every predator (circles) and of the prey (cross),
each with an arrow of its predicted 5-step motion (the decoded displacement times 5). The caption says
whether the prey is in K's window, which teammates see it now (ringed), and which saw it on the previous
step and talked (what K was told: their messages reach K on this step). It prints K's belief error per
step: the mean squared error of the decoded vector ``(E, 4)`` against the true target, both normalised as in
training. ``--steps T`` draws the first T steps (the targets still see the whole episode).
"""

from __future__ import annotations

import argparse
import os
from typing import Any

import numpy as np

from bepal_zoo.analysis.decoding import DecodedEpisode, load_run, play_and_decode
from bepal_zoo.cli_args import add_env_packages_argument, add_run_arguments, parse_command_line, run_command
from bepal_zoo.media import write_gif
from bepal_zoo.cli import command_name
from bepal_zoo.common.extras import pyplot


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_run_arguments(parser)
    parser.add_argument("--agent", type=int, default=0, help="the agent K whose beliefs are drawn (0-based)")
    parser.add_argument("--steps", type=int, default=0, help="draw the first T steps (0: the whole episode)")
    parser.add_argument("-o", "--output-dir", default="beliefs", help="folder of the PNGs and the GIF")
    parser.add_argument("--fps", type=float, default=2.0, help="frames per second of the GIF")
    add_env_packages_argument(parser)
    return parser


def told_by(episode: DecodedEpisode, t: int, agent: int) -> list[int]:
    """Teammates whose message at step ``t`` carries a sight of the prey: saw it at ``t - 1`` and talked then."""
    if t == 0 or episode.sees is None:
        return []
    heard = episode.sees[t - 1, :, -1] & (episode.gates[t - 1] > 0) & episode.alive[t - 1]
    return [int(j) for j in np.flatnonzero(heard) if j != agent]


def caption(episode: DecodedEpisode, t: int, agent: int) -> str:
    assert episode.sees is not None
    seen = [j for j in np.flatnonzero(episode.sees[t, :, -1]) if j != agent]
    told = told_by(episode, t, agent)
    return (
        f"prey in {agent}'s view: {'yes' if episode.sees[t, agent, -1] else 'no'}   "
        f"seen by teammates: {', '.join(map(str, seen)) or '-'}   told by: {', '.join(map(str, told)) or '-'}"
    )


def draw_step(fig: Any, episode: DecodedEpisode, t: int, agent: int, grid_size: int, vision: int, horizon: int) -> Any:
    """Draw step ``t`` into ``fig`` (cleared first); the belief markers carry gids ``belief_predators`` and ``belief_prey``."""
    fig.clf()
    ax = fig.add_axes((0.04, 0.1, 0.62, 0.8))
    ax.imshow(episode.frames[t], extent=(-0.5, grid_size - 0.5, grid_size - 0.5, -0.5), interpolation="nearest")
    _draw_truth(ax, episode, t, agent, grid_size - 1, vision, horizon)
    _draw_belief(ax, episode.predictions[t, agent], grid_size - 1, horizon)
    low, high = _extent(episode.predictions[t, agent], grid_size - 1, horizon)
    ax.set_xlim(low[1], high[1])
    ax.set_ylim(high[0], low[0])
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(f"step {t}: agent {agent}'s belief (vector MSE {episode.errors()[t, agent]:.4f})", fontsize=10)
    fig.text(0.04, 0.03, caption(episode, t, agent), fontsize=8)
    fig.legend(handles=_legend(agent, horizon), loc="center left", bbox_to_anchor=(0.67, 0.5), fontsize=8, frameon=False)
    return ax


def _draw_truth(ax: Any, episode: DecodedEpisode, t: int, agent: int, scale: int, vision: int, horizon: int) -> None:
    """Predator numbers, rings on teammates that see the prey, K's window and the prey's true motion."""
    from matplotlib.patches import Circle, Rectangle

    assert episode.sees is not None
    cells = np.rint(episode.positions[t] * scale).astype(int)
    for j, (row, col) in enumerate(cells[:-1]):
        ax.text(col, row, str(j), ha="center", va="center", color="white", fontsize=8, weight="bold")
        if episode.sees[t, j, -1] and j != agent:
            ax.add_patch(Circle((col, row), 0.48, fill=False, ec="gold", lw=2))
    row, col = cells[agent]
    side = 2 * vision + 1
    ax.add_patch(Rectangle((col - vision - 0.5, row - vision - 0.5), side, side, fill=False, ls="--", ec="orange", lw=2))
    (row, col), (d_row, d_col) = cells[-1], episode.targets[t, -1, 2:4] * horizon * scale
    ax.annotate("", (col + d_col, row + d_row), (col, row), arrowprops={"arrowstyle": "->", "color": "darkred", "ls": ":"})


def _draw_belief(ax: Any, prediction: np.ndarray, scale: int, horizon: int) -> None:
    """Decoded cells ``(E, 4)`` -> markers at ``[row, col] * (D - 1)``, arrows of ``[d_row, d_col] * horizon * (D - 1)``."""
    cells, motion = prediction[:, :2] * scale, prediction[:, 2:4] * horizon * scale
    ax.scatter(
        cells[:-1, 1], cells[:-1, 0], s=110, facecolors="none", edgecolors="royalblue", linewidths=1.5, gid="belief_predators"
    )
    ax.scatter(cells[-1:, 1], cells[-1:, 0], s=120, marker="X", color="crimson", edgecolors="white", gid="belief_prey")
    for j, ((row, col), (d_row, d_col)) in enumerate(zip(cells, motion, strict=True)):
        prey = j == len(cells) - 1
        color = "crimson" if prey else "royalblue"
        ax.annotate("", (col + d_col, row + d_row), (col, row), arrowprops={"arrowstyle": "->", "color": color, "lw": 1.5})
        if not prey:
            ax.text(col - 0.3, row - 0.3, str(j), color="royalblue", fontsize=7, ha="center", va="center")


def _extent(prediction: np.ndarray, scale: int, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """``[row, col]`` limits that show the grid and every decoded marker and arrow end, even off the map."""
    cells = prediction[:, :2] * scale
    points = np.concatenate([cells, cells + prediction[:, 2:4] * horizon * scale, [[0, 0], [scale, scale]]])
    return points.min(0) - 0.5, points.max(0) + 0.5


def _legend(agent: int, horizon: int) -> list[Any]:
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], marker="s", ls="", color=(0.86, 0.16, 0.16), label="prey (true)"),
        Line2D([], [], marker="s", ls="", color=(0.16, 0.35, 0.86), label="predator (true, numbered)"),
        Line2D([], [], marker="X", ls="", color="crimson", label="prey (belief)"),
        Line2D([], [], marker="o", ls="", mfc="none", color="royalblue", label="predator (belief)"),
        Line2D([], [], color="royalblue", label=f"belief: {horizon}-step motion"),
        Line2D([], [], color="darkred", ls=":", label=f"prey: true {horizon}-step motion"),
        Line2D([], [], color="orange", ls="--", label=f"agent {agent}'s view"),
        Line2D([], [], marker="o", ls="", mfc="none", color="gold", label="teammate sees the prey"),
    ]


def write_frames(
    episode: DecodedEpisode, agent: int, steps: int, out_dir: str, game: Any, horizon: int, fps: float
) -> list[str]:
    """One PNG per step and the GIF of all of them; returns the written paths (the GIF last)."""
    plt = pyplot()
    from PIL import Image

    os.makedirs(out_dir, exist_ok=True)
    fig = plt.figure(figsize=(8.0, 5.0), dpi=100)
    paths, images = [], []
    try:
        for t in range(steps):
            draw_step(fig, episode, t, agent, game.grid_size, game.vision, horizon)
            paths.append(os.path.join(out_dir, f"step_{t:03d}.png"))
            fig.savefig(paths[-1], dpi=100)
            with Image.open(paths[-1]) as image:
                images.append(np.asarray(image.convert("RGB")))
    finally:
        plt.close(fig)
    paths.append(os.path.join(out_dir, "beliefs.gif"))
    write_gif(images, paths[-1], fps)
    return paths


def beliefs(argv: list[str] | None = None) -> dict[str, Any]:
    """Run ``python -m bepal_zoo.analysis.beliefs`` with ``argv``.

    :return: ``{"episode": the DecodedEpisode, "errors": agent K's per-step error (T,), "paths": PNGs, then the GIF}``
    """
    args = parse_command_line(build_parser, argv)
    pyplot("bepal_zoo beliefs")  # before the episode is played
    model, env = load_run(args, n_envs=1)
    try:
        if not env.game.has_belief_grid:
            raise ValueError(f"bepal_zoo.analysis.beliefs draws belief grids; {args.env} has none (the Predator-Prey ids do)")
        if not 0 <= args.agent < env.n_agents:
            raise ValueError(f"--agent must be in [0, {env.n_agents}), got {args.agent}")
        episode = play_and_decode(model, env, 1, args.deterministic, frames=True)[0]
        T = len(episode.targets)
        if not 0 <= args.steps <= T:
            raise ValueError(f"--steps must be in [0, {T}] (the episode's length; 0: all), got {args.steps}")
        steps = args.steps or T
        errors = episode.errors()[:steps, args.agent]
        for t, error in enumerate(errors):
            print(f"step {t:3d}  belief error {error:.6f}  {caption(episode, t, args.agent)}")
        print(f"agent {args.agent}: mean belief error over {steps} steps {errors.mean():.6f}; episode: {episode.metrics}")
        paths = write_frames(episode, args.agent, steps, args.output_dir, env.game, model.motion_horizon, args.fps)
    finally:
        env.close()
    print(f"Saved {steps} PNGs and {paths[-1]} to {args.output_dir}")
    return {"episode": episode, "errors": errors, "paths": paths}


if __name__ == "__main__":
    run_command(beliefs)
