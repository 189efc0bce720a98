"""The paper's numbers the zoo is scored against: Table 1 (every algorithm on every env) and Table 3 (transfer)."""

from __future__ import annotations

#: the paper's Table 1: {algo: {env id: value}} (steps to capture, success rate, RWARE reward)
PAPER_TABLE1: dict[str, dict[str, float]] = {
    "bepal": {
        "pp": 17.65,
        "pp-obstacles": 19.22,
        "pp-moving": 20.85,
        "tj-hard": 0.8332,
        "tj-hard-add0.1": 0.6375,
        "grf-3v1": 0.8627,
        "rware": 14.11,
    },
    "tarmac": {
        "pp": 39.15,
        "pp-obstacles": 39.55,
        "pp-moving": 38.93,
        "tj-hard": 0.6624,
        "tj-hard-add0.1": 0.1876,
        "grf-3v1": 0.3080,
        "rware": 0.04,
    },
    "bepal_graph": {
        "pp": 18.87,
        "pp-obstacles": 20.59,
        "pp-moving": 24.29,
        "tj-hard": 0.9200,
        "tj-hard-add0.1": 0.8274,
        "grf-3v1": 0.6322,
        "rware": 13.27,
    },
    "magic": {
        "pp": 25.39,
        "pp-obstacles": 30.43,
        "pp-moving": 32.15,
        "tj-hard": 0.8557,
        "tj-hard-add0.1": 0.4632,
        "grf-3v1": 0.2048,
        "rware": 12.29,
    },
}


TABLE1_ENVS = ("pp", "pp-obstacles", "pp-moving", "tj-hard", "tj-hard-add0.1", "grf-3v1", "rware")


PAIRS = (("bepal", "tarmac"), ("bepal_graph", "magic"))


#: the paper's Table 3 (BEPAL-Broadcast trained on pp-obstacles, "Transfer" row), by the env it is played on
PAPER_TABLE3 = {"pp": 19.76, "pp-obstacles": 22.41, "pp-large": 54.62}


#: the paper's Table 2: belief prediction error against performance, (Pearson, Spearman) by env (the method
#: is not named; the paper's Football column is its no-teacher setting)
PAPER_TABLE2 = {"tj-hard": (-0.25, -0.54), "tj-hard-add0.1": (-0.36, -0.86), "grf-3v1": (-0.40, -0.94)}
