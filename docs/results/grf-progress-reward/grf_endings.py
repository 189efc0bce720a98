"""How GRF episodes end under a checkpoint: goal, keeper/defender possession, ball out, or time limit.

    python docs/results/grf-progress-reward/grf_endings.py RUN/rl_model_<N>_steps.zip EPISODES

Plays 16 games with the stochastic policy; the state of each game is read just before its reset.
"""

import sys
import numpy as np
from bepal_envs import make_vec_env
from bepal_envs.football import ACTIONS
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.threads import set_num_threads

set_num_threads(1)
path, n_episodes = sys.argv[1], int(sys.argv[2])
env = make_vec_env("grf-3v1", 16, seed=11, n_workers=1, rewards="scoring,progress")
model = BEPAL.load(path, env=env)
game = env.game
last = {}
original = game._reset_games


def record(idx):
    for i in idx:
        last[int(i)] = (
            int(game.state.owned_team[i]),
            float(np.hypot(game.state.ball[i, 0] - 1, game.state.ball[i, 1])),
            int(game.state.game_mode[i]),
        )
    original(idx)


game._reset_games = record
obs = env.reset()
state = None
starts = np.ones(16, bool)
ends = {"goal": 0, "right team has the ball": 0, "ball out / other": 0, "time limit": 0}
dist_end, shots, steps, done_eps = [], 0, 0, 0
while done_eps < n_episodes:
    actions, state = model.policy.predict(obs, state, starts)
    shots += int((actions == ACTIONS.index("shot")).sum())
    steps += actions.size
    obs, rewards, dones, infos = env.step(actions)
    for i in np.flatnonzero(dones):
        done_eps += 1
        if infos[i]["episode"]["success"]:
            ends["goal"] += 1
        elif infos[i].get("TimeLimit.truncated"):
            ends["time limit"] += 1
        elif last[int(i)][0] == 1:
            ends["right team has the ball"] += 1
        else:
            ends["ball out / other"] += 1
        if not infos[i]["episode"]["success"]:
            dist_end.append(last[int(i)][1])
    starts = dones
print(
    {k: round(v / done_eps, 3) for k, v in ends.items()},
    "episodes",
    done_eps,
    "shot share of actions",
    round(shots / steps, 3),
    "ball-to-goal distance at other ends: median",
    round(float(np.median(dist_end)), 3),
    "quartiles",
    np.round(np.percentile(dist_end, [25, 75]), 3),
)
