"""The ``bepal_zoo`` console command: ``bepal_zoo train ...`` runs ``python -m bepal_zoo.train ...``, and so on.

rl-baselines3-zoo's ``rl_zoo3 train|enjoy|...`` in the same way: each subcommand runs its module as
``python -m`` does, with the remaining arguments.
"""

from __future__ import annotations

import os
import runpy
import sys

COMMANDS = {
    "train": ("bepal_zoo.train", "train an agent, tune it with Optuna"),
    "enjoy": ("bepal_zoo.enjoy", "play a trained agent"),
    "campaign": ("bepal_zoo.campaign", "train a plan of runs, resumably"),
    "benchmark-table": ("bepal_zoo.benchmark_table", "score runs, write benchmark.md, ship the zoo"),
    "speed": ("bepal_zoo.speed", "measure training speed"),
    "transfer": ("bepal_zoo.analysis.transfer", "play agents on other envs (Table 3)"),
    "beliefs": ("bepal_zoo.analysis.beliefs", "draw an agent's decoded beliefs over an episode"),
    "belief-correlation": ("bepal_zoo.analysis.belief_correlation", "belief accuracy against performance, episode by episode"),
    "training-correlation": (
        "bepal_zoo.analysis.training_correlation",
        "belief loss against performance over training, from the logs (Table 2)",
    ),
    "two-by-two": ("bepal_zoo.analysis.two_by_two", "two methods under two settings, with effects and intervals"),
    "at-budget": ("bepal_zoo.analysis.at_budget", "each run's training evaluation at a budget, as a scores.csv"),
    "graphs": ("bepal_zoo.analysis.graphs", "how dense a MAGIC-family model's graphs are, and who talks"),
    "imitation": ("bepal_zoo.analysis.imitation", "how well models alone do against the env's teacher alone"),
    "plot-curves": ("bepal_zoo.plots.curves", "learning curves of several algorithms and envs"),
    "plot-learning-curves": ("bepal_zoo.plots.learning_curves", "learning curves of zoo runs, each seed and their mean"),
    "plot-summary": ("bepal_zoo.plots.summary", "budget, wall time, last and best evaluation of each run"),
    "plot-table": ("bepal_zoo.plots.table", "final scores in the paper's Table 1 layout"),
    "push-to-hub": ("bepal_zoo.push_to_hub", "upload an agent to the Hugging Face Hub"),
    "load-from-hub": ("bepal_zoo.load_from_hub", "download an agent from the Hugging Face Hub"),
}


def command_name(argv0: str | None = None) -> str:
    """What a command's usage and error lines call it: ``bepal_zoo <command>``, however it was started
    (``bepal_zoo train`` or ``python -m bepal_zoo.train``); ``bepal_zoo`` from anywhere else."""
    argv0 = sys.argv[0] if argv0 is None else argv0
    if argv0.startswith("bepal_zoo "):
        return argv0
    package = os.path.dirname(os.path.abspath(__file__))
    path = os.path.abspath(argv0)
    if path.startswith(package + os.sep) and path.endswith(".py"):
        module = "bepal_zoo." + os.path.relpath(path, package)[: -len(".py")].replace(os.sep, ".")
        for name, (command_module, _) in COMMANDS.items():
            if command_module == module:
                return f"bepal_zoo {name}"
    return "bepal_zoo"


def usage() -> str:
    lines = ["usage: bepal_zoo COMMAND [ARGS ...]   (bepal_zoo COMMAND -h: its options)", "", "commands:"]
    lines += [f"  {name:<22}{text}" for name, (_, text) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return
    command = argv[0]
    if command not in COMMANDS:
        print(f"bepal_zoo: error: unknown command {command!r}; valid choices: {', '.join(COMMANDS)}", file=sys.stderr)
        sys.exit(2)
    sys.argv = [f"bepal_zoo {command}", *argv[1:]]  # argparse names the command "bepal_zoo <command>"
    runpy.run_module(COMMANDS[command][0], run_name="__main__")


if __name__ == "__main__":
    main()
