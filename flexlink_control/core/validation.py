"""Validation helpers used at the edges of the numerical core.

Each raises a :class:`~flexlink_control.core.errors.FlexlinkError` subclass whose
message names the parameter and says what was expected.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from flexlink_control.core.errors import ModelError

__all__ = ["check_positive", "check_nonnegative", "check_finite_array", "check_matrix"]


def _as_float(name: str, value: Any, exc: type[Exception]) -> float:
    if isinstance(value, bool):
        raise exc(f"{name} must be a number; got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise exc(f"{name} must be a number; got {value!r}") from None
    if math.isnan(v):
        raise exc(f"{name} must be a number; got NaN")
    return v


def check_positive(name: str, value: Any, exc: type[Exception] = ModelError) -> float:
    """``value`` as a float, if finite and > 0; else ``exc`` naming ``name``.

    Parameters
    ----------
    name : str
        The value's name in the error.
    value : object
        The value.
    exc : type
        The exception raised.
    """
    v = _as_float(name, value, exc)
    if not (v > 0.0) or math.isinf(v):
        raise exc(f"{name} must be positive and finite; got {value!r}")
    return v


def check_nonnegative(
    name: str, value: Any, exc: type[Exception] = ModelError, *, allow_inf: bool = False
) -> float:
    """``value`` as a float, if >= 0 and finite (or inf, ``allow_inf``); else ``exc``.

    Parameters
    ----------
    name : str
        The value's name in the error.
    value : object
        The value.
    exc : type
        The exception raised.
    allow_inf : bool
        Accept +inf.
    """
    v = _as_float(name, value, exc)
    if v < 0.0 or (math.isinf(v) and not allow_inf):
        raise exc(f"{name} must be non-negative and finite; got {value!r}")
    return v


def check_finite_array(
    name: str, value: Any, *, ndim: int | None = None, exc: type[Exception] = ModelError
) -> np.ndarray:
    """``value`` as a float array, if every entry is finite (and ``ndim`` as given).

    Parameters
    ----------
    name : str
        The value's name in the error.
    value : object
        The array (anything numpy reads).
    ndim : int, optional
        The dimensions required.
    exc : type
        The exception raised.
    """
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise exc(f"{name} must be an array of numbers; got {value!r}") from None
    if ndim is not None and a.ndim != ndim:
        raise exc(f"{name} must be {ndim}-dimensional; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise exc(f"{name} must hold only finite numbers; got {a.tolist()}")
    return a


def check_matrix(
    name: str, value: Any, shape: tuple[int, int], exc: type[Exception] = ModelError
) -> np.ndarray:
    """A finite 2-D array of the given shape (a 1-D array of the right size is read row-major).

    Parameters
    ----------
    name : str
        The value's name in the error.
    value : object
        The matrix (anything numpy reads).
    shape : (int, int)
        The shape required.
    exc : type
        The exception raised.
    """
    a = check_finite_array(name, value, exc=exc)
    if a.ndim == 1 and a.size == shape[0] * shape[1]:
        a = a.reshape(shape)
    if a.shape != shape:
        raise exc(
            f"{name} has the wrong shape; expected {shape[0]}x{shape[1]} instead of "
            f"{'x'.join(map(str, a.shape)) or 'scalar'}"
        )
    return a
