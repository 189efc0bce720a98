"""The paper's Table 1 layout, filled with whatever numbers a command has: ``plot-table`` its runs' training
evaluations, the benchmark page its fresh IQMs with their intervals and the paper's values beside them.

One row per method of each communication family, BEPAL's first, then the family's Improvement row; the first
column names the row, then one column per env. What a cell reads is the caller's: the layout is shared, so the
two tables cannot drift apart (a family missing, rows in another order, another name for a method).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from bepal_zoo.plots import ALGO_LABELS

#: a cell's text without a value
MISSING = "n/a"


def table1(
    pairs: Iterable[tuple[str, str]],
    columns: dict[str, str],
    method_cell: Callable[[str, str], str],
    improvement_cell: Callable[[str, str, str], str],
    improvement_name: str = "Improvement",
) -> tuple[list[str], list[list[str]]]:
    """The header and rows of Table 1.

    :param pairs: ``(method, baseline)`` algos, one family each, the BEPAL method first; rows are named by
        ``ALGO_LABELS`` (an algo without a label by itself)
    :param columns: ``{env id: its column's header}``, in the table's order
    :param method_cell: the text of ``(algo, env)``'s cell
    :param improvement_cell: the text of the family ``(method, baseline)``'s Improvement cell on ``env``
    :param improvement_name: the Improvement rows' name
    """
    envs = list(columns)
    rows = []
    for method, baseline in pairs:
        for algo in (method, baseline):
            rows.append([ALGO_LABELS.get(algo, algo), *(method_cell(algo, env) for env in envs)])
        rows.append([improvement_name, *(improvement_cell(method, baseline, env) for env in envs)])
    return ["method", *columns.values()], rows
