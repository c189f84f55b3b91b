"""The parameter schema refuses every bad value it can name, at every edge, with one line."""

from __future__ import annotations

import pytest
import yaml

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.parameters.schema import (
    FO_SMC_NODE_PARAMS,
    FO_SMC_PARAMS,
    PLANT_NODE_PARAMS,
    PLANT_PARAMS,
)
from flexlink_control.core.params import coerce, load_params_file, merge_defaults

ALL = FO_SMC_PARAMS + FO_SMC_NODE_PARAMS + PLANT_PARAMS + PLANT_NODE_PARAMS


from paramcases import bad_values  # noqa: E402


def test_every_number_has_a_range_and_every_string_a_rule():
    for s in ALL:
        if s.kind in ("double", "int", "double_array"):
            assert s.lo is not None and s.hi is not None, f"{s.name} has no range"
        # files and the reference topic may be '' (none); plant_sim checks the topic's name itself
        # and the source node may be '' (none named; SourceLock checks a name's form)
        optional = (
            "stats_file",
            "latency_file",
            "trajectory_file",
            "beam_reference_topic",
            "measurement.source_node",
            "reference.plan_file",  # '' unless reference.mode planned (build_reference says so)
        )
        if s.kind == "string" and s.name not in optional:
            assert s.choices or s.nonempty, f"{s.name} has neither choices nor a non-empty rule"


def test_defaults_are_allowed():
    for s in ALL:
        assert coerce(s, s.default) == s.default


@pytest.mark.parametrize("spec", ALL, ids=lambda s: s.name)
def test_every_bad_value_refused_with_the_parameter_named(spec):
    for v in bad_values(spec):
        with pytest.raises(ConfigError, match=rf"^parameter {spec.name}\b") as e:
            coerce(spec, v)
        assert "\n" not in str(e.value)


def test_rate_limit_minus_one_refused():
    spec = next(s for s in FO_SMC_PARAMS if s.name == "control.rate_limit")
    with pytest.raises(
        ConfigError, match=r"control.rate_limit = -1.0 is refused: below the lower bound 0"
    ):
        coerce(spec, -1.0)


def test_zero_rate_refused_before_it_reaches_the_design():
    spec = next(s for s in FO_SMC_PARAMS if s.name == "rate_hz")
    with pytest.raises(ConfigError, match="rate_hz = 0.0 is refused"):
        coerce(spec, 0.0)


@pytest.mark.parametrize(
    "name, value",
    [
        ("control.rate_limit", -1.0),
        ("surface.k1", ".nan"),
        ("reference.mode", "bogus"),
        ("observer.L", "[.inf, 0, 0, 0, 0, 0, 0, 0]"),
        ("safety.tip_limits", "[1.0]"),
    ],
)
def test_parameters_file_refused_on_load(tmp_path, name, value):
    """The parameters-file edge (CLI, builders): the same refusal as the node's."""
    f = tmp_path / "p.yaml"
    head, _, leaf = name.rpartition(".")
    body = f"{leaf}: {value}"
    text = "fo_smc:\n  ros__parameters:\n" + (
        f"    {head}:\n      {body}\n" if head else f"    {body}\n"
    )
    f.write_text(text)
    given = load_params_file(f, "fo_smc")
    assert name in given, yaml.safe_load(text)
    with pytest.raises(ConfigError, match=rf"parameter {name} = .* is refused"):
        merge_defaults(FO_SMC_PARAMS + FO_SMC_NODE_PARAMS, given)


def test_section_reads_a_dataclass_from_its_fields():
    """``section``: each field from ``prefix + name`` (a list as a tuple), the given ones as
    given, a defaulted field may be absent, a field without default and parameter is refused."""
    from dataclasses import dataclass

    from flexlink_control.core.params import section

    @dataclass(frozen=True)
    class S:
        a: float
        b: tuple
        c: str = "x"

    got = section(S, {"s.a": 1.5, "s.b": [1, 2], "t.c": "y"}, "s.")
    assert got == S(1.5, (1, 2), "x")
    assert section(S, {"s.b": []}, "s.", a=2.0) == S(2.0, (), "x")
    with pytest.raises(KeyError, match="S.a: no parameter s.a"):
        section(S, {"s.b": []}, "s.")


def test_every_config_field_is_a_schema_parameter():
    """The configs read by ``section``: every field not computed by its ``from_params`` names a
    parameter of its node's schema (a renamed field or parameter would otherwise take the
    field's default silently). MonitorConfig's hold, history and modal_noise are the monitor's
    fixed settings, not parameters."""
    from dataclasses import fields

    from flexlink_control.core.guards.monitor import MonitorConfig
    from flexlink_control.core.parameters import config as C
    from flexlink_control.core.parameters.schema import (
        FO_SMC_PARAMS,
        PLANT_NODE_PARAMS,
        PLANT_PARAMS,
    )

    ctrl = {s.name for s in FO_SMC_PARAMS + FO_SMC_NODE_PARAMS}
    plant = {s.name for s in PLANT_PARAMS + PLANT_NODE_PARAMS}
    cases = [
        (C.ModelConfig, "model.", ctrl, {"actuator", "tip_sensor"}),
        (C.SurfaceConfig, "surface.", ctrl, {"poles"}),
        (C.ObserverConfig, "observer.", ctrl, set()),
        (C.ControlConfig, "control.", ctrl, {"rate_limit"}),
        (C.ReferenceConfig, "reference.", ctrl, set()),
        (C.RtConfig, "rt.", ctrl, {"cpus"}),
        (MonitorConfig, "monitor.", ctrl, {"hold", "history", "modal_noise"}),
        (C.TimingFaults, "faults.", plant, set()),
        (
            C.PlantConfig,
            "",
            plant,
            {"model", "modes", "faults"}
            | {f"friction_{k}" for k in ("coulomb", "viscous", "stiction")},
        ),
    ]
    for cls, prefix, names, given in cases:
        missing = [
            f.name for f in fields(cls) if f.name not in given and prefix + f.name not in names
        ]
        assert not missing, (cls.__name__, missing)
