"""Plan overrides: FIELD=VALUE changes to a scripted plan, checked against its fields.

Plan overrides (`parse_plan_overrides`, `override_plan`) let an evaluation try one
change to a plan, e.g. a lower hover, on the same episodes: the probe of what
limits a teacher, without editing code.
"""

import ast
import dataclasses
import math
from typing import Dict, Iterable, Optional, Tuple

from synergy_suite.experts import plans

_PLAN_FIELDS = {f.name: f for f in dataclasses.fields(plans.RelocatePlan)}


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _coerce(name: str, value):
    """`value` as RelocatePlan's field `name` holds it, or a ValueError naming both."""
    kind = _PLAN_FIELDS[name].type
    optional = kind in (Optional[float], Optional[Tuple[float, ...]])
    if value is None and optional:
        return None
    if kind is bool and isinstance(value, bool):
        return value
    if kind is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if kind in (float, Optional[float]) and _is_number(value) and math.isfinite(value):
        return float(value)
    if (kind == Optional[Tuple[float, ...]] and isinstance(value, (tuple, list)) and value
            and all(_is_number(v) and math.isfinite(v) for v in value)):
        return tuple(float(v) for v in value)
    wanted = {bool: "True or False", int: "an integer", float: "a finite number",
              Optional[float]: "a finite number or None",
              Optional[Tuple[float, ...]]: "a tuple of finite numbers or None"}[kind]
    raise ValueError(f"plan override {name}={value!r}: {name} takes {wanted}")


def parse_plan_overrides(texts: Iterable[str]) -> Dict[str, object]:
    """{field: value} from FIELD=VALUE texts (VALUE a Python literal), checked
    against RelocatePlan's fields and their types; a field given twice is an error."""
    overrides: Dict[str, object] = {}
    for text in texts:
        name, sep, literal = text.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ValueError(f"plan override {text!r} is not FIELD=VALUE")
        if name not in _PLAN_FIELDS:
            raise ValueError(f"plan override {text!r}: no plan field {name!r}; known: "
                             f"{', '.join(_PLAN_FIELDS)}")
        if name in overrides:
            raise ValueError(f"plan override {name} is given twice")
        try:
            value = ast.literal_eval(literal.strip())
        except (ValueError, SyntaxError) as e:
            raise ValueError(f"plan override {text!r}: {literal.strip()!r} is not a "
                             "Python literal") from e
        overrides[name] = _coerce(name, value)
    return overrides


def override_plan(plan, overrides: Dict[str, object]):
    """`plan` (a RelocatePlan) with `overrides` replacing those fields; the plan's own
    checks run again (ValueError)."""
    if not overrides:
        return plan
    if isinstance(plan, plans.RelocatePlan):
        return dataclasses.replace(plan, **overrides)
    raise TypeError(f"not a scripted plan: {type(plan).__name__}")


def describe_overrides(overrides: Dict[str, object]) -> str:
    """The overrides as one compact, re-enterable text: `hover=0.05 closure=0.8`."""
    return " ".join(f"{k}={v!r}".replace(" ", "") for k, v in overrides.items())
