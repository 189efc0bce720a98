"""Success rate of the GRF heuristic teacher playing alone (16 games, seed 3).

python docs/results/grf-baselines/grf_teacher_success.py EPISODES
"""

import sys

import numpy as np

from bepal_envs import make_vec_env

env = make_vec_env("grf-3v1", 16, seed=3, n_workers=1)
env.reset()
successes: list[float] = []
while len(successes) < int(sys.argv[1]):
    _, _, dones, infos = env.step(env.get_extras(teacher=True)["teacher_action"])
    successes += [infos[i]["episode"]["success"] for i in np.flatnonzero(dones)]
print(f"teacher success {np.mean(successes):.3f} over {len(successes)} episodes")
