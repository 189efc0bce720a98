"""Learning curves and tables of zoo runs (``bepal_zoo.plots.curves``, ``.table``, ``.summary``)."""

#: the paper's names of the algorithm presets
ALGO_LABELS = {
    "bepal": "BEPAL-Broadcast",
    "tarmac": "TarMAC",
    "bepal_graph": "BEPAL-GraphComm",
    "magic": "MAGIC",
    "ic3net": "IC3Net",
    "commnet": "CommNet",
}
