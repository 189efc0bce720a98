"""Success of scripted play without passing: the ball carrier runs at the goal and shoots past x > X.

python docs/results/grf-baselines/grf_shoot_probe.py X EPISODES
"""

import sys
import numpy as np
from bepal_envs import make_vec_env
from bepal_envs.football import ACTIONS

x_shot, n_episodes = float(sys.argv[1]), int(sys.argv[2])
A = {name: i for i, name in enumerate(ACTIONS)}
env = make_vec_env("grf-3v1", 16, seed=3, n_workers=1)
env.reset()
game = env.game
succ, eps = 0, 0
while eps < n_episodes:
    s = game.state
    actions = np.full((16, 3), A["right"])
    for g in range(16):
        for k, p in enumerate(game.players):
            x, y = s.left[g, p]
            if s.owned_team[g] == 0 and s.owned_player[g] == p:
                if x > x_shot:
                    actions[g, k] = A["shot"]
                else:
                    actions[g, k] = A["top_right"] if y < -0.05 else A["bottom_right"] if y > 0.05 else A["right"]
    _, _, dones, infos = env.step(actions)
    for i in np.flatnonzero(dones):
        eps += 1
        succ += infos[i]["episode"]["success"]
print(f"shoot beyond x={x_shot}: success {succ / eps:.3f} over {eps} episodes")
