"""The repository's shape: SB3's layers, capability flags instead of env classes, and docs whose links resolve."""

from __future__ import annotations

import ast
import csv
import glob
import os
import re
from pathlib import Path

import pytest

import bepal_zoo.bepal.policies as bepal_policies
import bepal_zoo.common.policies as common_policies

ROOT = Path(__file__).resolve().parent.parent
ZOO = ROOT / "bepal_zoo"
ALGORITHM_PACKAGES = ("bepal_zoo.bepal",)


def imported_modules(path: Path) -> set[str]:
    modules = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            modules.add(node.module)
            modules.update(f"{node.module}.{alias.name}" for alias in node.names)
    return modules


@pytest.mark.parametrize("path", sorted((ZOO / "common").glob("*.py")), ids=lambda p: p.name)
def test_common_never_imports_an_algorithm_package(path):
    bad = [m for m in imported_modules(path) if m.startswith(ALGORITHM_PACKAGES)]
    assert not bad, f"{path.name} imports {bad}"


def test_the_algorithm_package_names_the_shared_policies():
    for name in ("CommActorCriticPolicy", "TarMACPolicy", "MAGICPolicy", "IC3NetPolicy", "CommNetPolicy"):
        assert getattr(bepal_policies, name) is getattr(common_policies, name)


def test_no_module_outside_the_env_package_asks_for_an_env_class():
    """What a game can do is a flag on it (``has_belief_grid``, ``has_teacher``), not its class."""
    env_classes = {"PredatorPrey", "TrafficJunction", "Warehouse", "Football"}
    found = []
    for path in ZOO.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance" and len(node.args) == 2:
                names = {n.id for n in ast.walk(node.args[1]) if isinstance(n, ast.Name)}
                names |= {n.attr for n in ast.walk(node.args[1]) if isinstance(n, ast.Attribute)}
                if names & env_classes:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not found


def markdown_files() -> list[Path]:
    """The repository's own Markdown files (not those of build outputs, caches or an environment inside it)."""

    def foreign(part: str) -> bool:
        return part.startswith(".") or part in ("build", "dist", "node_modules", "site-packages") or part.endswith(".egg-info")

    return sorted(p for p in ROOT.rglob("*.md") if not any(foreign(part) for part in p.relative_to(ROOT).parts[:-1]))


LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_of_the_docs_resolves(path):
    broken = []
    for target in LINK.findall(path.read_text()):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):  # web addresses, anchors in the same page
            continue
        file = target.split("#", 1)[0]
        if not (path.parent / file).exists():
            broken.append(target)
    assert not broken, f"{path.relative_to(ROOT)} links to missing {broken}"


# A results page's prose quotes figures that its commands write elsewhere; quoted by hand, they go stale.
RESULTS = os.path.join(ROOT, "docs", "results")
INTERVAL = re.compile(r"(-?\d+\.\d+) \[(-?\d+\.\d+), (-?\d+\.\d+)\]")
PER_SEED = re.compile(r"\((-?\d+\.\d+)(?: / (-?\d+\.\d+))+\)")


def _generated(folder: str, sources: tuple[str, ...] = ()) -> tuple[str, set[str]]:
    """The tables a results folder's commands wrote (``*.md`` but the README, and the ``sources`` folders' and
    files': the page, another experiment's tables) and their scores, formatted as the tables print them."""
    folders = [folder, *(os.path.join(ROOT, s) for s in sources if os.path.isdir(os.path.join(ROOT, s)))]
    pages = [p for f in folders for p in glob.glob(os.path.join(f, "*.md")) if not p.endswith("README.md")]
    pages += [os.path.join(ROOT, s) for s in sources if s.endswith(".md")]
    tables = "".join(open(p).read() for p in pages)
    scores = set()
    for path in [p for f in folders for p in glob.glob(os.path.join(f, "scores*.csv"))]:
        with open(path) as file:
            for row in csv.DictReader(file):
                scores.update(f"{float(row[mode]):.2f}" for mode in ("stochastic", "greedy") if row.get(mode))
    from bepal_zoo.analysis.paper_values import PAPER_TABLE1  # the paper's own figures may be quoted too

    scores.update(f"{value:.2f}" for cells in PAPER_TABLE1.values() for value in cells.values())
    return tables, scores


@pytest.mark.parametrize(
    "experiment, sources",
    [
        ("paper-protocol", ()),
        ("pp-zoo", ("benchmark.md",)),
        ("graph-pp", ("benchmark.md", "docs/results/pp-zoo")),
    ],
)
def test_a_results_page_quotes_only_figures_its_tables_hold(experiment, sources):
    folder = os.path.join(RESULTS, experiment)
    text = open(os.path.join(folder, "README.md")).read()
    tables, scores = _generated(folder, sources)
    stale = [m.group(0) for m in INTERVAL.finditer(text) if m.group(0) not in tables]
    for group in PER_SEED.finditer(text):
        stale += [value for value in re.findall(r"-?\d+\.\d+", group.group(0)) if value not in scores]
    assert not stale, f"{experiment}/README.md quotes figures none of its tables or scores hold: {stale}"
