"""The bad values of a parameter that its type and range let a test name (schema tests, and the
nodes' refusal of them)."""

from __future__ import annotations

import math

from flexlink_control.core.params import ParamSpec


def _type_bad(spec: ParamSpec) -> list:
    """Values of the wrong type or shape for the parameter's kind."""
    k = spec.kind
    if k == "double" and spec.per_item:  # a double or a list of them (one per item)
        out = [math.nan, math.inf, -math.inf, "abc", [], ["a"], [math.nan]]
        if spec.hi is not None:
            out.append([spec.hi, spec.hi + 1.0])
        return out
    if k == "double":
        return [math.nan, math.inf, -math.inf, "abc", [1.0]]
    if k == "int":
        return [1.5, "abc", True]
    if k == "bool":
        return ["yes", 1]
    if k == "string":
        return [3.0, ["a"]] + (["bogus"] if spec.choices else []) + ([""] if spec.nonempty else [])
    if k == "string_array":
        return [[1.0], "hub"] + ([[], [""]] if spec.nonempty else [])
    if k == "double_array":
        n = spec.length or max(1, len(spec.default))
        out = [[math.nan] * n, [math.inf] * n, "abc", ["a"] * n]
        if spec.length is not None:
            out.append([0.0] * (spec.length + 1))
        return out
    return []


def _range_bad(spec: ParamSpec) -> list:
    """Numbers just outside the declared range, and an absurd magnitude."""
    k = spec.kind
    if k not in ("double", "int", "double_array"):
        return []
    n = (spec.length or max(1, len(spec.default))) if k == "double_array" else 1

    def wrap(x):
        return [x] * n if k == "double_array" else x

    cast = int if k == "int" else float
    out = []
    if spec.lo is not None:
        below = (
            spec.lo if spec.lo_open else spec.lo - (1 if k == "int" else max(1.0, abs(spec.lo)))
        )
        out.append(wrap(cast(below)))
    if spec.hi is not None:
        above = (
            spec.hi if spec.hi_open else spec.hi + (1 if k == "int" else max(1.0, abs(spec.hi)))
        )
        out.append(wrap(cast(above)))
    if k != "int":
        out.append(wrap(1e300))  # absurd magnitude
    return out


def bad_values(spec: ParamSpec) -> list:
    """The bad values a parameter's type and declared range allow us to name."""
    return _type_bad(spec) + _range_bad(spec)
