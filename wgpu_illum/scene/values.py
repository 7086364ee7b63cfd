"""How the scene code spells field paths and tests plain values: shared by the reader, the validator and the writer."""

from __future__ import annotations

import json
import math
import numbers
import re

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def key(name) -> str:
    """A table key as the file spells it: bare when it can be, else quoted (TOML = JSON quoting)."""
    name = str(name)
    return name if _BARE_KEY.fullmatch(name) else json.dumps(name)


def join(path: str, name: str) -> str:
    """``path.name``, or ``name`` at the top level."""
    return f"{path}.{name}" if path else name


def fmt_choices(choices) -> str:
    """Allowed values for a message: ``'a', 'b', 'c'``."""
    return ", ".join(repr(c) for c in choices)


def is_array(v) -> bool:
    """A one-dimensional array (NumPy or alike)."""
    shape = getattr(v, "shape", None)
    return isinstance(shape, tuple) and len(shape) == 1


def is_number(v) -> bool:
    """A real number that is not a bool (NumPy's bool_ included)."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and type(v).__name__ != "bool_"


def to_float(v) -> float:
    """``float(v)``, with an integer too big for a float becoming +-inf."""
    try:
        return float(v)
    except OverflowError:
        return math.inf if v > 0 else -math.inf
