"""The plant: exact zero-order-hold simulation of the n-mode flexible link, and what hardware adds.

``x_{k+1} = Ad x_k + Bd (sat(u_k) + d_k)`` with ``Ad = exp(A h)``; the measurement is
``y_k = C x_k`` plus optional Gaussian noise and quantisation (per channel). Exact for a torque
held constant over each sample, as a hardware amplifier driven at the control rate does.

What a real arm adds, each exact or stated:

* a disturbance torque ``d0 + a sin(2 pi f t)`` on the hub: the sinusoid's response over a
  period is exact (its ZOH integral is precomputed from the matrix exponential of the plant
  augmented with a harmonic oscillator);
* hub friction ``viscous * w + coulomb * sgn(w)`` on the hub angular velocity
  ``w = d/dt theta_c`` with breakaway torque ``stiction`` (>= coulomb): the viscous part is
  folded into A (exact); Coulomb friction is integrated on ``substeps`` sub-steps per period
  with exact ZOH between them; a velocity reversal inside a sub-step is located (linear
  interpolation of w, then the exact propagation to that instant) and the hub sticks there; a
  stuck hub stays stuck while the torque needed to hold it (the applied torque plus the elastic
  reaction) is within ``stiction``;
* an input delay of ``delay`` samples (fractional allowed): the command of sample k acts from
  ``t_k + delay h``, resolved to the sub-step (h / substeps). Realtime plant_sim passes the real
  arrival instants instead (:meth:`Plant.advance`).

Nothing here imports ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import linalg

from flexlink_control.core import paper
from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model import ModalData, state_space, tip_sensor, zoh

__all__ = ["Plant", "GroundTruth", "CommandChannel", "whole_periods", "PAPER_X0"]

#: The paper's initial state X(0) for the 5-mode simulation (section IV).
PAPER_X0 = paper.X0


@dataclass(frozen=True)
class Friction:
    """Hub friction: viscous [N m s/rad], Coulomb and breakaway (stiction) torques [N m]."""

    coulomb: float = 0.0
    viscous: float = 0.0
    stiction: float = 0.0  # 0: equal to coulomb

    @property
    def breakaway(self) -> float:
        return max(self.stiction, self.coulomb)

    @property
    def dry(self) -> bool:
        return self.coulomb > 0.0 or self.stiction > 0.0


@dataclass
class GroundTruth:
    theta: float
    p: np.ndarray
    tip_deflection: float  # w(l, t) = sum phi_i(l) p_i [m]
    theta_c: float  # noise-free
    theta_t: float  # noise-free


class Plant:
    """n-mode flexible link with torque saturation, noise, quantisation and disturbance.

    Parameters
    ----------
    modal : ModalData
        Modal source; all its modes are simulated unless ``nmodes`` is given.
    dt : float
        Sample period [s].
    x0 : sequence of float
        Initial state (2 n + 2 values); shorter sequences are zero-padded,
        longer ones are an error.
    u_max : float
        Command saturation: torque [N m], or voltage [V] for a DC motor (``modal.actuator``).
    noise_std : (float, float)
        Standard deviation of the measurement noise on theta_c, theta_t [rad].
    quantization : float
        Encoder resolution [rad]; 0 for none.
    disturbance : float
        Constant disturbance torque [N m] added after saturation.
    seed : int
        Seed of the noise generator.
    """

    def __init__(
        self,
        modal: ModalData,
        dt: float,
        x0=PAPER_X0,
        *,
        nmodes: int | None = None,
        u_max: float = 0.5,
        noise_std: tuple[float, float] = (0.0, 0.0),
        quantization: float | tuple[float, float] = 0.0,
        disturbance: float = 0.0,
        disturbance_amplitude: float = 0.0,
        disturbance_frequency: float = 0.0,
        friction: Friction = Friction(),
        delay: float = 0.0,
        substeps: int = 20,
        seed: int = 0,
        tip_signal: str = "angle",
    ) -> None:
        self.modal = modal if nmodes is None else modal.truncated(nmodes)
        if tip_signal not in ("angle", "deflection", "root_strain", "tip_acceleration"):
            raise ConfigError(
                "tip_signal must be angle, deflection, root_strain or tip_acceleration; got "
                f"{tip_signal!r}"
            )
        sensor = tip_sensor(tip_signal)
        if self.modal.tip_sensor != sensor:
            #: a root strain gauge or an accelerometer is the model's tip output
            self.modal = replace(self.modal, tip_sensor=sensor)
        if sensor == "tip_acceleration" and (friction.coulomb or friction.stiction):
            raise ConfigError(
                "a tip accelerometer (tip_signal tip_acceleration) is simulated without Coulomb "
                "friction (friction.coulomb, friction.stiction 0)"
            )
        #: the tip sensor measures the deflection theta_t - theta_c (noise and resolution of
        #: channel 1 act on it); :meth:`measure` still returns the tip angle a controller
        #: reconstructs from it, theta_c + alpha, and :meth:`published` the pair as sent
        self.deflection = tip_signal == "deflection"
        self.ss = state_space(self.modal)
        nx = self.ss.nstates
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ConfigError(f"plant dt must be positive; got {dt!r}")
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.size > nx:
            raise ConfigError(f"initial_state has {x0.size} values but the plant has {nx} states")
        if not np.all(np.isfinite(x0)):
            raise ConfigError("initial_state must hold only finite numbers")
        if not u_max > 0.0:
            raise ConfigError(f"u_max must be positive; got {u_max!r}")
        ns = np.asarray(noise_std, dtype=float)
        if ns.shape != (2,) or np.any(ns < 0.0) or not np.all(np.isfinite(ns)):
            raise ConfigError(f"noise_std must be two non-negative numbers; got {noise_std!r}")
        q = np.broadcast_to(np.asarray(quantization, dtype=float), (2,)).copy()
        if np.any(q < 0.0) or not np.all(np.isfinite(q)):
            raise ConfigError(f"quantization must be >= 0 on both channels; got {quantization!r}")
        for name, v in (
            ("disturbance", disturbance),
            ("disturbance_amplitude", disturbance_amplitude),
            ("disturbance_frequency", disturbance_frequency),
        ):
            if not math.isfinite(v):
                raise ConfigError(f"{name} must be finite; got {v!r}")
        if not disturbance_frequency >= 0.0:
            raise ConfigError(f"disturbance_frequency must be >= 0; got {disturbance_frequency!r}")
        fr = friction
        if min(fr.coulomb, fr.viscous, fr.stiction) < 0.0 or not all(
            math.isfinite(v) for v in (fr.coulomb, fr.viscous, fr.stiction)
        ):
            raise ConfigError(f"friction torques must be finite and >= 0; got {fr}")
        if fr.stiction and fr.stiction < fr.coulomb:
            raise ConfigError(
                f"friction.stiction ({fr.stiction}) must be >= friction.coulomb ({fr.coulomb})"
            )
        if not (math.isfinite(delay) and delay >= 0.0):
            raise ConfigError(f"delay must be >= 0 samples; got {delay!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ConfigError(f"substeps must be an integer >= 1; got {substeps!r}")
        self.dt = float(dt)
        #: the actuator (modal.actuator): with a DC motor the state space takes volts, and every
        #: torque below (disturbance, friction) is held in volts too, torque / gain
        self.actuator = act = self.modal.actuator
        g = act.gain
        if act.motor:
            fr = Friction(fr.coulomb / g, fr.viscous, fr.stiction / g)
            disturbance, disturbance_amplitude = disturbance / g, disturbance_amplitude / g
        self.current_limited = act.motor and act.current_limit > 0.0
        self.friction = fr
        #: hub angular velocity w = cv . x (theta' + sum phi_i'(0) p_i')
        self._cv = self.ss.hub_velocity_row()
        A = self.ss.with_hub_damping(fr.viscous).A  # viscous friction: exact, in A
        self._A = A
        self._B = np.ascontiguousarray(self.ss.B[:, 0])
        self.Ad, self.Bd = zoh(A, self.ss.B, self.dt)
        self._b = np.ascontiguousarray(self.Bd[:, 0])
        self.disturbance_amplitude = float(disturbance_amplitude)
        self.disturbance_frequency = float(disturbance_frequency)
        self._omega_d = 2.0 * math.pi * self.disturbance_frequency
        self.delay = float(delay)
        self.substeps = int(substeps)
        self._delay_whole = int(math.floor(self.delay))
        self._delay_sub = int(round((self.delay - self._delay_whole) * self.substeps))
        if self._delay_sub == self.substeps:
            self._delay_whole, self._delay_sub = self._delay_whole + 1, 0
        #: the exact path (one product per period) unless sub-steps are needed
        self.exact = not (fr.dry or self._delay_sub or self._delay_whole)
        hs = self.dt / self.substeps
        self._segments: dict[tuple[int, int], np.ndarray] = {}
        self._stuck_powers: tuple[np.ndarray, np.ndarray] | None = None
        self._slip_powers: tuple[np.ndarray, ...] | None = None
        self._series: tuple | None = None
        self._As, self._Bs = zoh(A, self.ss.B, hs)
        self._bs = np.ascontiguousarray(self._Bs[:, 0])
        if self.disturbance_amplitude:  # the sinusoid's exact increments over h and h / S
            self._sin_period = _sinusoid_zoh(A, self._B, self.dt, self._omega_d)
            self._sin_sub = _sinusoid_zoh(A, self._B, hs, self._omega_d)
        self._cvB = float(self._cv @ self._B)
        self._cvA = self._cv @ A
        self._queue: list[float] = [0.0] * self._delay_whole  # commands not yet applied
        self._u_active = 0.0  # the command acting at the start of the current period
        self._x0 = np.zeros(nx)
        self._x0[: x0.size] = x0
        self.x = self._x0.copy()
        self._xn = np.zeros(nx)
        self.u_max = float(u_max)
        self.noise_std = ns
        self.quantization = q
        self.disturbance = float(disturbance)
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self._c0 = np.ascontiguousarray(self.ss.C[0])
        self._c1 = np.ascontiguousarray(self.ss.C[1])  # the tip channel as measured
        self._ct = np.ascontiguousarray(self.ss.tip_row)  # the tip angle
        #: an accelerometer's feedthrough: its reading at t_k has the torque acting just before
        self._ft = self.ss.feedthrough
        self.k = 0
        #: the actuator's command averaged over the last period (what a driver reports as the
        #: hub's effort: the command after saturation and delay; no disturbance, no friction;
        #: volts for a DC motor)
        self.torque = 0.0
        self.stuck = fr.dry and self.hub_velocity == 0.0

    @property
    def nstates(self) -> int:
        return self.ss.nstates

    @property
    def t(self) -> float:
        return self.k * self.dt

    @classmethod
    def from_config(cls, cfg) -> "Plant":
        """The plant of a :class:`~flexlink_control.core.config.PlantConfig`."""
        return cls(
            cfg.model.modal(cfg.modes),
            cfg.dt,
            cfg.initial_state,
            u_max=cfg.u_max,
            noise_std=cfg.noise_std,
            quantization=cfg.quantization,
            disturbance=cfg.disturbance,
            disturbance_amplitude=cfg.disturbance_amplitude,
            disturbance_frequency=cfg.disturbance_frequency,
            friction=Friction(cfg.friction_coulomb, cfg.friction_viscous, cfg.friction_stiction),
            delay=cfg.delay,
            substeps=cfg.substeps,
            seed=cfg.seed,
            tip_signal=cfg.tip_signal,
        )

    def reset(self) -> None:
        """Back to the initial state, with the noise generator re-seeded (a run repeats)."""
        self.x[:] = self._x0
        self.k = 0
        self.torque = 0.0
        self._rng = np.random.default_rng(self._seed)
        self._queue = [0.0] * self._delay_whole
        self._u_active = 0.0
        self.stuck = self.friction.dry and self.hub_velocity == 0.0

    def noise_samples(self, n: int) -> np.ndarray:
        """The next n measurement-noise pairs (n x 2), as n calls of measure() would draw them."""
        return self._rng.standard_normal((int(n), 2)) * self.noise_std

    @property
    def noisy(self) -> bool:
        return bool(self.noise_std[0] > 0.0 or self.noise_std[1] > 0.0)

    @property
    def hub_velocity(self) -> float:
        """d/dt theta_c [rad/s]."""
        return float(self._cv @ self.x)

    def quantize(self, y: float, channel: int = 0) -> float:
        """An angle as the encoder of ``channel`` (0 hub, 1 tip) reports it (0: unchanged)."""
        q = self.quantization[channel]
        return q * round(y / q) if q > 0.0 else y

    def saturate(self, u: float) -> float:
        """The command the actuator applies for ``u``: within +-u_max and, with a current
        limit, within the voltages that keep the current below it at the hub's present rate."""
        um = self.u_max
        if self.current_limited:
            lo, hi = self.actuator.command_bounds(um, self.hub_velocity)
            return hi if u > hi else (lo if u < lo else float(u))
        return um if u > um else (-um if u < -um else float(u))

    def load_state(self, x: np.ndarray, samples: int) -> None:
        """Set the state after ``samples`` more samples were simulated elsewhere (fused loop)."""
        self.x[:] = x
        self.k += int(samples)

    def measure(self) -> tuple[float, float]:
        """theta_c, theta_t at the current sample (noise and quantisation applied). With a
        deflection sensor the noise and resolution of channel 1 act on alpha = theta_t -
        theta_c and theta_t is theta_c + alpha as measured."""
        yc = float(self._c0 @ self.x)
        yt = float(self._c1 @ self.x)
        if self._ft:  # l theta_t'' just before t_k: the command and disturbance acting then
            u = self.torque if self.exact else self._u_active
            yt += self._ft * self._ext(u + self.disturbance, self.k * self.dt)
        if self.deflection:
            yt -= yc
        if self.noisy:
            nz = self._rng.standard_normal(2) * self.noise_std
            yc += float(nz[0])
            yt += float(nz[1])
        yc, yt = self.quantize(yc, 0), self.quantize(yt, 1)
        return (yc, yc + yt) if self.deflection else (yc, yt)

    def published(self, yc: float, yt: float) -> tuple[float, float]:
        """What the tip joint carries for a measurement of :meth:`measure`: theta_t, or the
        deflection theta_t - theta_c."""
        return (yc, yt - yc) if self.deflection else (yc, yt)

    def step(self, u: float) -> float:
        """Advance one sample with command u (held, or after ``delay``); returns the torque
        applied (saturated) from the end of the delay on."""
        ua = self.saturate(u)
        if self.exact:
            np.dot(self.Ad, self.x, out=self._xn)
            self._xn += self._b * (ua + self.disturbance)
            if self.disturbance_amplitude:
                self._xn += self._sinusoid(self._sin_period, self.k * self.dt)
            self.x, self._xn = self._xn, self.x
            self.k += 1
            self.torque = ua
            return ua
        self._queue.append(ua)
        u_new = self._queue.pop(0)
        changes = [(0, self._u_active)]
        if u_new != self._u_active:
            changes.append((self._delay_sub, u_new))
        self._integrate(changes)
        self._u_active = u_new
        return ua

    def advance(self, changes: list[tuple[float, float]]) -> None:
        """Advance one period with the commands that arrived during it (realtime plant_sim).

        ``changes`` lists (fraction of the period at which a command arrived, command); the
        command acting before the first one is the last of the previous period. Fractions are
        resolved to sub-steps (h / substeps).
        """
        steps = [(0, self._u_active)]
        for frac, u in changes:
            j = min(self.substeps, max(0, int(round(frac * self.substeps))))
            steps.append((j, self.saturate(u)))
        if changes:
            self._u_active = steps[-1][1]
        self._integrate(steps)

    def hold(self, u: float) -> None:
        """One period under ``u`` from its start, the delay queue bypassed (a channel outside
        the plant delays the commands: :class:`CommandChannel`)."""
        if self.exact:  # no queue: the plant's own step, the same arithmetic
            self.step(u)
        else:
            self.advance([(0.0, u)])

    # ------------------------------------------------------------------ sub-stepped path
    def _sinusoid(self, M: tuple[np.ndarray, np.ndarray], t: float) -> np.ndarray:
        Ms, Mc = M
        w = self._omega_d
        return self.disturbance_amplitude * (Ms * math.sin(w * t) + Mc * math.cos(w * t))

    def _segment(self, j0: int, j1: int) -> np.ndarray:
        """The state increment per unit torque held from sub-step j0 to j1 of a period, seen at
        the period's end: exp(A (h - j1 hs)) Gamma((j1 - j0) hs) (cached)."""
        key = (j0, j1)
        g = self._segments.get(key)
        if g is None:
            S, hs = self.substeps, self.dt / self.substeps
            _, G = zoh(self._A, self.ss.B, (j1 - j0) * hs)
            g = linalg.expm(self._A * ((S - j1) * hs)) @ G[:, 0]
            self._segments[key] = g
        return g

    def _whole_period(self, changes: list[tuple[int, float]]) -> bool:
        """One period in one product when that is exact: the torque piecewise constant, no
        sinusoidal disturbance, and with dry friction a hub that slips the same way from the
        start of the period to its end (the Coulomb torque is then a constant too). Returns False,
        having changed nothing, when the sub-stepped path is needed (a stuck hub, a hub at rest,
        a velocity reversal inside the period)."""
        if self.disturbance_amplitude:
            return False
        fr = self.friction
        f = 0.0
        direction = 0.0
        if fr.dry:
            if self.stuck:
                return self._stuck_period(changes)
            w0 = float(self._cv @ self.x)
            if w0 == 0.0:
                return False
            direction = 1.0 if w0 > 0.0 else -1.0
            f = -fr.coulomb * direction
        S = self.substeps
        xn = self.Ad @ self.x
        total = 0.0
        ends = [c[0] for c in changes[1:]] + [S]
        for (j0, u), j1 in zip(changes, ends, strict=True):
            if j1 > j0:
                xn += self._segment(j0, j1) * (u + self.disturbance + f)
                total += u * (j1 - j0)
        if fr.dry and float(self._cv @ xn) * direction <= 0.0:
            return False  # the hub reverses (or stops) inside the period: locate it on sub-steps
        self.x = xn
        self.torque = total / S
        self.k += 1
        return True

    def _sub_torques(self, changes: list[tuple[int, float]]) -> np.ndarray:
        """The command acting in each sub-step of the period, from ``changes``."""
        S = self.substeps
        if len(changes) == 1:
            return np.full(S, changes[0][1])
        u_sub = np.empty(S)
        ends = [c[0] for c in changes[1:]] + [S]
        for (j0, u), j1 in zip(changes, ends, strict=True):
            if j1 > j0:
                u_sub[j0:j1] = u
        return u_sub

    def _stuck_run_powers(self) -> tuple[np.ndarray, np.ndarray]:
        """(M^k for k = 0..S, R) with M the stuck hub's sub-step and R[k] = cvA M^k / cvB, so
        that the hold torque k sub-steps on is -(R[k] x) - u_ext (built once)."""
        if self._stuck_powers is None:
            S = self.substeps
            P = np.eye(self.nstates) - np.outer(self._B, self._cv) / self._cvB
            M = P @ (self._As - np.outer(self._bs, self._cvA) / self._cvB)
            pw = [np.eye(self.nstates)]
            for _ in range(S):
                pw.append(M @ pw[-1])
            Mk = np.array(pw)
            R = np.array([self._cvA @ m for m in pw[:S]]) / self._cvB
            self._stuck_powers = (Mk, R)
        return self._stuck_powers

    def _stuck_period(self, changes: list[tuple[int, float]]) -> bool:
        """A stuck hub's period in one product, with the sub-steps' arithmetic: while stuck, one
        sub-step is x <- P (A_s - b_s cvA / cvB) x, whatever the torque (the hold torque absorbs
        it; P zeroes the hub velocity), so S of them are one matrix power. Exact when the hold
        torque stays within the breakaway torque at every sub-step, checked at once (vectorised);
        otherwise nothing changes and the sub-stepped path takes the period."""
        Mk, R = self._stuck_run_powers()
        MS = Mk[self.substeps]
        u_sub = self._sub_torques(changes)
        hold = -(R @ self.x) - (u_sub + self.disturbance)
        if np.max(np.abs(hold)) > self.friction.breakaway:
            return False
        self.x = MS @ self.x
        self.torque = float(np.mean(u_sub))
        self.k += 1
        return True

    def _integrate(self, changes: list[tuple[int, float]]) -> None:
        """One period; ``changes`` = [(sub-step index, command), ...] ascending. In one product
        where that is exact (:meth:`_whole_period`), else from friction event to friction event
        (:meth:`_event_period`), else (a sinusoidal disturbance) on sub-steps."""
        if self._whole_period(changes):
            return
        if self.disturbance_amplitude:
            self._substep_period(changes)
        else:
            self._event_period(changes)

    def _substep_period(self, changes: list[tuple[int, float]]) -> None:
        """One period on sub-steps, one :meth:`_substep` each (the reference the one-product
        and event paths are tested against)."""
        S, hs = self.substeps, self.dt / self.substeps
        t0 = self.k * self.dt
        ci, u = 0, changes[0][1]
        total = 0.0
        for j in range(S):
            while ci + 1 < len(changes) and changes[ci + 1][0] <= j:
                ci += 1
                u = changes[ci][1]
            total += u
            self._substep(u + self.disturbance, t0 + j * hs)
        self.torque = total / S
        self.k += 1

    def _sub_powers(self):
        """Sub-step powers for :meth:`_event_period` (built once): As^k (k = 0..S), the hub
        velocity rows cv As^k, the input columns As^k bs and the lower-triangular Toeplitz map
        from the sub-steps' torques to the hub velocities after each sub-step."""
        if self._slip_powers is None:
            S = self.substeps
            pw = [np.eye(self.nstates)]
            for _ in range(S):
                pw.append(self._As @ pw[-1])
            Ap = np.array(pw)  # (S + 1, n, n)
            Gb = Ap[:S] @ self._bs  # (S, n): As^k bs
            cw = Ap.transpose(0, 2, 1) @ self._cv  # (S + 1, n): cv As^k
            tw = Gb @ self._cv  # cv As^k bs
            T = np.zeros((S, S))
            for k in range(S):
                T[k, : k + 1] = tw[k::-1]
            self._slip_powers = (Ap, Gb, cw, T)
        return self._slip_powers

    def _event_period(self, changes: list[tuple[int, float]]) -> None:
        """One period with dry friction, the same arithmetic as the sub-steps but with the runs
        of sub-steps between friction events taken at once: while slipping, the hub velocities
        after every remaining sub-step are one product (the Coulomb torque is a constant until the
        first reversal); while stuck, the hold torques are (:meth:`_stuck_period`'s powers). Only
        the sub-step of an event (a reversal, a breakaway) is taken on its own
        (:meth:`_substep`)."""
        S, hs = self.substeps, self.dt / self.substeps
        t0 = self.k * self.dt
        u_sub = self._sub_torques(changes)
        v_sub = u_sub + self.disturbance
        Ap, Gb, cw, T = self._sub_powers()
        Mk, R = self._stuck_run_powers()
        fr = self.friction
        j = 0
        while j < S:
            K = S - j
            if self.stuck:
                over = np.abs(R[:K] @ self.x + v_sub[j:]) > fr.breakaway  # |hold torque|
                m = int(over.argmax())
                if not over[m]:
                    m = K
                if m:
                    self.x = Mk[m] @ self.x
                    j += m
            else:
                w0 = float(self._cv @ self.x)
                if w0 == 0.0:
                    m = 0
                else:
                    d = 1.0 if w0 > 0.0 else -1.0
                    v = v_sub[j:] - fr.coulomb * d
                    w = cw[1 : K + 1] @ self.x + T[:K, :K] @ v
                    bad = w * d <= 0.0 if fr.coulomb > 0.0 else w * d < 0.0
                    m = int(bad.argmax())
                    if not bad[m]:
                        m = K
                    if m:
                        self.x = Ap[m] @ self.x + v[:m][::-1] @ Gb[:m]
                        j += m
            if j < S:  # the event's sub-step, on its own
                self._substep(float(v_sub[j]), t0 + j * hs)
                j += 1
        self.torque = float(u_sub.sum()) / S
        self.k += 1

    def _ext(self, u: float, t: float) -> float:
        """The external hub torque at time t (command + disturbance)."""
        if self.disturbance_amplitude:
            return u + self.disturbance_amplitude * math.sin(self._omega_d * t)
        return u

    def _propagate(self, x: np.ndarray, u: float, t: float, h: float | None = None) -> np.ndarray:
        """Exact ZOH over h (None: one sub-step, precomputed) with the constant torque u and the
        sinusoidal disturbance from t."""
        if h is None:
            xn = self._As @ x + self._bs * u
            if self.disturbance_amplitude:
                xn += self._sinusoid(self._sin_sub, t)
            return xn
        if not self.disturbance_amplitude and h <= self.dt / self.substeps:
            xn = self._short_zoh(x, u, h)
            if xn is not None:
                return xn
        Ah, Bh = zoh(self._A, self.ss.B, h)
        xn = Ah @ x + Bh[:, 0] * u
        if self.disturbance_amplitude:
            xn += self._sinusoid(_sinusoid_zoh(self._A, self._B, h, self._omega_d), t)
        return xn

    def _short_zoh(self, x: np.ndarray, u: float, h: float) -> np.ndarray | None:
        """The exact ZOH over a fraction h of a sub-step (where a reversal stops the hub) by the
        power series of exp(A h), truncated where the next term is below 1e-17 relative for the
        whole sub-step: x(h) = sum_k h^k / k! (A^k x + h / (k + 1) A^k b u), with the powers
        A^k stacked once, so one product gives every A^k x. None when ||A hs|| is too large for a
        short series (the caller takes expm)."""
        if self._series is None:
            hs = self.dt / self.substeps
            ref = float(np.linalg.norm(self._As, 1))
            pw, Ak, coef = [np.eye(self.nstates)], np.eye(self.nstates), 1.0
            while len(pw) < 40:  # until the next term is below 1e-17 of exp(A hs), 1-norm
                Ak = self._A @ Ak
                coef *= hs / len(pw)
                if coef * float(np.linalg.norm(Ak, 1)) <= 1e-17 * ref:
                    break
                pw.append(Ak)
            else:
                self._series = ()
            if self._series is None:
                m = len(pw)
                P = np.vstack(pw)  # (m n, n)
                k = np.arange(m, dtype=float)
                fact = np.cumprod(np.concatenate(([1.0], k[1:])))  # k!
                self._series = (
                    m,
                    P,
                    (P @ self._B).reshape(m, -1),
                    k,
                    1.0 / fact,
                    1.0 / (fact * (k + 1.0)),
                )
        if not self._series:
            return None
        m, P, PB, k, inv_f, inv_f1 = self._series
        hk = h**k
        return (hk * inv_f) @ (P @ x).reshape(m, -1) + (u * h) * ((hk * inv_f1) @ PB)

    def _hold_torque(self, x: np.ndarray, u_ext: float) -> float:
        """The friction torque that keeps the hub's acceleration at zero."""
        return -(float(self._cvA @ x) / self._cvB + u_ext)

    def _stop_hub(self, x: np.ndarray) -> None:
        """Zero the hub velocity (the impulse that stops a slipping hub when it sticks)."""
        x -= self._B * (float(self._cv @ x) / self._cvB)

    def _substep(self, u: float, t: float) -> None:
        fr, hs = self.friction, self.dt / self.substeps
        x = self.x
        if not fr.dry:
            self.x = self._propagate(x, u, t)
            return
        if self.stuck:
            f = self._hold_torque(x, self._ext(u, t))
            if abs(f) <= fr.breakaway:
                xn = self._propagate(x, u + f, t)
                self._stop_hub(xn)
                self.x = xn
                return
            self.stuck = False
            direction = -math.copysign(1.0, f)  # the hub starts to move against the hold torque
        else:
            direction = math.copysign(1.0, float(self._cv @ x))
        f = -fr.coulomb * direction
        xn = self._propagate(x, u + f, t)
        w0, w1 = float(self._cv @ x), float(self._cv @ xn)
        if w1 * direction < 0.0 or (w1 == 0.0 and fr.coulomb > 0.0):
            # the hub reverses inside the sub-step: stop it there, then stick or slip back
            theta = w0 / (w0 - w1) if w0 != w1 else 0.0
            theta = min(1.0, max(0.0, theta))
            xm = self._propagate(x, u + f, t, theta * hs) if theta > 0.0 else x.copy()
            self._stop_hub(xm)
            self.x = xm
            self.stuck = True
            rest = (1.0 - theta) * hs
            if rest > 1e-15 * hs:
                fh = self._hold_torque(xm, self._ext(u, t + theta * hs))
                if abs(fh) <= fr.breakaway:
                    xn = self._propagate(xm, u + fh, t + theta * hs, rest)
                    self._stop_hub(xn)
                else:
                    self.stuck = False
                    xn = self._propagate(
                        xm, u + fr.coulomb * math.copysign(1.0, fh), t + theta * hs, rest
                    )
                self.x = xn
            return
        self.x = xn

    def truth(self) -> GroundTruth:
        n = self.modal.nmodes
        p = self.x[1 : n + 1].copy()
        return GroundTruth(
            theta=float(self.x[0]),
            p=p,
            tip_deflection=float(self.modal.phi_tip @ p),
            theta_c=float(self._c0 @ self.x),
            theta_t=float(self._ct @ self.x),
        )


def whole_periods(delay: float) -> int:
    """A plant's ``delay`` as the whole number of periods a :class:`CommandChannel` needs."""
    if delay != int(delay):
        raise ConfigError(
            "faults.* need the plant's delay in whole periods (1 for a realtime plant_sim or a "
            f"ros2_control driver); got delay = {delay:g}"
        )
    return int(delay)


class CommandChannel:
    """The link from the controller to the driver, at the sample level: the command computed
    at tick k acts from tick ``k + delay`` (``delay`` whole periods: 1 is plant_sim's realtime
    ``command_timing: next_tick`` and a ros2_control driver's read/update/write), unless it is
    late (with ``late_probability``: 1..``late_periods`` periods more; the ones after it queue
    behind it, an in-order channel) or lost (``lost_probability``: never). At every tick the
    driver applies the newest command that has arrived, else it holds the previous one.

    Parameters
    ----------
    delay : int
        Whole periods from computation to action of an on-time command.
    faults : TimingFaults
        Late and lost probabilities, and their seed.
    """

    def __init__(self, delay: int, faults) -> None:
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise ConfigError(f"a command channel's delay is whole periods >= 0; got {delay!r}")
        self.delay = delay
        self.faults = faults
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.faults.seed)
        self._pending: list[tuple[int, float]] = []  # (arrival tick, command), in order
        self._last_arrival = -1
        self.acting = 0.0
        self.late = 0
        self.lost = 0

    def send(self, k: int, u: float) -> None:
        """The command computed at tick ``k``."""
        f = self.faults
        r = self._rng.random()
        if r < f.lost_probability:
            self.lost += 1
            return
        arrival = k + self.delay
        if r < f.lost_probability + f.late_probability:
            self.late += 1
            arrival += int(self._rng.integers(1, f.late_periods + 1))
        arrival = max(arrival, self._last_arrival)  # in order: none overtakes a late one
        self._last_arrival = arrival
        self._pending.append((arrival, u))

    def at_tick(self, j: int) -> float:
        """The torque acting over period [j, j + 1): the newest command arrived by tick j."""
        pend = self._pending
        i = 0
        while i < len(pend) and pend[i][0] <= j:
            i += 1
        if i:
            self.acting = pend[i - 1][1]
            del pend[:i]
        return self.acting


def _sinusoid_zoh(A: np.ndarray, b: np.ndarray, h: float, w: float):
    """(Ms, Mc): the state increment over [t, t + h] of the input sin(w (t + s)) along b is
    ``Ms sin(w t) + Mc cos(w t)``, from the exponential of A augmented with an oscillator."""
    nx = A.shape[0]
    M = np.zeros((nx + 2, nx + 2))
    M[:nx, :nx] = A
    M[:nx, nx] = b  # input = first oscillator state c1(s) = sin(w (t + s))
    M[nx, nx + 1] = w  # c1' = w c2, c2' = -w c1  (c1 = sin, c2 = cos)
    M[nx + 1, nx] = -w
    E = linalg.expm(M * h)
    return np.ascontiguousarray(E[:nx, nx]), np.ascontiguousarray(E[:nx, nx + 1])
