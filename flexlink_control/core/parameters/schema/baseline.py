"""The baseline node's parameters: the law, where its arm comes from, and every law's."""

from __future__ import annotations

from flexlink_control.core.parameters.schema.common import (
    MATRIX,
)
from flexlink_control.core.params import ParamSpec, bounds


def _baseline_params() -> list[ParamSpec]:
    from flexlink_control.core.laws.baselines import DEFAULT_BASELINES

    out = [
        ParamSpec(
            "law",
            "lqg",
            "The control law: pd (collocated PD), pd_zv / pd_zvd (with a ZV / ZVD shaper on the "
            "reference), lqg (LQR + Kalman filter), fo_smc, plan_ol / plan_pd (the controller "
            "file's reference.plan_file open loop / with PD on the deviation from the plan)",
            read_only=True,
            choices=("pd", "pd_zv", "pd_zvd", "lqg", "fo_smc", "plan_ol", "plan_pd"),
        ),
        ParamSpec(
            "controller_file",
            "",
            "fo_smc parameters file whose model, rate, torque limit, reference and joints the law "
            "uses ('' for the installed config/fo_smc.yaml)",
            read_only=True,
        ),
    ]
    for law, params in DEFAULT_BASELINES.items():
        for k, v in params.items():
            what, unit = _BASELINE_DOC[k]
            desc = f"{law}: {what}"
            if isinstance(v, bool):
                out.append(ParamSpec(f"{law}.{k}", v, desc, unit=unit, read_only=True))
            elif k == "kt":
                out.append(
                    ParamSpec(f"{law}.{k}", float(v), desc, unit=unit, read_only=True, **MATRIX)
                )
            else:
                out.append(
                    ParamSpec(
                        f"{law}.{k}",
                        float(v),
                        desc,
                        unit=unit,
                        read_only=True,
                        **bounds(0.0, 1e12, lo_open=k != "q_int"),
                    )
                )
    return out


#: What each baseline parameter is (core/laws/baselines.py), and its unit.
_BASELINE_DOC = {
    "kp": (
        "hub angle gain of u = kp (theta_d - theta_c) + kd (theta_d' - theta_c') + "
        "kt (theta_d - theta_t)",
        "N m/rad",
    ),
    "kd": ("hub rate gain (the filtered hub rate)", "N m s/rad"),
    "kt": ("tip angle gain (may be negative)", "N m/rad"),
    "shaper_scale": ("the shaper's design frequency over the model's first mode", ""),
    "q_tip": ("LQR weight on the tip angle", "1/rad^2"),
    "q_rate": ("LQR weight on the tip rate", "s^2/rad^2"),
    "q_modes": ("LQR weight on every modal coordinate and rate", ""),
    "w": ("Kalman filter: process noise on every state", ""),
    "v": ("Kalman filter: measurement noise on both angles", "rad^2"),
    "r": ("LQR weight on the torque", "1/(N m)^2"),
    "integral": ("integral action on the tip error (an integrator state in the LQR)", ""),
    "q_int": ("LQR weight on the integral of the tip error", ""),
}


#: The baseline node: the law, where its arm comes from, and every law's parameters (the
#: defaults are the untuned starts; config/baselines.yaml holds the tuned ones).
BASELINE_PARAMS = _baseline_params()
