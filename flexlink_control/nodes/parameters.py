"""Parameters set while fo_smc runs (``ros2 param set``, a parameter service): a change is
coerced by the schema, the design rebuilt and verified, and taken at the next sample; one the
running configuration cannot follow (the reference's) is refused with what to do instead.

A mixin of :class:`flexlink_control.nodes.fo_smc.FoSmcNode`: the attributes it uses are the
node's.
"""

from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult

from flexlink_control.core.errors import FlexlinkError
from flexlink_control.core.params import coerce

__all__ = ["ParameterChanges"]


class ParameterChanges:
    """The node's parameter callback: a change verified, or refused with its reason."""

    def _on_set_parameters(self, params) -> SetParametersResult:
        changed = {}
        for prm in params:
            if prm.name not in self.params:
                continue
            v = prm.value
            if v is not None and not isinstance(v, (str, bool, int, float)):
                v = list(v)
            try:
                changed[prm.name] = coerce(self._specs[prm.name], v)
            except FlexlinkError as exc:
                return SetParametersResult(successful=False, reason=f"rejected: {exc}")
        if not changed:
            return SetParametersResult(successful=True)
        fixed = sorted(k for k in changed if k.startswith("reference."))
        if fixed and self.loop is not None:
            # the reference's subscriptions, plan and the monitor's envelope are made at
            # configure: a change now would be accepted and not followed
            return SetParametersResult(
                successful=False,
                reason=f"rejected: {', '.join(fixed)} cannot change while configured: send a "
                "goal on ~/goal (a planned move), publish on ~/reference (reference.mode: "
                "topic), or set it and configure again (deactivate, cleanup, configure)",
            )
        if self._replan is not None and self.loop is not None:
            return SetParametersResult(
                successful=False,
                reason="rejected: a re-planned move (reference.replan) keeps its law while "
                "configured: set it and configure again (deactivate, cleanup, configure)",
            )
        new = dict(self.params)
        new.update(changed)
        try:
            b = self._build(new)
        except (FlexlinkError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=f"rejected: {exc}")
        self.params = new
        self._adopt(b)
        if self.loop is not None:
            with self._lock:
                self.loop.replace_controller(b.law)  # continues from the last measurement
                self.design, self.reference = b.design, b.reference
            self.get_logger().info(
                f"parameters changed ({', '.join(sorted(changed))}): design re-verified, observer "
                "re-initialised"
            )
        return SetParametersResult(successful=True)
