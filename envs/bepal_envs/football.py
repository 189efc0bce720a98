"""Google Research Football (``gfootball`` 2.10.2) academy scenarios as a batched game with limited vision.

Each of the ``B`` games is a gfootball engine (``representation="raw"``); the engine's rules, its built-in
opponents and its episode ends (goal, ball out of play, change of possession, in the academy scenarios) are
gfootball's own. What this adapter adds:

* **Stable agent identity.** gfootball hands its controllers to whichever players are near the ball
  when fewer players are controlled than the team has, so "agent k" would jump between players. Here the
  adapter controls every left player and gives the keeper gfootball's ``builtin_ai`` action (action set
  ``v2``): the keeper plays as the engine's AI would play it, and agent k is always outfield player k.
* **Limited vision.** Each agent's observation is built from the raw state: its own position, movement,
  ball possession, sticky actions and the game mode, then for every other player and for the ball a
  ``visible`` flag and, only when the entity lies within ``vision_radius`` (pitch units; the pitch is
  2 x 0.84), its position relative to the agent, its movement and its possession of the ball. Hidden
  entities are all zeros with ``visible = 0``.
* **Belief targets** (training only, from ``extras()``): every player (left team, then right) and the
  ball, as ``positions`` ``(x, y)`` and ``entity_features`` ``[identity one-hot, z, dx, dy, dz, owns ball]``
  (the ball's "owns" column: somebody holds it).
* A heuristic **teacher** (``extras(teacher=True)``, training only): run at the goal, pass when pressed,
  shoot past the shooting line (:func:`teacher_actions`).
* Rewards: gfootball's scoring reward, optionally with its per-agent checkpoint rings or with a
  team-shared "progress" reward (the ball's advance towards the goal while the team has it).
* The time limit ``max_steps`` (80, as MAGIC trains GRF) is a truncation cut by
  :class:`~bepal_envs.vec_env.TeamVecEnv`; it must lie below the scenario's game duration.

Metric per episode: ``success``, 1 when the episode ended with a goal by the controlled team.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import tempfile
import warnings
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from bepal_envs.core import BatchedGame, check_choice, check_fields

#: the 19 actions of gfootball's default set, in order
ACTIONS = (
    "idle", "left", "top_left", "top", "top_right", "right", "bottom_right", "bottom", "bottom_left",
    "long_pass", "high_pass", "short_pass", "shot", "sprint", "release_direction", "release_sprint",
    "sliding", "dribble", "release_dribble",
)  # fmt: skip
IDLE, SHORT_PASS, SHOT = ACTIONS.index("idle"), ACTIONS.index("short_pass"), ACTIONS.index("shot")
BUILTIN_AI = len(ACTIONS)  # the extra action of set "v2": the engine's AI plays the player
GOALKEEPER_ROLE = 0
N_GAME_MODES = 7
N_STICKY = 10
#: players move about 0.01 pitch units per step; movement features are scaled to about unit size
MOTION_SCALE = 50.0
REWARDS = ("scoring", "scoring,checkpoints", "scoring,progress")
PITCH_HALF = np.array([1.0, 0.42])
#: own [x, y, dx, dy, has ball, sticky actions, game mode one-hot]
OWN_FEATURES = 5 + N_STICKY + N_GAME_MODES
#: per other player [visible, rel x, rel y, dx, dy, owns ball]
PLAYER_FEATURES = 6
#: ball [visible, rel x, rel y, z, dx, dy, dz, owner none/left/right]
BALL_FEATURES = 10

#: the goal the controlled (left) team attacks
OPPONENT_GOAL = np.array([1.0, 0.0], dtype=np.float32)

#: the heuristic teacher passes when an opponent comes this close to the carrier and shoots beyond this x
TEACHER_PASS_DISTANCE = 0.2
TEACHER_SHOT_X = 0.78
#: the 8 direction actions (ACTIONS[1:9]) by the sign of the wanted move (dx, dy); y grows downwards
DIRECTION_ACTIONS = {
    (-1, 0): 1, (-1, -1): 2, (0, -1): 3, (1, -1): 4, (1, 0): 5, (1, 1): 6, (0, 1): 7, (-1, 1): 8, (0, 0): 5,
}  # fmt: skip

N_CHECKPOINTS = 10
CHECKPOINT_REWARD = 0.1
CHECKPOINT_RADII = 0.99 - 0.8 / (N_CHECKPOINTS - 1) * np.arange(N_CHECKPOINTS)

INSTALL_HINT = "Google Research Football needs gfootball 2.10.2, built from source: scripts/install_football.sh"


@dataclass
class FootballConfig:
    """Parameters of the Google Research Football games.

    :param scenario: a gfootball scenario (``academy_3_vs_1_with_keeper``, the paper's)
    :param vision_radius: how far an agent sees other players and the ball (pitch units; x spans [-1, 1])
    :param rewards: ``"scoring"`` (+1 for a goal, -1 for conceding), ``"scoring,checkpoints"``
        (gfootball's dense +0.1 per ring around the goal an agent first reaches carrying the ball) or
        ``"scoring,progress"`` (every agent gets the ball's advance towards the goal while the team has it)
    :param max_steps: episode length (a truncation)
    :param n_workers: processes that step the games (1: in this process)
    """

    scenario: str = "academy_3_vs_1_with_keeper"
    vision_radius: float = 0.5
    rewards: str = "scoring"
    max_steps: int = 80
    n_workers: int = 2

    def __post_init__(self) -> None:
        check_fields(self, {"vision_radius": (0.0, None), "max_steps": (1, None), "n_workers": (1, None)})
        check_choice("rewards", self.rewards, REWARDS)
        if self.vision_radius == 0:
            raise ValueError("FootballConfig.vision_radius must be > 0, got 0")


def _import_gfootball() -> Any:
    try:
        with warnings.catch_warnings():  # gym 0.25 warns about NumPy 2 at import
            warnings.simplefilter("ignore")
            import gfootball.env
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError(INSTALL_HINT) from error
    return gfootball.env


def scenarios() -> list[str]:
    """The scenario names gfootball ships."""
    spec = importlib.util.find_spec("gfootball.scenarios")
    if spec is None or not spec.submodule_search_locations:
        return []
    folder = spec.submodule_search_locations[0]
    return sorted(name[:-3] for name in os.listdir(folder) if name.endswith(".py") and not name.startswith("_"))


# ------------------------------------------------------------------------------------------ state arrays
class MatchState:
    """The raw state of ``B`` matches as arrays (gfootball's raw observation fields, batched).

    ``left``/``right`` ``(B, L|R, 2)`` positions and ``left_dir``/``right_dir`` per-step movements,
    ``ball``/``ball_dir`` ``(B, 3)``, ``owned_team`` ``(B,)`` (-1 nobody, 0 left, 1 right), ``owned_player``
    ``(B,)`` index in that team, ``game_mode`` ``(B,)``, ``sticky`` ``(B, N, 10)`` of the agents' players.
    """

    def __init__(self, n_games: int, n_left: int, n_right: int, n_agents: int) -> None:
        B = n_games
        self.left = np.zeros((B, n_left, 2), dtype=np.float32)
        self.left_dir = np.zeros((B, n_left, 2), dtype=np.float32)
        self.right = np.zeros((B, n_right, 2), dtype=np.float32)
        self.right_dir = np.zeros((B, n_right, 2), dtype=np.float32)
        self.ball = np.zeros((B, 3), dtype=np.float32)
        self.ball_dir = np.zeros((B, 3), dtype=np.float32)
        self.owned_team = np.full(B, -1, dtype=np.int64)
        self.owned_player = np.full(B, -1, dtype=np.int64)
        self.game_mode = np.zeros(B, dtype=np.int64)
        self.sticky = np.zeros((B, n_agents, N_STICKY), dtype=np.float32)

    def read(self, index: int, raw: dict[str, Any], players: np.ndarray) -> None:
        """Copy game ``index``'s raw observation (gfootball's engine-level dict) into the arrays.

        :param players: the left-team indices of the agents' players (their controllers, all left players
            being controlled in order)
        """
        self.left[index] = raw["left_team"]
        self.left_dir[index] = raw["left_team_direction"]
        self.right[index] = raw["right_team"]
        self.right_dir[index] = raw["right_team_direction"]
        self.ball[index] = raw["ball"]
        self.ball_dir[index] = raw["ball_direction"]
        self.owned_team[index] = raw["ball_owned_team"]
        self.owned_player[index] = raw["ball_owned_player"]
        self.game_mode[index] = raw["game_mode"]
        sticky = raw["left_agent_sticky_actions"]
        for k, player in enumerate(players):
            self.sticky[index, k] = sticky[player]

    def players(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every player, left team then right: positions ``(B, P, 2)``, movements ``(B, P, 2)``, owns ball ``(B, P)``."""
        positions = np.concatenate([self.left, self.right], axis=1)
        motion = np.concatenate([self.left_dir, self.right_dir], axis=1)
        owner = np.where(self.owned_team == 1, self.left.shape[1] + self.owned_player, self.owned_player)
        owns = (np.arange(positions.shape[1]) == owner[:, None]) & (self.owned_team >= 0)[:, None]
        return positions, motion, owns.astype(np.float32)


def local_observations(state: MatchState, agent_players: np.ndarray, vision_radius: float) -> np.ndarray:
    """``(B, N, obs_dim)``: each agent's view of the match (layout in the module docstring).

    :param agent_players: ``(N,)`` the left-team index of each agent's player
    """
    positions, motion, owns = state.players()
    B, P = owns.shape
    N = len(agent_players)
    motion = motion * np.float32(MOTION_SCALE)
    me = positions[:, agent_players]  # (B, N, 2)
    own = [
        me,
        motion[:, agent_players],
        owns[:, agent_players, None],
        state.sticky,
        np.broadcast_to(np.eye(N_GAME_MODES, dtype=np.float32)[state.game_mode][:, None], (B, N, N_GAME_MODES)),
    ]
    others = np.array([[p for p in range(P) if p != q] for q in agent_players]).reshape(N, P - 1)
    relative = positions[:, others] - me[:, :, None]  # (B, N, P - 1, 2)
    seen = (np.linalg.norm(relative, axis=-1) <= vision_radius)[..., None].astype(np.float32)
    player_view = np.concatenate([np.ones_like(seen), relative, motion[:, others], owns[:, others, None]], axis=-1) * seen

    ball_relative = state.ball[:, None, :2] - me  # (B, N, 2)
    ball_seen = (np.linalg.norm(ball_relative, axis=-1) <= vision_radius)[..., None].astype(np.float32)
    owner = np.eye(3, dtype=np.float32)[state.owned_team + 1]  # none, left, right
    ball_view = (
        np.concatenate(
            [
                np.ones_like(ball_seen),
                ball_relative,
                np.broadcast_to(state.ball[:, None, 2:], (B, N, 1)),
                np.broadcast_to(state.ball_dir[:, None] * np.float32(MOTION_SCALE), (B, N, 3)),
                np.broadcast_to(owner[:, None], (B, N, 3)),
            ],
            axis=-1,
        )
        * ball_seen
    )
    return np.concatenate([*own, player_view.reshape(B, N, -1), ball_view], axis=-1).astype(np.float32)


def belief_targets(state: MatchState) -> dict[str, np.ndarray]:
    """``positions`` ``(B, E, 2)`` and ``entity_features`` ``(B, E, E + 5)`` of every player and the ball."""
    positions, motion, owns = state.players()
    B, P = owns.shape
    E = P + 1
    features = np.zeros((B, E, E + 5), dtype=np.float32)
    features[:, :, :E] = np.eye(E, dtype=np.float32)
    features[:, P, E] = state.ball[:, 2]
    features[:, :P, E + 1 : E + 3] = motion * np.float32(MOTION_SCALE)
    features[:, P, E + 1 : E + 4] = state.ball_dir * np.float32(MOTION_SCALE)
    features[:, :P, E + 4] = owns
    features[:, P, E + 4] = state.owned_team >= 0
    return {
        "positions": np.concatenate([positions, state.ball[:, None, :2]], axis=1).astype(np.float32),
        "entity_features": features,
    }


def _direction_action(move: np.ndarray) -> int:
    """The direction action towards ``move`` (components under 0.03 count as 0)."""
    dx, dy = (int(v) for v in np.sign(np.where(np.abs(move) > 0.03, move, 0.0)))
    return DIRECTION_ACTIONS[(dx, dy)]


def teacher_actions(state: MatchState, agent_players: np.ndarray) -> np.ndarray:
    """A heuristic attack's ``(B, N)`` actions, from the full match state (training-only, like RWARE's teacher).

    The ball carrier runs at the goal and shoots beyond ``x = TEACHER_SHOT_X``; when an opponent comes within
    ``TEACHER_PASS_DISTANCE`` it turns towards the teammate farthest from that opponent and, once it moves that
    way (its sticky direction), short-passes. The others run towards the goal and wait at the shooting line.
    """
    B, N = state.left.shape[0], len(agent_players)
    actions = np.zeros((B, N), dtype=np.int64)
    for g in range(B):
        carrier = state.owned_player[g] if state.owned_team[g] == 0 else -1
        for k, player in enumerate(agent_players):
            me = state.left[g, player]
            if player != carrier:
                actions[g, k] = _direction_action(OPPONENT_GOAL - me) if me[0] < TEACHER_SHOT_X else IDLE
                continue
            if me[0] > TEACHER_SHOT_X:
                actions[g, k] = SHOT
                continue
            distances = np.linalg.norm(state.right[g] - me, axis=-1)
            opponent = state.right[g, distances.argmin()]
            if distances.min() >= TEACHER_PASS_DISTANCE:
                actions[g, k] = _direction_action(OPPONENT_GOAL - me)
                continue
            mate = max((q for q in agent_players if q != player), key=lambda q: np.linalg.norm(state.left[g, q] - opponent))
            turn = _direction_action(state.left[g, mate] - me)
            facing = state.sticky[g, k, turn - 1] > 0  # sticky actions 0-7 are the directions, in action order
            actions[g, k] = SHORT_PASS if facing else turn
    return actions


# ------------------------------------------------------------------------------------------------ game
class Football(BatchedGame):
    """``n_envs`` gfootball matches stepped in one process (see :class:`FootballConfig` for the settings)."""

    agent_name: ClassVar[str] = "player"
    noop_action: ClassVar[int] = 0
    has_teacher: ClassVar[bool] = True
    metric_names: ClassVar[tuple[str, ...]] = ("success",)
    score: ClassVar[tuple[str, bool]] = ("success", True)
    vector_target: ClassVar[str] = "state"
    config: FootballConfig

    def __init__(self, config: FootballConfig, n_envs: int, seed: int | None = None) -> None:
        super().__init__(config, n_envs, seed)
        football = _import_gfootball()
        check_choice("gfootball scenario", config.scenario, tuple(scenarios()))
        scenario = football.config.Config({"level": config.scenario}).ScenarioConfig()
        n_left, n_right = len(scenario.left_team), len(scenario.right_team)
        self.logdir = tempfile.mkdtemp(prefix="gfootball_")  # gfootball wants one; nothing is dumped
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            envs = [
                football.create_environment(
                    env_name=config.scenario,
                    representation="raw",
                    number_of_left_players_agent_controls=n_left,
                    write_goal_dumps=False,
                    write_full_episode_dumps=False,
                    dump_frequency=0,
                    logdir=self.logdir,
                    other_config_options={"action_set": "v2"},
                )
                for _ in range(n_envs)
            ]
        # The engine cores: FootballEnv's per-player observation dicts (deep copies, twice a step) cost a
        # third of its step time and carry nothing the batched arrays do not.
        self.cores = [env.unwrapped._env for env in envs]
        roles = [player.role for player in scenario.left_team]
        self.players = np.array([i for i, role in enumerate(roles) if role != GOALKEEPER_ROLE])
        self.n_agents, self.n_actions, self.max_steps = len(self.players), len(ACTIONS), config.max_steps
        self.obs_dim = OWN_FEATURES + PLAYER_FEATURES * (n_left + n_right - 1) + BALL_FEATURES
        self.state = MatchState(n_envs, n_left, n_right, self.n_agents)
        self.scored = np.zeros(n_envs, dtype=bool)
        self.checkpoints = np.zeros((n_envs, self.n_agents), dtype=np.int64)
        self.team_had_ball = np.zeros(n_envs, dtype=bool)  # the left team touched the ball last
        self.reset()
        duration = self.cores[0].observation()["steps_left"]
        if config.max_steps >= duration:
            raise ValueError(f"max_steps must be below the scenario's game duration ({duration}), got {config.max_steps}")

    # ------------------------------------------------------------------------------------------ rules
    def _reset_games(self, idx: np.ndarray) -> None:
        seeds = self.rng.integers(2**31 - 1, size=len(idx))
        for i, seed in zip(idx, seeds, strict=True):
            core = self.cores[i]
            # read by the scenario at each reset; gfootball otherwise draws the side processed first once,
            # from an unseeded first seed, and keeps it
            core._config["game_engine_random_seed"] = int(seed)
            core._config["reverse_team_processing"] = bool(seed % 2)
            core.reset()
            raw = core.observation()
            controlled = list(raw["left_agent_controlled_player"])
            if controlled != list(range(len(controlled))):  # pragma: no cover - gfootball invariant
                raise RuntimeError(f"gfootball assigned controllers {controlled}; expected every left player, in order")
            self.state.read(i, raw, self.players)
        self.scored[idx] = False
        self.checkpoints[idx] = 0
        self.team_had_ball[idx] = self.state.owned_team[idx] == 0

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        actions = self.check_actions(actions)
        n_left = self.state.left.shape[1]
        joint = np.full((self.n_envs, n_left), BUILTIN_AI, dtype=np.int64)
        joint[:, self.players] = actions
        rewards = np.zeros((self.n_envs, self.n_agents), dtype=np.float32)
        terminated = np.zeros(self.n_envs, dtype=bool)
        distance_before = self._goal_distance() if self.config.rewards == "scoring,progress" else None
        for i, core in enumerate(self.cores):
            _, reward, done, _ = core.step(joint[i].tolist())
            rewards[i] = reward
            terminated[i] = done
            self.state.read(i, core.observation(), self.players)
        self.scored |= rewards[:, 0] > 0
        if self.config.rewards == "scoring,checkpoints":
            rewards += self._checkpoint_rewards(rewards[:, 0])
        elif distance_before is not None:
            rewards += self._progress_rewards(distance_before, terminated, rewards[:, 0] > 0)
        self.t += 1
        return rewards, terminated

    def _checkpoint_rewards(self, scoring: np.ndarray) -> np.ndarray:
        """gfootball's ``CheckpointRewardWrapper``, batched: +0.1 for each of 10 rings around the goal (radius
        0.99 down to 0.19) that an agent first reaches carrying the ball, and the rings left on a goal."""
        s = self.state
        distance = np.hypot(s.ball[:, 0] - 1.0, s.ball[:, 1])
        reached = (distance[:, None] <= CHECKPOINT_RADII).sum(1)  # the radii shrink: a prefix of them
        carrying = (s.owned_team == 0)[:, None] & (s.owned_player[:, None] == self.players)
        collected = np.where(carrying, np.maximum(self.checkpoints, reached[:, None]), self.checkpoints)
        collected[scoring == 1] = N_CHECKPOINTS
        bonus = CHECKPOINT_REWARD * (collected - self.checkpoints)
        self.checkpoints = collected
        return bonus.astype(np.float32)

    def _goal_distance(self) -> np.ndarray:
        return np.linalg.norm(self.state.ball[:, :2] - OPPONENT_GOAL, axis=-1)

    def _progress_rewards(self, distance_before: np.ndarray, terminated: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The ball's advance towards the opponent goal this step, paid to every agent while the left team
        holds the ball or touched it last (a pass or a shot in flight). Backward moves cost as much, so the
        sum telescopes to the net advance: it cannot be farmed, and a goal (+1) stays worth more than the
        whole approach (at most the ball's start distance, 0.38 in academy 3-vs-1). The engine reports the
        ball at its restart spot once an episode ends: a goal completes the advance, other ends add none."""
        advance = np.where(terminated, np.where(goal, distance_before, 0.0), distance_before - self._goal_distance())
        progress = np.where(self.team_had_ball, advance, 0.0)
        owned = self.state.owned_team
        self.team_had_ball = np.where(owned >= 0, owned == 0, self.team_had_ball)
        return np.broadcast_to(progress[:, None], (self.n_envs, self.n_agents)).astype(np.float32)

    # ---------------------------------------------------------------------------------- observations
    def observe(self) -> np.ndarray:
        return local_observations(self.state, self.players, self.config.vision_radius)

    def alive(self) -> np.ndarray:
        return np.ones((self.n_envs, self.n_agents), dtype=bool)

    def extras(self, belief_grid: bool = True, teacher: bool = False) -> dict[str, np.ndarray]:
        out = {"alive": self.alive(), **belief_targets(self.state)}
        if teacher:
            out["teacher_action"] = teacher_actions(self.state, self.players)
        return out

    def episode_metrics(self) -> dict[str, np.ndarray]:
        return {"success": self.scored.astype(np.float32)}

    def close(self) -> None:
        for core in self.cores:
            core.close()
        self.cores = []
        shutil.rmtree(self.logdir, ignore_errors=True)

    # -------------------------------------------------------------------------------------- rendering
    def render_ansi(self, index: int) -> str:
        s = self.state
        owner = {-1: "nobody", 0: "left", 1: "right"}[int(s.owned_team[index])]
        lines = [f"t={self.t[index]}  game mode {s.game_mode[index]}  ball {np.round(s.ball[index], 2).tolist()} ({owner})"]
        for team, positions in (("left", s.left[index]), ("right", s.right[index])):
            cells = "  ".join(f"({x:+.2f},{y:+.2f})" for x, y in positions)
            lines.append(f"{team:5s} {cells}")
        return "\n".join(lines)

    def render_rgb(self, index: int, px_per_unit: int = 200) -> np.ndarray:
        """Top view: the pitch, left players blue (agents ringed by their vision), right red, ball white."""
        height, width = int(2 * PITCH_HALF[1] * px_per_unit), int(2 * PITCH_HALF[0] * px_per_unit)
        image = np.empty((height, width, 3), dtype=np.uint8)
        image[:] = (40, 130, 60)
        image[:, width // 2] = 230
        goal = slice(int((PITCH_HALF[1] - 0.044) * px_per_unit), int((PITCH_HALF[1] + 0.044) * px_per_unit))
        image[goal, :3] = image[goal, -3:] = 240
        rows, cols = np.mgrid[0:height, 0:width]

        def pixel_distance(xy: np.ndarray) -> np.ndarray:
            col, row = (xy + PITCH_HALF) * px_per_unit
            return np.hypot(rows - row, cols - col)

        s = self.state
        for player in s.left[index, self.players]:
            ring = np.abs(pixel_distance(player) - self.config.vision_radius * px_per_unit) < 1.0
            image[ring] = (120, 190, 130)
        for team, color in ((s.left[index], (40, 90, 230)), (s.right[index], (220, 40, 40))):
            for player in team:
                image[pixel_distance(player) < px_per_unit * 0.03] = color
        image[pixel_distance(s.ball[index, :2]) < px_per_unit * 0.018] = 255
        return image
