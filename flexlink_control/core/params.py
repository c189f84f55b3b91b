"""Parameters: the declaration of one (:class:`ParamSpec`), its validation, and loading.

The schemas themselves (which parameters each node has) are in :mod:`.schema`; each node's
parameters are declared from them, and the offline tools read the same names from the same YAML
files.  Matrices are row-major 1-D arrays (ROS parameters cannot be
nested lists).  ``load_params_file`` reads a ROS 2 parameters file
(``node_name: ros__parameters: {...}``, ``/**`` wildcards accepted) into a
flat ``{dotted.name: value}`` dict, exactly what rclpy would declare.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import KW_ONLY, MISSING, dataclass, fields
from pathlib import Path
from typing import Any

import yaml

from flexlink_control.core.errors import ConfigError

__all__ = [
    "ParamSpec",
    "bounds",
    "coerce",
    "dump_params_file",
    "flatten",
    "load_params_file",
    "merge_defaults",
    "params_file_sections",
    "section",
    "section_matches",
    "strip_node_params",
    "unknown_parameter",
]


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: type (from the default), unit, read-only flag and what values are allowed.

    ``lo``/``hi`` bound a number or every element of an array (``lo_open``/``hi_open``
    make the bound strict); ``choices`` lists the allowed strings; ``length`` is the
    exact length of an array (cross-parameter lengths, such as N being v x v, are
    checked where the design is built). Doubles must be finite unless ``finite`` is
    False. :func:`coerce` enforces all of it with a one-line error.
    """

    name: str
    default: Any
    description: str
    _: KW_ONLY  # everything below by name (a bare True said nothing at the call)
    unit: str = ""
    read_only: bool = False
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] | None = None
    length: int | None = None
    finite: bool = True
    nonempty: bool = False
    #: a double that also accepts a list of doubles (one value per item, e.g. per mode)
    per_item: bool = False

    @property
    def kind(self) -> str:
        """The parameter's type: bool, int, double, string, double_array or string_array."""
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "int"
        if isinstance(d, float):
            return "double"
        if isinstance(d, str):
            return "string"
        if isinstance(d, list):
            if d and all(isinstance(x, str) for x in d):
                return "string_array"
            return "double_array"
        raise TypeError(self.name)

    @property
    def allowed(self) -> str:
        """What values are allowed, in words (for the docs and the error messages)."""
        parts = []
        if self.choices:
            parts.append("one of " + ", ".join(repr(c) for c in self.choices))
        if self.lo is not None and self.hi is not None:
            parts.append(
                f"{'(' if self.lo_open else '['}{self.lo:g}, "
                f"{self.hi:g}{')' if self.hi_open else ']'}"
            )
        elif self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        elif self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        if self.length is not None:
            parts.append(f"{self.length} values")
        if self.nonempty:
            parts.append("not empty")
        if (
            self.kind in ("double", "double_array")
            and self.finite
            and self.lo is None
            and self.hi is None
        ):
            parts.append("finite")
        return "; ".join(parts)


def section(kind, p, prefix: str, /, **given):
    """The dataclass ``kind`` from a section of validated flat parameters: each field ``f`` is
    ``p[prefix + f]`` (a list as a tuple), except the fields ``given`` by the caller (computed
    or renamed). A field with a default may be absent from ``p``; one without is a KeyError
    naming the parameter (a field renamed away from its parameter does not pass silently).

    Parameters
    ----------
    kind : type
        A dataclass whose field names are the section's parameter names.
    p : mapping
        Validated flat parameters.
    prefix : str
        The section's prefix, with its dot (``"control."``; ``""`` for top-level names).
    **given
        Field values that are not read from ``p``.
    """
    kw = dict(given)
    for f in fields(kind):
        if f.name in kw or not f.init:
            continue
        name = prefix + f.name
        if name in p:
            v = p[name]
            kw[f.name] = tuple(v) if isinstance(v, list) else v
        elif f.default is MISSING and f.default_factory is MISSING:
            raise KeyError(f"{kind.__name__}.{f.name}: no parameter {name}")
    return kind(**kw)


def bounds(lo=None, hi=None, *, lo_open=False, hi_open=False) -> dict:
    """Keyword arguments of :class:`ParamSpec` for the range [lo, hi] (``*_open``: strict).

    Parameters
    ----------
    lo, hi : float, optional
        The range's ends (None: unbounded).
    lo_open, hi_open : bool
        Whether the end itself is excluded.
    """
    return {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open}


def flatten(tree: dict, prefix: str = "") -> dict:
    """A nested dict as dotted keys (``{"a": {"b": 1}}`` to ``{"a.b": 1}``).

    Parameters
    ----------
    tree : dict
        Nested parameters.
    prefix : str
        Prefixed to every name.
    """
    out: dict = {}
    for k, v in tree.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, name + "."))
        else:
            out[name] = v
    return out


def load_params_file(path: str | Path, node_name: str) -> dict:
    """Flat parameters of ``node_name`` from a ROS 2 parameters file.

    Sections ``/**``, ``node_name`` and ``/node_name`` are merged in that
    order (later wins), as rcl does for a node without namespace.

    Parameters
    ----------
    path : str or Path
        The parameters file.
    node_name : str
        The node's name.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read parameters file {p}: {exc.strerror}") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(
            f"parameters file {p} is not valid YAML: {str(exc).splitlines()[0]}"
        ) from None
    if not isinstance(doc, dict):
        raise ConfigError(f"parameters file {p} must map node names to 'ros__parameters'")
    found = False
    out: dict = {}
    for key in ("/**", node_name, "/" + node_name):
        sec = doc.get(key)
        if sec is None:
            continue
        if not isinstance(sec, dict) or "ros__parameters" not in sec:
            raise ConfigError(f"section {key!r} of {p} has no 'ros__parameters'")
        found = True
        out.update(flatten(sec["ros__parameters"] or {}))
    if not found:
        raise ConfigError(
            f"parameters file {p} has no section for node {node_name!r} (sections: "
            f"{', '.join(map(str, doc))})"
        )
    return out


def dump_params_file(params: dict, node_name: str) -> str:
    """Flat ``{dotted.name: value}`` parameters as a ROS 2 parameters file for ``node_name``
    (``/**`` for every node), the inverse of :func:`load_params_file`.

    Parameters
    ----------
    params : dict
        Flat parameters.
    node_name : str
        The node's section (/** for every node).
    """
    tree: dict = {}
    for name, value in params.items():
        node = tree
        *parents, leaf = name.split(".")
        for q in parents:
            node = node.setdefault(q, {})
        node[leaf] = value
    return yaml.safe_dump(
        {node_name: {"ros__parameters": tree}}, sort_keys=False, default_flow_style=None, width=120
    )


def unknown_parameter(name: str, known) -> ConfigError:
    """The error for a parameter name no schema knows, with the closest known name.

    The one wording of this refusal: the offline tools (:func:`merge_defaults`) and the nodes
    (start-up and set-parameters at run time) all use it.

    Parameters
    ----------
    name : str
        The unknown name.
    known : iterable of str
        The names the schema knows.
    """
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return ConfigError(f"unknown parameter {name!r}{hint}")


def _section_pattern(key: str) -> re.Pattern:
    """The node-name wildcards of rcl: ``*`` one name token, ``**`` any number of tokens."""
    key = key if key.startswith("/") else "/" + key
    out = ""
    for tok in key.strip("/").split("/"):
        if tok == "**":
            out += "(/[^/]+)*"
        else:
            out += "/" + re.escape(tok).replace(r"\*", "[^/]+")
    return re.compile(out + "$")


def section_matches(key: str, fully_qualified_name: str) -> bool:
    """Whether the section ``key`` of a parameters file applies to the node
    ``fully_qualified_name`` (``/ns/name``), as rcl matches it (``/**``, ``/*/name``, ``name``).

    Parameters
    ----------
    key : str
        The section's key.
    fully_qualified_name : str
        The node's /ns/name.
    """
    return bool(_section_pattern(str(key)).match(fully_qualified_name))


def params_file_sections(path: str | Path) -> list[str]:
    """The node sections of a ROS 2 parameters file (its top-level keys).

    Parameters
    ----------
    path : str or Path
        The parameters file.
    """
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError):
        return []  # rcl reports an unreadable file itself, before the node exists
    return [str(k) for k in doc] if isinstance(doc, dict) else []


def merge_defaults(schema: list[ParamSpec], given: dict, *, strict: bool = True) -> dict:
    """Schema defaults overridden by ``given``; unknown names and wrong types are errors.

    Parameters
    ----------
    schema : list of ParamSpec
        The node's schema.
    given : dict
        Flat parameters given.
    strict : bool
        Refuse names the schema does not know.
    """
    specs = {s.name: s for s in schema}
    out = {s.name: s.default for s in schema}
    for name, value in given.items():
        if name not in specs:
            if strict:
                raise unknown_parameter(name, specs)
            continue
        out[name] = _coerce(specs[name], value)
    return out


def coerce(spec: ParamSpec, value: Any) -> Any:
    """``value`` checked against and converted to the type of ``spec``.

    Parameters
    ----------
    spec : ParamSpec
        The parameter's spec.
    value : object
        The value given.
    """
    return _coerce(spec, value)


def _coerce(spec: ParamSpec, value: Any) -> Any:
    value = _coerce_type(spec, value)
    _check_allowed(spec, value)
    return value


def _refuse(spec: ParamSpec, value: Any, why: str) -> ConfigError:
    shown = (
        repr(value) if not isinstance(value, list) or len(value) <= 8 else f"[{len(value)} values]"
    )
    return ConfigError(
        f"parameter {spec.name} = {shown} is refused: {why} (allowed: {spec.allowed or spec.kind})"
    )


def _check_allowed(spec: ParamSpec, value: Any) -> None:
    if spec.choices is not None and value not in spec.choices:
        raise _refuse(spec, value, "not one of the choices")
    if isinstance(value, list):
        if spec.length is not None and len(value) != spec.length:
            raise _refuse(spec, value, f"{len(value)} values instead of {spec.length}")
        if spec.nonempty and (not value or any(not x for x in value)):
            raise _refuse(spec, value, "empty")
        items = value if spec.kind == "double_array" or spec.per_item else []
    else:
        if spec.nonempty and not value:
            raise _refuse(spec, value, "empty")
        items = [value] if spec.kind in ("double", "int") else []
    for x in items:
        if spec.finite and not math.isfinite(x):
            raise _refuse(spec, value, "not finite")
        if spec.lo is not None and (x < spec.lo or (spec.lo_open and x == spec.lo)):
            raise _refuse(spec, value, f"below the lower bound {spec.lo:g}")
        if spec.hi is not None and (x > spec.hi or (spec.hi_open and x == spec.hi)):
            raise _refuse(spec, value, f"above the upper bound {spec.hi:g}")


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _as_bool(spec: ParamSpec, value: Any) -> Any:
    return value if isinstance(value, bool) else _NOT_OF_TYPE


def _as_int(spec: ParamSpec, value: Any) -> Any:
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        return _NOT_OF_TYPE
    return value


def _as_double(spec: ParamSpec, value: Any) -> Any:
    if spec.per_item and isinstance(value, (list, tuple)):
        if not value or not all(_number(x) for x in value):
            raise ConfigError(
                f"parameter {spec.name} must be a double or a non-empty list of doubles; "
                f"got {value!r}"
            )
        return [float(x) for x in value]
    return float(value) if _number(value) else _NOT_OF_TYPE


def _as_string(spec: ParamSpec, value: Any) -> Any:
    return value if isinstance(value, str) else _NOT_OF_TYPE


def _as_string_array(spec: ParamSpec, value: Any) -> Any:
    if isinstance(value, (list, tuple)) and all(isinstance(x, str) for x in value):
        return list(value)
    return _NOT_OF_TYPE


def _as_double_array(spec: ParamSpec, value: Any) -> Any:
    if isinstance(value, (list, tuple)) and all(_number(x) for x in value):
        return [float(x) for x in value]
    return _NOT_OF_TYPE


_NOT_OF_TYPE = object()
_COERCE = {
    "bool": _as_bool,
    "int": _as_int,
    "double": _as_double,
    "string": _as_string,
    "string_array": _as_string_array,
}


def _coerce_type(spec: ParamSpec, value: Any) -> Any:
    out = _COERCE.get(spec.kind, _as_double_array)(spec, value)
    if out is _NOT_OF_TYPE:
        raise ConfigError(f"parameter {spec.name} must be of type {spec.kind}; got {value!r}")
    return out


def strip_node_params(params: dict, node_schema: list[ParamSpec]) -> dict:
    """The parameters of a node's file without its node-only ones (and use_sim_time).

    One parameters file serves the node and the offline tools: these keys
    configure the node (executor, safety, real time), not the design or the plant.

    Parameters
    ----------
    params : dict
        Flat parameters of a node's file.
    node_schema : list of ParamSpec
        The node-only parameters.
    """
    names = {s.name for s in node_schema} | {"use_sim_time"}
    return {k: v for k, v in params.items() if k not in names}
