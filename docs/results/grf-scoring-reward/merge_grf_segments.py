"""Join the evaluations of GRF runs stopped and resumed several times into one curve per (algo, seed).

    python docs/results/grf-scoring-reward/merge_grf_segments.py OUT SEGMENT [SEGMENT ...]

Each SEGMENT is a log folder ``<segment>/<algo>/grf-3v1_<N>/`` (folders are matched by the seed in
``grf-3v1/args.yml``: the folder numbers changed between resumptions). Writes
``OUT/<algo>/grf-3v1_<seed>/evaluations.npz`` with ``timesteps`` and ``success`` (one column: each
evaluation's mean, as the segments used different episode counts), readable by
``python -m bepal_zoo.plots.learning_curves -f OUT --algos bepal tarmac --env grf-3v1 --key success``.
A segment's evaluations at or before the previous segment's last one (a resumed run evaluates again where it
starts) are dropped.
"""

import glob
import os
import sys

import numpy as np
import yaml


def main(out: str, segments: list[str]) -> None:
    curves: dict[tuple[str, int], list[tuple[np.ndarray, np.ndarray]]] = {}
    for segment in segments:
        for folder in sorted(glob.glob(os.path.join(segment, "*", "grf-3v1_*"))):
            algo = os.path.basename(os.path.dirname(folder))
            seed = yaml.safe_load(open(os.path.join(folder, "grf-3v1", "args.yml")))["seed"]
            data = np.load(os.path.join(folder, "evaluations.npz"))
            parts = curves.setdefault((algo, seed), [])
            steps, success = data["timesteps"], data["success"].mean(axis=1)
            if parts:
                keep = steps > parts[-1][0][-1]
                steps, success = steps[keep], success[keep]
            parts.append((steps, success))
    for (algo, seed), parts in sorted(curves.items()):
        steps = np.concatenate([p[0] for p in parts])
        success = np.concatenate([p[1] for p in parts])
        folder = os.path.join(out, algo, f"grf-3v1_{seed}")
        os.makedirs(folder, exist_ok=True)
        np.savez(os.path.join(folder, "evaluations.npz"), timesteps=steps, success=success[:, None])
        print(f"{algo} seed {seed}: {len(steps)} evaluations, {steps[0]}-{steps[-1]} env-steps")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
