"""Success rate of untrained play on grf-3v1 over many episodes (the baseline of the learning curves).

    python docs/results/grf-baselines/grf_baselines.py --episodes 1000

Uniform random actions, and two fresh (untrained) TarMAC policies (seeds 0 and 1; bepal's decoders do not
act, so an untrained bepal policy plays like one of these), each on 16 games.
"""

import argparse

import numpy as np
import torch as th

from bepal_envs import make_vec_env
from bepal_zoo import BEPAL
from bepal_zoo.common.evaluation import evaluate_team_policy


def random_success(episodes: int, n_envs: int, seed: int) -> np.ndarray:
    env = make_vec_env("grf-3v1", n_envs, seed=seed, n_workers=1)
    rng = np.random.default_rng(seed)
    env.reset()
    successes: list[float] = []
    n_agents, n_actions = env.observation_space.shape[0], 19
    while len(successes) < episodes:
        _, _, dones, infos = env.step(rng.integers(0, n_actions, size=(n_envs, n_agents)))
        successes += [infos[i]["episode"]["success"] for i in np.flatnonzero(dones)]
    env.close()
    return np.asarray(successes[:episodes])


def untrained_success(episodes: int, n_envs: int, seed: int) -> np.ndarray:
    env = make_vec_env("grf-3v1", n_envs, seed=seed, n_workers=1)
    model = BEPAL("TarMACPolicy", env, seed=seed, policy_kwargs={"hidden_size": 64})
    results = evaluate_team_policy(model.policy, env, episodes)
    env.close()
    return results["success"]


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--n-envs", type=int, default=16)
    args = parser.parse_args()
    th.set_num_threads(1)
    runs = {
        "random": lambda: random_success(args.episodes, args.n_envs, 0),
        "untrained (seed 0)": lambda: untrained_success(args.episodes, args.n_envs, 0),
        "untrained (seed 1)": lambda: untrained_success(args.episodes, args.n_envs, 1),
    }
    for name, run in runs.items():
        success = run()
        half_width = 1.96 * np.sqrt(success.mean() * (1 - success.mean()) / len(success))
        print(f"{name:<20} success {success.mean():.4f} +- {half_width:.4f} (95 %, {len(success)} episodes)", flush=True)
