"""excite: the excitation node for identification, on fo_smc's topics and with its guards.

A collocated PD holds the hub about a set angle while a logarithmic chirp or a multisine torque
excites the arm (:mod:`flexlink_control.core.laws.excitation`); after ``excite.hold_after``
seconds of the PD alone the node commands the safe torque, logs what it did and exits with
status 0, so that a script can wait for it. A run its guards stop (a position limit, a loop this
machine does not hold, a second source) is over: the node brakes the arm to rest, commands the
safe torque, says why and exits with status 1 (the recording is incomplete: record again). Record
``/joint_states`` and ``/effort_controller/commands`` meanwhile (``flexlink record``) and
identify the arm from the bag (``flexlink identify``, docs/your-arm.md).

Topics, lifecycle (``autostart``), watchdog, bad-sample rejection, position limits, the
source lock on ``/joint_states`` and ``/diagnostics`` are fo_smc's (:class:`FoSmcNode`).
``~/signals`` names: u_test, u_pd, set_angle, u, u_applied, theta_d, dtheta_d, ddtheta_d.

    ros2 run flexlink_control excite --ros-args --params-file config/excite.yaml
"""

from __future__ import annotations

import sys

from flexlink_control.core.laws.excitation import Excitation, ExcitationConfig
from flexlink_control.core.laws.frictiontest import FrictionTest
from flexlink_control.core.parameters.schema import EXCITE_PARAMS, FO_SMC_NODE_PARAMS
from flexlink_control.nodes.fo_smc import STOP_TIMEOUT, Built, FoSmcNode
from flexlink_control.nodes.fo_smc import main as _main

__all__ = ["ExciteNode", "main", "SIGNAL_NAMES"]

SIGNAL_NAMES = [
    "u_test",
    "u_pd",
    "set_angle",
    "u",
    "u_applied",
    "theta_d",
    "dtheta_d",
    "ddtheta_d",
]


class ExciteNode(FoSmcNode):
    """fo_smc's node with an excitation law: a test signal for identification."""

    NODE_NAME = "excite"
    SCHEMA = EXCITE_PARAMS + FO_SMC_NODE_PARAMS
    LOOP_NAME = "excitation loop"
    SIGNALS = SIGNAL_NAMES

    def _build(self, params: dict):
        from flexlink_control.core.parameters.config import JointsConfig

        cfg = ExcitationConfig.from_params(params)
        law = FrictionTest if cfg.waveform == "friction" else Excitation
        ctrl = law(cfg, 1.0 / params["rate_hz"])
        joints = JointsConfig(
            hub=params["joints.hub"],
            tip=params["joints.tip"],
            command=tuple(params["joints.command"]),
        )
        return Built(None, ctrl, None, joints.command_index, len(joints.command))

    def _log_configured(self, ctrl, wd: float) -> None:
        c = ctrl.cfg
        if c.waveform == "friction":
            speeds = ", ".join(f"{v:g}" for v in c.friction_speeds)
            sweep = max(c.friction_speeds) * (c.friction_cruise_time + c.friction_accel_time)
            self.get_logger().info(
                f"friction experiment: {c.friction_repeats} breakaway ramps each way at "
                f"{c.breakaway_rate:g} N m/s (up to {c.breakaway_max:g} N m, until the hub moved "
                f"{c.breakaway_motion * 1e3:g} mrad), then cruises each way of "
                f"{c.friction_cruise_time:g} s at {speeds} rad/s (the hub sweeps up to "
                f"{sweep:.3g} rad) with the PD kp {c.friction_kp:g} N m/rad, kd "
                f"{c.friction_kd:g} N m s/rad (at most {ctrl.nominal_duration:.0f} s); u_max "
                f"{ctrl.u_max} N m; watchdog {wd * 1e3:g} ms"
            )
            return
        self.get_logger().info(
            f"excitation: PD kp {c.kp:g} N m/rad, kd {c.kd:g} N m s/rad; {c.waveform} "
            f"{c.f_low:g}..{c.f_high:g} Hz, peak {c.amplitude:g} N m for {c.duration:g} s after "
            f"{c.hold_before:g} s of holding, then {c.hold_after:g} s of holding and stop "
            f"({c.total:g} s); u_max {ctrl.u_max} N m; watchdog {wd * 1e3:g} ms"
        )

    def _on_batch(self, batch: list, mono: float) -> None:
        super()._on_batch(batch, mono)
        self._abort_if_stopped(mono)

    def _on_idle(self, mono: float) -> None:
        super()._on_idle(mono)
        self._abort_if_stopped(mono)

    def _abort_if_stopped(self, mono: float) -> None:
        """A stop latched by the guards ends the run: the excitation cannot go on, so the
        node ends once the arm is braked to rest (fo_smc instead holds the safe torque and waits
        for a re-activation).
        """
        loop = self.loop
        if loop is None or loop.stopped is None or self.stop_requested is not None or self.done:
            return
        with self._lock:
            law = loop.controller
            total = getattr(law, "nominal_duration", law.cfg.total)
            self.exit_code = 1
            self._stop_deadline = mono + STOP_TIMEOUT
            self.stop_requested = "excitation aborted"
            self.get_logger().error(
                f"excitation aborted after {law.k * law.dt:.3f} s of {total:g} s: "
                f"{loop.stopped}; the recording is incomplete: record again"
            )

    def _after_step(self) -> None:
        law = self.loop.controller
        if law.finished and not self.done:
            self._command(self.loop.config.safe_torque)
            self.get_logger().info(
                f"excitation finished after {law.k} samples ({law.k * law.dt:.3f} s): safe "
                "torque commanded, stopping"
            )
            self.done = True


def main(args=None) -> int:
    """Run the excite node (``ros2 run flexlink_control excite``).

    Parameters
    ----------
    args : list of str, optional
        The ROS arguments; None for the process's.
    """
    return _main(args, node_class=ExciteNode)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
