"""Learning curves and tables of zoo runs (the commands ``bepal_zoo.plots.curves``, ``.learning_curves``, ``.table``,
``.summary``; ``.panels``: the one drawing of learning curves, which the benchmark page's figure uses too;
``.logged_curves``: a run's logged curves and the alignment of seeds; ``.layouts``: the paper's Table 1 layout, which
the benchmark page fills too)."""

#: the paper's names of the algorithm presets
ALGO_LABELS = {
    "bepal": "BEPAL-Broadcast",
    "tarmac": "TarMAC",
    "bepal_graph": "BEPAL-GraphComm",
    "magic": "MAGIC",
    "ic3net": "IC3Net",
    "commnet": "CommNet",
}


def markdown_table(header: list[str], rows: list[list[str]], caption: str = "", align_numbers: bool = True) -> str:
    """A Markdown table, its first column left-aligned and the others (numbers) right-aligned (``align_numbers``
    off: every column as the renderer aligns it, for cells that are more than a number)."""
    numbers = "---:" if align_numbers else "---"
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + [numbers] * (len(header) - 1)) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + (f"\n\n{caption}\n" if caption else "\n")
