"""What code shapes learning, and its fingerprint: a run records the hash of each learning module's syntax tree
(``code.yml``) and refuses to continue under other code (:func:`bepal_zoo.common.run_folder.check_unchanged`)."""

from __future__ import annotations

import ast
import functools
import hashlib
from pathlib import Path

import bepal_envs

# What shapes learning: the algorithm and policies, their networks, buffers and gradient exchange, and the
# simulators. The settings plumbing (reading YAML, presets, schedules) is checked through what it produces,
# the recorded settings; evaluation, logging and run-folder code may change under a running campaign, and so
# may the envs' one-game PettingZoo face, which training never steps, and the settings checks, which only
# accept or refuse a value (NOT_LEARNING_CODE). A module that leaves the fingerprint is not compared for runs
# that recorded it.
_ZOO = Path(__file__).resolve().parent.parent
_ENVS = Path(bepal_envs.__file__).resolve().parent
_COMMON = _ZOO / "common"
LEARNING_CODE = (
    _ZOO / "bepal",
    *(_COMMON / name for name in ("belief.py", "buffers.py", "comm.py", "distributed.py", "policies.py", "type_aliases.py")),
    _ENVS,
)
NOT_LEARNING_CODE = (_ENVS / "parallel_env.py", _ENVS / "validation.py")
#: versions of a learning module that learn the same: a change that leaves a seeded run bit-identical
#: (``docs/developer.md``) lists its module's old and new hash here, so the runs in progress continue
EQUIVALENT_CODE: dict[str, tuple[frozenset[str], ...]] = {
    # TeamVecEnv.step gives SB3's team rewards, BEPAL trains on step_team's per-agent ones (the same values)
    "bepal_envs/vec_env.py": (frozenset({"c20ea27a6cd802b8", "994e835e2cd7f751"}),),
    # the warm-up's DAgger labels and teacher-free policy gradient are options, off by default
    "bepal_zoo/bepal/bepal.py": (frozenset({"4e9d962bb42787ed", "590d12c8b85b28bf", "eadf51ad4c38aa69"}),),
    # an object action array (core) and a bad n_envs (registry) are one clear error; valid input steps the same;
    # the config checks moved to validation.py (core imports them from there)
    "bepal_envs/core.py": (frozenset({"943c46666d145fdd", "eb3ca74a65ae12a9", "90cc6cd2c3ef2377"}),),
    "bepal_envs/registry.py": (frozenset({"5ef5749a3e112b37", "90a32b3066120641", "25a8ee52ccb24a81"}),),
    # MAGIC's [h ; messages] as policy.head_features, which the belief analyses read too (the same computation)
    "bepal_zoo/common/policies.py": (frozenset({"b12b0927e328fb10", "4c4363c0bf7b3461"}),),
}


def same_learning(name: str, recorded: str | None, current: str) -> bool:
    """Whether module ``name`` recorded as ``recorded`` learns as ``current`` does (equal, or listed as equivalent)."""
    return recorded == current or any({recorded, current} <= group for group in EQUIVALENT_CODE.get(name, ()))


def code_fingerprint(paths: tuple[Path, ...] = LEARNING_CODE) -> dict[str, str]:
    """``{module path: hash}`` of the learning code, from its syntax tree without docstrings: comments,
    formatting and docstrings may change under a running campaign, code may not."""
    files = sorted(f for p in paths for f in ([p] if p.is_file() else p.rglob("*.py")) if f not in NOT_LEARNING_CODE)
    return {_module_name(f): _tree_hash(f) for f in files}


def _module_name(path: Path) -> str:
    for root in (_ZOO, _ENVS):
        if path.is_relative_to(root):
            return str(Path(root.name) / path.relative_to(root))
    return str(path)


# Methods that build a model from a file rather than train one: how a zip is read (safely) may change under
# a running campaign; what is loaded into the model (set_parameters) still counts.
NOT_LEARNING_METHODS = ("load",)


def _tree_hash(path: Path) -> str:
    return _source_tree_hash(path.read_text())


@functools.lru_cache(maxsize=256)
def _source_tree_hash(source: str) -> str:
    """The hash of a module's syntax tree (parsing the learning code took ~0.6 s per fingerprint, twice per run
    start: the tests start many runs in one process), cached on the source text itself."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            node.body = [n for n in node.body if not (isinstance(n, ast.FunctionDef) and n.name in NOT_LEARNING_METHODS)] or [
                ast.Pass()
            ]
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            if isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]  # type: ignore[attr-defined]
    return hashlib.sha256(ast.dump(tree).encode()).hexdigest()[:16]
