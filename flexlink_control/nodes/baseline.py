"""baseline: a baseline control law on fo_smc's topics, parameters style and guards.

``law`` picks PD, PD with a ZV or ZVD shaper, LQG (or FO-SMC itself) with the parameters of
``config/baselines.yaml`` (tuned for FO-SMC's objective, docs/comparison.md); the arm (model,
rate, torque limit, reference, joints) comes from ``controller_file`` (the installed
``config/fo_smc.yaml`` by default), so that a hardware user compares on their own arm:

    ros2 run flexlink_control baseline --ros-args --params-file config/baselines.yaml -p law:=lqg

Topics, lifecycle (``autostart``), watchdog, bad-sample rejection, position limits, the source
lock on ``/joint_states`` and ``/diagnostics`` are fo_smc's (:class:`FoSmcNode`); ``~/signals``
has fo_smc's names (sigma is the law's tracking signal). ``smc_full_state`` needs the true state
and runs in simulation only (``flexlink compare``).
"""

from __future__ import annotations

import sys

from flexlink_control.core.parameters.schema import BASELINE_PARAMS, FO_SMC_NODE_PARAMS
from flexlink_control.nodes.fo_smc import Built, FoSmcNode
from flexlink_control.nodes.fo_smc import main as _main

__all__ = ["BaselineNode", "main"]


class BaselineNode(FoSmcNode):
    """fo_smc's node with a baseline law (baseline.law) in place of FO-SMC."""

    NODE_NAME = "baseline"
    SCHEMA = BASELINE_PARAMS + FO_SMC_NODE_PARAMS
    LOOP_NAME = "baseline control loop"

    def _build(self, params: dict):
        from flexlink_control.core.assembly import build_design, build_reference
        from flexlink_control.core.assembly.registry import build_law
        from flexlink_control.core.parameters.config import ControllerConfig
        from flexlink_control.sim.loader import controller_params

        law = params["law"]
        cfg = ControllerConfig.from_params(controller_params(params["controller_file"] or None))
        design = build_design(cfg)
        own = {k.split(".", 1)[1]: v for k, v in params.items() if k.startswith(law + ".")}
        ctrl = build_law(law, design, cfg, own)
        ref = None if cfg.reference.mode == "topic" else build_reference(cfg, design)
        self._law_summary = f"{law} " + ", ".join(f"{k} {v:g}" for k, v in own.items())
        # the shell reads the joint names from the node's parameters: the arm's file has them
        params.update({"joints.hub": cfg.joints.hub, "joints.tip": cfg.joints.tip})
        return Built.of(cfg, design, ctrl, ref)  # cfg: the consistency monitor's arm

    def _log_configured(self, ctrl, wd: float) -> None:
        self.get_logger().info(
            f"law {self._law_summary}; arm from "
            f"{self.params['controller_file'] or 'the installed config/fo_smc.yaml'}; u_max "
            f"{ctrl.u_max} N m; watchdog {wd * 1e3:g} ms"
        )


def main(args=None) -> int:
    """Run the baseline node (``ros2 run flexlink_control baseline``).

    Parameters
    ----------
    args : list of str, optional
        The ROS arguments; None for the process's.
    """
    return _main(args, node_class=BaselineNode)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
