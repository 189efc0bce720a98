"""The checks every setting passes: env configs, the zoo's hyperparameters and its campaign plans.

A :class:`Rule` is what a setting may be, a test of its value and the words naming the valid values; a bad
value is one line in one style, ``<setting> must be <valid values>, got <value>``, and a bad name is
``Unknown <kind> <name>; valid choices: ...`` (:func:`choice_error`). The rules are built from a few parts::

    integer(at_least=1)                                  # an integer >= 1
    one_of(integer(at_least=1), NULL)                    # an integer >= 1 or null
    one_of(number(above=0), NULL).noting("no clipping")  # a finite number > 0 or null (no clipping)

This is the lowest layer (``bepal_zoo`` builds on it; it imports nothing of the zoo). It only accepts or
refuses a value, so it is no learning code: a setting it lets through is recorded and compared as such.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable
from typing import Any

import numpy as np


def choice_error(kind: str, value: Any, choices: Any) -> ValueError:
    """A ``ValueError`` naming the bad value and the valid choices."""
    return ValueError(f"Unknown {kind} {value!r}; valid choices: {', '.join(map(str, sorted(choices)))}")


def check_choice(kind: str, value: Any, choices: tuple[Any, ...]) -> None:
    if value not in choices:
        raise choice_error(kind, value, choices)


def is_integer(value: Any) -> bool:
    """An integer (numpy's too), not a bool: YAML's ``true`` is no count."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)


def is_number(value: Any) -> bool:
    """A finite real number, not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_) and math.isfinite(value)


@dataclasses.dataclass(frozen=True)
class Rule:
    """What a setting may be: ``accepts`` tests a value, ``expected`` names the valid values for the error."""

    accepts: Callable[[Any], bool]
    expected: str

    def check(self, name: str, value: Any) -> None:
        """Raise ``<name> must be <expected>, got <value>`` unless ``value`` passes."""
        if not self.accepts(value):
            raise ValueError(f"{name} must be {self.expected}, got {value!r}")

    def noting(self, note: str) -> Rule:
        """The same rule, its valid values followed by ``(note)``: what a value means, e.g. ``0: the default``."""
        return Rule(self.accepts, f"{self.expected} ({note})")


def one_of(*rules: Rule) -> Rule:
    """A value any of ``rules`` accepts: ``a, b or c``."""
    words = [rule.expected for rule in rules]
    expected = words[0] if len(words) == 1 else f"{', '.join(words[:-1])} or {words[-1]}"
    return Rule(lambda value: any(rule.accepts(value) for rule in rules), expected)


def _bounds(at_least: float | None, at_most: float | None, above: float | None = None) -> str:
    if at_least is not None and at_most is not None and above is None:
        return f" in [{at_least}, {at_most}]"
    parts = [f"> {above}"] if above is not None else []
    parts += [f">= {at_least}"] if at_least is not None else []
    parts += [f"<= {at_most}"] if at_most is not None else []
    return f" {' and '.join(parts)}" if parts else ""


def _within(value: Any, at_least: float | None, at_most: float | None, above: float | None = None) -> bool:
    return (
        (at_least is None or value >= at_least) and (at_most is None or value <= at_most) and (above is None or value > above)
    )


def integer(at_least: float | None = None, at_most: float | None = None) -> Rule:
    """An integer in ``[at_least, at_most]`` (an open end where None)."""
    return Rule(lambda v: is_integer(v) and _within(v, at_least, at_most), f"an integer{_bounds(at_least, at_most)}")


def number(
    at_least: float | None = None, at_most: float | None = None, above: float | None = None, kind: str = "a finite number"
) -> Rule:
    """A finite number in ``[at_least, at_most]``, or ``> above``; ``kind`` names it (e.g. ``a probability``)."""
    return Rule(lambda v: is_number(v) and _within(v, at_least, at_most, above), f"{kind}{_bounds(at_least, at_most, above)}")


NULL = Rule(lambda v: v is None, "null")
FLAG = Rule(lambda v: isinstance(v, bool | np.bool_), "true or false")
TEXT = Rule(lambda v: isinstance(v, str), "a string")
ANYTHING = Rule(lambda v: True, "any value")


def field_rule(annotation: str, at_least: float | None = None, at_most: float | None = None) -> Rule:
    """The rule of a config dataclass field annotated ``annotation`` (``int``, ``float``, ``bool``, ``str``,
    ``int | None``; others: any value), its numbers in ``[at_least, at_most]``."""
    if annotation == "int":
        return integer(at_least, at_most)
    if annotation == "float":
        return number(at_least, at_most)
    if annotation == "int | None":
        return one_of(NULL, integer(at_least, at_most))
    return {"bool": FLAG, "str": TEXT}.get(annotation, ANYTHING)


def check_fields(config: Any, limits: dict[str, tuple[float | None, float | None]]) -> None:
    """Raise on the first field of ``config`` of the wrong type or outside its ``(low, high)`` limits, naming it.

    Types come from the dataclass annotations (:func:`field_rule`): a YAML ``'12'`` or ``1.5`` for an integer, or
    ``'no'`` for a flag, would otherwise be accepted and misread by the rules.
    """
    for field in dataclasses.fields(config):
        rule = field_rule(str(field.type), *limits.get(field.name, (None, None)))
        rule.check(f"{type(config).__name__}.{field.name}", getattr(config, field.name))
