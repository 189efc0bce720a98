"""gfootball's own FootballEnv (raw representation, 3 controlled players + builtin keeper), one core: steps/s.

python docs/results/grf-speed/footballenv_speed.py   # 330 on machine B of this folder's README.md (GRF runs paused)
"""

import time
import numpy as np
import gfootball.env as football

env = football.create_environment(
    env_name="academy_3_vs_1_with_keeper",
    representation="raw",
    number_of_left_players_agent_controls=4,
    other_config_options={"action_set": "v2"},
)
env.reset()
rng = np.random.default_rng(0)
steps, start = 0, time.perf_counter()
while steps < 2000:
    _, _, done, _ = env.step([19, *rng.integers(0, 19, size=3).tolist()])
    steps += 1
    if done:
        env.reset()
print(f"FootballEnv: {steps / (time.perf_counter() - start):.0f} steps/s on one core")
