import numpy as np
import pytest

from bepal_envs import make_game


@pytest.fixture
def pp_game():
    """A single empty-grid Predator-Prey game whose state tests overwrite by hand."""

    def make(**overrides):
        game = make_game("pp", 1, seed=0, **overrides)
        game.set_walls(np.zeros_like(game.walls))
        return game

    return make


def add_wall(game, row, col):
    walls = game.walls.copy()
    walls[0, row, col] = True
    game.set_walls(walls)


def place(game, predators, prey):
    """Put the predators and the prey of game 0 on the given (row, col) cells."""
    game.predators[0] = np.asarray(predators)
    game.prey[0] = np.asarray(prey)
    game.frozen[:] = False
    game.captured[:] = False
