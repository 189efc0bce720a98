"""Speed and random-policy statistics of the environments.

    python -m bepal_envs.speed                       # every id but grf-3v1, B=256
    python -m bepal_envs.speed --envs pp-moving tj-hard --n-envs 256 --steps 400
    python -m bepal_envs.speed --envs grf-3v1 --n-envs 16 --steps 100 --single-steps 400

For each id it prints env-steps/s (one env-step = one game advanced by one step) of the batched
TeamVecEnv with random actions, including observations and belief targets (``get_extras`` every step,
with ``belief_grid`` on for Predator-Prey), best of three timings, of a plain Python loop over single
PettingZoo games, and the random policy's episode statistics.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

from bepal_envs import ENV_SPECS, get_spec, list_envs, make_env, make_vec_env
from bepal_envs.football import Football

# every id but GRF by default: each GRF game is a full engine (~50 MB, ~250 steps/s), time it with --n-envs 16
DEFAULT_ENVS = [env_id for env_id, spec in ENV_SPECS.items() if spec.game is not Football]


def belief_overrides(env_id: str) -> dict:
    return {"belief_grid": True} if get_spec(env_id).game.has_belief_grid else {}


def batched_speed(env_id: str, n_envs: int, steps: int, seed: int = 0, repeats: int = 3) -> tuple[float, dict[str, float]]:
    """env-steps/s of the batched env with random actions and belief targets, and episode statistics."""
    venv = make_vec_env(env_id, n_envs, seed=seed, **belief_overrides(env_id))
    rng = np.random.default_rng(seed)
    n_actions = int(venv.action_space.nvec[0])
    actions = rng.integers(0, n_actions, size=(steps, n_envs, venv.n_agents))
    stats: dict[str, list[float]] = defaultdict(list)
    best = np.inf
    for _ in range(repeats):  # best of several timings: this machine's clock and caches are noisy
        venv.reset()
        start = time.perf_counter()
        for t in range(steps):
            _, _, dones, infos = venv.step(actions[t])
            venv.get_extras()
            for i in np.flatnonzero(dones):
                for key, value in infos[i]["episode"].items():
                    stats[key].append(value)
        best = min(best, time.perf_counter() - start)
    venv.close()
    return steps * n_envs / best, {key: float(np.mean(values)) for key, values in stats.items()}


def single_loop_speed(env_id: str, steps: int, seed: int = 0) -> float:
    """env-steps/s of a plain loop over one PettingZoo game."""
    env = make_env(env_id, **belief_overrides(env_id))
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    n_actions = int(env.action_space(env.possible_agents[0]).n)  # type: ignore[attr-defined]
    start = time.perf_counter()
    for _ in range(steps):
        if not env.agents:
            env.reset()
        env.step({agent: int(a) for agent, a in zip(env.agents, rng.integers(0, n_actions, len(env.agents)), strict=True)})
        env.state()
    return steps / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=DEFAULT_ENVS, metavar="ID", help=", ".join(list_envs()))
    parser.add_argument("--n-envs", type=int, default=256, help="games per batch")
    parser.add_argument("--steps", type=int, default=400, help="batched steps to time")
    parser.add_argument("--single-steps", type=int, default=2000, help="steps of the single-game loop")
    args = parser.parse_args(argv)
    for env_id in args.envs:
        try:
            get_spec(env_id)
        except ValueError as error:  # one usage line naming the valid ids, not a traceback
            parser.error(str(error))
    print(f"{'env':<16}{'batched env-steps/s':>21}{'single env-steps/s':>20}  random policy (means over episodes)")
    for env_id in args.envs:
        batched, stats = batched_speed(env_id, args.n_envs, args.steps)
        single = single_loop_speed(env_id, args.single_steps)
        summary = "  ".join(f"{key}={value:.3g}" for key, value in stats.items())
        print(f"{env_id:<16}{batched:>21,.0f}{single:>20,.0f}  {summary}", flush=True)


if __name__ == "__main__":
    main()
