"""The two warm-ups side by side: training evaluations (success of the policy alone) and the imitation loss.

python docs/results/grf-dagger-warmup/plot_warmups.py    # from the repository root; writes warmups.png here
"""

import csv
import glob
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
PRESETS = os.path.join(HERE, "..", "grf-teacher-warmup", "bepal", "grf-3v1_*")
DAGGER = os.path.join(HERE, "runs", "bepal", "grf-3v1_*")
FORMS = {  # label: the bepal run folders of that warm-up
    "presets' warm-up (teacher in every step)": sorted(glob.glob(PRESETS)),
    "DAgger warm-up (teacher in half, imitated on all)": sorted(glob.glob(DAGGER)),
}
WARMUP_END = 150_000


def imitation_curve(folder: str) -> tuple[np.ndarray, np.ndarray]:
    with open(os.path.join(folder, "progress.csv")) as file:
        rows = [r for r in csv.DictReader(file) if r.get("train/imitation_loss")]
    return (
        np.array([float(r["time/total_timesteps"]) for r in rows]),
        np.array([float(r["train/imitation_loss"]) for r in rows]),
    )


def main() -> None:
    fig, (success_ax, loss_ax) = plt.subplots(1, 2, figsize=(11, 4))
    for (label, folders), color in zip(FORMS.items(), ("tab:blue", "tab:orange"), strict=True):
        for i, folder in enumerate(folders):
            history = np.load(os.path.join(folder, "evaluations.npz"))
            steps, success = history["timesteps"], history["success"].mean(axis=1)
            success_ax.plot(steps, success, color=color, marker="o", ms=3, label=label if i == 0 else None)
            loss_steps, loss = imitation_curve(folder)
            loss_ax.plot(loss_steps, loss, color=color, alpha=0.8, label=label if i == 0 else None)
    for ax in (success_ax, loss_ax):
        ax.axvline(WARMUP_END, color="grey", ls=":", lw=1)
        ax.set_xlabel("env-steps")
    success_ax.axhline(0.648, color="green", ls="--", lw=1, label="the teacher alone (0.648)")
    success_ax.set_ylabel("success, policy alone (48 episodes, sampled)")
    loss_ax.set_ylabel("imitation loss (nats)")
    success_ax.legend(fontsize=7)
    loss_ax.legend(fontsize=7)
    fig.suptitle("bepal on grf-3v1: the teacher leaves at 150k (dotted)")
    fig.tight_layout()
    fig.savefig(os.path.join(HERE, "warmups.png"), dpi=110)


if __name__ == "__main__":
    main()
