"""One validator (``bepal_envs.validation``) for hyperparameters, env settings and campaign plans: one rule, one
error line in one style wherever a setting enters."""

import re

import numpy as np
import pytest
import yaml

from bepal_envs import make_vec_env
from bepal_envs.validation import FLAG, NULL, integer, is_integer, is_number, number, one_of
from bepal_zoo.campaign_plan import read_plan
from bepal_zoo.presets import split_hyperparams


def error(check, *args):
    with pytest.raises(ValueError) as raised:
        check(*args)
    return str(raised.value)


def test_a_rule_names_the_setting_its_valid_values_and_the_bad_value():
    assert error(integer(at_least=1).check, "n_envs", 0) == "n_envs must be an integer >= 1, got 0"
    assert error(number(0, 1).check, "gamma", float("nan")) == "gamma must be a finite number in [0, 1], got nan"
    rule = one_of(number(above=0), NULL).noting("no clipping")
    assert error(rule.check, "max_grad_norm", -1) == "max_grad_norm must be a finite number > 0 or null (no clipping), got -1"
    rule.check("max_grad_norm", None)  # passes
    assert one_of(integer(at_least=0), FLAG, NULL).expected == "an integer >= 0, true or false or null"


def test_integers_and_numbers_are_never_bools_and_numbers_are_finite():
    assert is_integer(3) and is_integer(np.int64(3)) and not is_integer(True) and not is_integer(3.0)
    assert is_number(0.5) and is_number(2) and not is_number(float("inf")) and not is_number(np.bool_(True))
    assert error(integer(at_least=1).check, "seed", True) == "seed must be an integer >= 1, got True"


def test_hyperparameters_env_settings_and_plans_refuse_a_bad_count_in_the_same_words(tmp_path):
    def plan(name, **run):
        path = tmp_path / name
        runs = [{"algo": "tarmac", "env": "pp", **run}]
        path.write_text(yaml.safe_dump({"log_folder": str(tmp_path / "runs"), "runs": runs}))
        return str(path)

    read_plan(plan("good.yml"))  # a good plan reads
    bad_plan = plan("bad.yml", eval_episodes=0)
    lines = [
        error(split_hyperparams, "tarmac", {"n_envs": 0}),
        error(lambda: make_vec_env("pp", 2, n_predators=0)),
        error(read_plan, bad_plan),
    ]
    assert lines == [
        "hyperparameter n_envs must be an integer >= 1, got 0",
        "PredatorPreyConfig.n_predators must be an integer >= 1, got 0",
        f"eval_episodes of run 0 of {bad_plan} must be an integer >= 1, got 0",
    ]
    assert all(re.fullmatch(r"\S.* must be an integer >= 1, got 0", line) for line in lines)
