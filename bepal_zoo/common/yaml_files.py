"""Reading the YAML files a user gives (plans, ``-conf`` tables, a run folder's records) with one-line errors."""

from __future__ import annotations

import os
from typing import Any

import yaml


def read_yaml(path: str, what: str = "file") -> Any:
    """``yaml.safe_load`` of ``path``; a file that is not valid YAML (or asks for Python objects: ``!!python``
    tags) raises a one-line ``ValueError`` naming it, the line and what to fix."""
    if os.path.isdir(path):
        raise ValueError(f"{what} {path} is a folder, not a YAML file")
    with open(path) as file:
        try:
            return yaml.safe_load(file)
        except yaml.YAMLError as error:
            mark = getattr(error, "problem_mark", None)
            where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
            problem = getattr(error, "problem", None) or str(error).splitlines()[0]
            raise ValueError(f"{what} {path} is not valid YAML{where}: {problem}") from None


def read_yaml_mapping(path: str, what: str = "file") -> dict[str, Any]:
    """:func:`read_yaml` of a file whose top level must be a mapping (an empty file is an empty one)."""
    content = read_yaml(path, what)
    if content is None:
        return {}
    if not isinstance(content, dict):
        raise ValueError(f"{what} {path} must be a YAML mapping (key: value lines), not a {type(content).__name__}")
    return content
