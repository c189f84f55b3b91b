"""The bad values of a parameter that its type and range let a test name (schema tests, and the
nodes' refusal of them)."""

from __future__ import annotations

import math

from flexlink_control.core.params import ParamSpec


def bad_values(spec: ParamSpec) -> list:
    """The bad values a parameter's type and declared range allow us to name."""
    k = spec.kind
    out: list = []
    if k == "double" and spec.per_item:  # a double or a list of them (one per item)
        out += [math.nan, math.inf, -math.inf, "abc", [], ["a"], [math.nan]]
        if spec.hi is not None:
            out.append([spec.hi, spec.hi + 1.0])
    elif k == "double":
        out += [math.nan, math.inf, -math.inf, "abc", [1.0]]
    elif k == "int":
        out += [1.5, "abc", True]
    elif k == "bool":
        out += ["yes", 1]
    elif k == "string":
        out += [3.0, ["a"]]
        if spec.choices:
            out.append("bogus")
        if spec.nonempty:
            out.append("")
    elif k == "string_array":
        out += [[1.0], "hub"]
        if spec.nonempty:
            out += [[], [""]]
    elif k == "double_array":
        n = spec.length or max(1, len(spec.default))
        out += [[math.nan] * n, [math.inf] * n, "abc", ["a"] * n]
        if spec.length is not None:
            out.append([0.0] * (spec.length + 1))
    if k in ("double", "int", "double_array"):
        wrap = (
            (lambda x: [x] * (spec.length or max(1, len(spec.default))))
            if k == "double_array"
            else (lambda x: x)
        )
        cast = int if k == "int" else float
        if spec.lo is not None:
            below = (
                spec.lo
                if spec.lo_open
                else spec.lo - (1 if k == "int" else max(1.0, abs(spec.lo)))
            )
            out.append(wrap(cast(below)))
        if spec.hi is not None:
            above = (
                spec.hi
                if spec.hi_open
                else spec.hi + (1 if k == "int" else max(1.0, abs(spec.hi)))
            )
            out.append(wrap(cast(above)))
        if k != "int":
            out.append(wrap(1e300))  # absurd magnitude
    return out
