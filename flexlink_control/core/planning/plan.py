"""The plan file: a planned move's torques and trajectory, its checks, saving and loading."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flexlink_control.core.errors import ConfigError, FlexlinkError
from flexlink_control.core.model import ModalData, state_space
from flexlink_control.core.model.actuator import Actuator

PLAN_FORMAT = "flexlink-plan/1"


class PlanError(FlexlinkError):
    """No plan: infeasible within the horizon searched, or the solver failed."""


@dataclass
class Plan:
    """A planned rest-to-rest move: torque per period and the model's state at every sample."""

    dt: float
    start: float
    target: float
    u: np.ndarray  # (N,) torque over period k [N m]
    x: np.ndarray  # (N + 1, 2 (modes + 1)) model state at sample k
    modal: ModalData  # the model it was planned on
    u_limit: float  # the bound the plan keeps [N m] (u_max (1 - margin))
    u_max: float
    margin: float
    rate_limit: float  # [N m per period], inf for none
    robust_scales: tuple[float, ...] = ()
    #: labels of the other truths the move ends at rest on (``flexlink plan --robust-payload``)
    robust_truths: tuple[str, ...] = ()
    vibration_tol: float = 0.0  # [rad] of tip vibration on the robust truths
    rigid_bound: float = 0.0  # the rigid bang-bang time at u_limit [s]
    solve_seconds: float = 0.0
    lp_solves: int = 0
    residual: dict = field(default_factory=dict)

    @property
    def horizon(self) -> float:
        """The move's duration [s]."""
        return self.u.size * self.dt

    @property
    def modes(self) -> int:
        """Modes of the model the plan was made for."""
        return self.modal.nmodes

    def tip(self) -> np.ndarray:
        """The planned tip angle at every sample [rad]."""
        return self.x @ state_space(self.modal).tip_row

    def hub(self) -> np.ndarray:
        """The planned clamped (hub) angle at every sample [rad]."""
        return self.x @ state_space(self.modal).C[0]

    def hub_rate(self) -> np.ndarray:
        """The planned clamped (hub) angle's rate at every sample [rad/s]."""
        C0 = state_space(self.modal).C[0]
        nq = C0.size // 2
        return self.x[:, nq:] @ C0[:nq]

    # ------------------------------------------------------------------ file
    def to_dict(self) -> dict:
        """The plan as JSON-ready data (what ``flexlink plan`` writes)."""
        m = self.modal
        return {
            "format": PLAN_FORMAT,
            "dt": self.dt,
            "start": self.start,
            "target": self.target,
            "horizon_s": self.horizon,
            "rigid_bound_s": self.rigid_bound,
            "u_max": self.u_max,
            "margin": self.margin,
            "u_limit": self.u_limit,
            "rate_limit": None if math.isinf(self.rate_limit) else self.rate_limit,
            "robust_scales": list(self.robust_scales),
            "robust_truths": list(self.robust_truths),
            "vibration_tol": self.vibration_tol,
            "solve_seconds": self.solve_seconds,
            "lp_solves": self.lp_solves,
            "residual": self.residual,
            "model": {
                "omega": m.omega.tolist(),
                "phi_prime_0": m.phi_prime_0.tolist(),
                "phi_tip": m.phi_tip.tolist(),
                "J": float(m.J),
                "length": float(m.length),
                "zeta": np.broadcast_to(m.zeta, m.omega.shape).tolist(),
                "actuator": dataclasses.asdict(m.actuator),
                "tip_sensor": m.tip_sensor,
            },
            "u": self.u.tolist(),
            "x": self.x.tolist(),
        }

    def save(self, path: str | Path) -> None:
        """Write the plan as JSON to ``path``.

        Parameters
        ----------
        path : str or Path
            The file written.
        """
        Path(path).write_text(json.dumps(self.to_dict()) + "\n")

    @classmethod
    def from_dict(cls, d: dict, where: str = "plan") -> "Plan":
        """A plan read back from :meth:`to_dict`'s data (``where`` names it in errors).

        Parameters
        ----------
        d : dict
            The data of :meth:`to_dict`.
        where : str
            What the data is, in errors (a file's name).
        """
        if not isinstance(d, dict) or d.get("format") != PLAN_FORMAT:
            raise ConfigError(f"{where}: not a plan file (format {PLAN_FORMAT} expected)")
        try:
            m = d["model"]
            modal = ModalData(
                omega=np.asarray(m["omega"], float),
                phi_prime_0=np.asarray(m["phi_prime_0"], float),
                phi_tip=np.asarray(m["phi_tip"], float),
                J=float(m["J"]),
                length=float(m["length"]),
                zeta=np.asarray(m["zeta"], float),
                actuator=Actuator(**m.get("actuator", {})),
                tip_sensor=str(m.get("tip_sensor", "angle")),
            )
            u = np.asarray(d["u"], float)
            x = np.asarray(d["x"], float)
            rl = d.get("rate_limit")
            plan = cls(
                dt=float(d["dt"]),
                start=float(d["start"]),
                target=float(d["target"]),
                u=u,
                x=x,
                modal=modal,
                u_limit=float(d["u_limit"]),
                u_max=float(d["u_max"]),
                margin=float(d["margin"]),
                rate_limit=math.inf if rl is None else float(rl),
                robust_scales=tuple(float(s) for s in d.get("robust_scales", ())),
                robust_truths=tuple(str(s) for s in d.get("robust_truths", ())),
                vibration_tol=float(d.get("vibration_tol", 0.0)),
                rigid_bound=float(d.get("rigid_bound_s", 0.0)),
                solve_seconds=float(d.get("solve_seconds", 0.0)),
                lp_solves=int(d.get("lp_solves", 0)),
                residual=dict(d.get("residual", {})),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(
                f"{where}: a plan file with a missing or bad field ({exc})"
            ) from None
        ns = 2 * (modal.nmodes + 1)
        if u.ndim != 1 or x.shape != (u.size + 1, ns) or not (np.isfinite(u).all()):
            raise ConfigError(f"{where}: torque and state arrays do not fit the model")
        return plan


def load_plan(path: str | Path) -> Plan:
    """A plan file written by :meth:`Plan.save` (``flexlink plan``).

    Parameters
    ----------
    path : str or Path
        A file of ``flexlink plan``.
    """
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read the plan file {p}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{p}: not JSON ({exc.msg}, line {exc.lineno})") from None
    return Plan.from_dict(d, str(p))
