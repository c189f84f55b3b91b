"""flexlink_control.core.parameters.schema: the parameter schemas of the nodes and the design."""

from __future__ import annotations

from flexlink_control.core.parameters import schema as S


def _names(specs):
    return [p.name for p in specs]


def test_names_are_unique_and_the_node_and_design_parts_disjoint():
    for design, node in (
        (S.FO_SMC_PARAMS, S.FO_SMC_NODE_PARAMS),
        (S.PLANT_PARAMS, S.PLANT_NODE_PARAMS),
    ):
        d, n = _names(design), _names(node)
        assert len(set(d)) == len(d) and len(set(n)) == len(n)
        assert not set(d) & set(n), set(d) & set(n)
    for sch in (S.EXCITE_PARAMS, S.BASELINE_PARAMS):
        assert len(set(_names(sch))) == len(sch)


def test_the_arm_is_described_alike_on_both_sides():
    """The model and actuator parameters are the same specs for fo_smc and plant_sim: one
    description of the arm, so a fragment from flexlink identify fits either node."""
    fo = {p.name: p for p in S.FO_SMC_PARAMS}
    pl = {p.name: p for p in S.PLANT_PARAMS}
    for spec in S.MODEL_PARAMS:
        assert fo[spec.name] is spec and pl[spec.name] is spec


def test_every_parameter_is_described():
    for sch in (
        S.FO_SMC_PARAMS,
        S.FO_SMC_NODE_PARAMS,
        S.PLANT_PARAMS,
        S.PLANT_NODE_PARAMS,
        S.EXCITE_PARAMS,
        S.BASELINE_PARAMS,
    ):
        for p in sch:
            d = p.description.strip()
            # more than the name: "pd: kp" says nothing
            leaf = p.name.rsplit(".", 1)[-1]
            assert d and d.rsplit(":", 1)[-1].strip() != leaf and "  " not in d, (p.name, d)
