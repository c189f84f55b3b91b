"""One JSON helper: numpy values, complex numbers and non-finite floats made JSON-safe."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["to_jsonable", "dumps", "write"]


def to_jsonable(o: Any) -> Any:
    """Plain JSON types: arrays become lists, NaN becomes null, +-inf the strings "inf"/"-inf",
    complex numbers [re, im].

    Parameters
    ----------
    o : object
        Any value (nested dicts, lists, numpy arrays and scalars).
    """
    if isinstance(o, dict):
        return {str(k): to_jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [to_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return to_jsonable(o.tolist())
    if isinstance(o, (bool, np.bool_)):
        return bool(o)
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else (None if math.isnan(f) else ("inf" if f > 0 else "-inf"))
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, (complex, np.complexfloating)):
        return [float(o.real), float(o.imag)]
    return o


def dumps(o: Any, *, indent: int | None = 2) -> str:
    """JSON text of ``o`` (numpy values and non-finite numbers as this module writes them).

    Parameters
    ----------
    o : object
        Any value :func:`to_jsonable` takes.
    indent : int, optional
        Indentation; None for one line.
    """
    return json.dumps(to_jsonable(o), indent=indent)


def write(path: str | Path, o: Any) -> None:
    """Write ``o`` as JSON to ``path``.

    Parameters
    ----------
    path : str or Path
        The file written.
    o : object
        Any value :func:`to_jsonable` takes.
    """
    Path(path).write_text(dumps(o) + "\n")
