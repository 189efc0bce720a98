"""The zoo's YAML files cannot drift apart: a BEPAL preset and its baseline differ only in the belief loss."""

import glob
import os

import pytest
import yaml

from bepal_envs import ENV_SPECS
from bepal_zoo.presets import hyperparams_dir, read_hyperparams

# what only a belief-auxiliary preset sets: the loss weights and the size of the targets the env provides
BELIEF_KEYS = {"aux_coef", "vector_coef", "grid_coef", "grid_every", "motion_horizon"}
BELIEF_ENV_KWARGS = {"belief_grid", "belief_grid_size"}


def without_belief(settings):
    out = {k: v for k, v in settings.items() if k not in BELIEF_KEYS}
    env_kwargs = {k: v for k, v in (out.pop("env_kwargs", None) or {}).items() if k not in BELIEF_ENV_KWARGS}
    return {**out, **({"env_kwargs": env_kwargs} if env_kwargs else {})}


#: the graph family communicates with settings of its own (MAGIC's form, as its authors train it per env)
GRAPH_POLICY_KEYS = {"hidden_size", "comm_kwargs"}


def without_policy(settings, keys):
    policy = {k: v for k, v in (settings.get("policy_kwargs") or {}).items() if k not in keys}
    return {**{k: v for k, v in settings.items() if k != "policy_kwargs"}, "policy_kwargs": policy}


@pytest.mark.parametrize("env_id", list(ENV_SPECS))
def test_every_algorithm_shares_the_settings_of_an_env_but_the_belief_loss(env_id):
    baseline = read_hyperparams("tarmac", env_id)
    for algo in ("ic3net", "commnet"):
        assert read_hyperparams(algo, env_id) == baseline, algo
    # MAGIC may size and shape its communication its own way, and nothing else
    magic = read_hyperparams("magic", env_id)
    assert without_policy(magic, GRAPH_POLICY_KEYS) == without_policy(baseline, GRAPH_POLICY_KEYS)
    # a BEPAL preset is its baseline plus the belief loss
    assert without_belief(read_hyperparams("bepal", env_id)) == without_belief(baseline), "bepal"
    assert without_belief(read_hyperparams("bepal_graph", env_id)) == without_belief(magic), "bepal_graph"


def test_no_yaml_switches_the_grid_target_on_the_grid_loss_does():
    """``belief_grid`` follows ``grid_coef`` (``presets.belief_env_kwargs``): a flag beside it could disagree."""
    for path in glob.glob(os.path.join(hyperparams_dir(), "**", "*.yml"), recursive=True):
        for env_id, settings in yaml.safe_load(open(path)).items():
            assert "belief_grid" not in (settings.get("env_kwargs") or {}), (path, env_id)
