"""The plant: exact zero-order-hold simulation of the n-mode flexible link, and what hardware adds.

``x_{k+1} = Ad x_k + Bd (sat(u_k) + d_k)`` with ``Ad = exp(A h)``; the measurement is
``y_k = C x_k`` plus optional Gaussian noise and quantisation (per channel). Exact for a torque
held constant over each sample, as a hardware amplifier driven at the control rate does.

:class:`Plant` composes four parts, each with its period kernel:

* linear propagation (:mod:`.linear`): the period's exact response to piecewise-constant
  torques, and a disturbance ``d0 + a sin(2 pi f t)`` on the hub (the sinusoid's response is
  exact too);
* hub friction (:mod:`.friction`): ``viscous * w + coulomb * sgn(w)`` with breakaway torque
  ``stiction``; the viscous part is folded into A, the dry part is exact between events;
* command arrival (:mod:`.commands`): an input delay of ``delay`` samples (fractional allowed,
  resolved to the sub-step h / substeps), or the real arrival instants of realtime plant_sim
  (:meth:`Plant.advance`);
* the sensor (:mod:`.sensor`): noise and resolution of the hub and tip channels.

Nothing here imports ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model import ModalData, paper, state_space, tip_sensor
from flexlink_control.sim.plant.commands import CommandQueue
from flexlink_control.sim.plant.friction import Friction, HubFriction, sub_torques
from flexlink_control.sim.plant.linear import LinearPropagation
from flexlink_control.sim.plant.sensor import Sensor

__all__ = ["Plant", "GroundTruth", "PAPER_X0", "PERIOD_PATHS"]

#: The paper's initial state X(0) for the 5-mode simulation (section IV).
PAPER_X0 = paper.X0

#: How :meth:`Plant.period` takes a period: ``whole`` (one product where that is exact, else
#: the friction events' runs), ``events`` (the events' runs always) or ``substeps`` (every
#: sub-step on its own: the reference the other two are tested against).
PERIOD_PATHS = ("whole", "events", "substeps")

_TIP_SIGNALS = ("angle", "deflection", "root_strain", "tip_acceleration")
_NO_FRICTION = Friction()


@dataclass
class GroundTruth:
    """The plant's true configuration at a sample (no noise)."""

    theta: float
    p: np.ndarray
    tip_deflection: float  # w(l, t) = sum phi_i(l) p_i [m]
    theta_c: float  # noise-free
    theta_t: float  # noise-free


def _check_finite(**values: float) -> None:
    for name, v in values.items():
        if not math.isfinite(v):
            raise ConfigError(f"{name} must be finite; got {v!r}")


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
    nmodes : int, optional
        Number of modes to simulate (default: all of ``modal``).
    u_max : float
        Command saturation: torque [N m], or voltage [V] for a DC motor (``modal.actuator``).
    noise_std : (float, float)
        Standard deviation of the measurement noise on theta_c, theta_t [rad].
    quantization : float
        Encoder resolution [rad]; 0 for none.
    disturbance : float
        Constant disturbance torque [N m] added after saturation.
    disturbance_amplitude, disturbance_frequency : float
        A sinusoidal disturbance torque [N m] at [Hz] added after saturation.
    friction : Friction
        Hub friction.
    delay : float
        Input delay [samples] (fractional: resolved to sub-steps).
    substeps : int
        Sub-steps per period (the resolution of friction events and command arrivals).
    seed : int
        Seed of the noise generator.
    tip_signal : str
        What the tip channel measures: ``angle``, ``deflection``, ``root_strain`` or
        ``tip_acceleration``.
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
        friction: Friction = _NO_FRICTION,
        delay: float = 0.0,
        substeps: int = 20,
        seed: int = 0,
        tip_signal: str = "angle",
    ) -> None:
        self.modal = modal if nmodes is None else modal.truncated(nmodes)
        if tip_signal not in _TIP_SIGNALS:
            raise ConfigError(
                "tip_signal must be angle, deflection, root_strain or tip_acceleration; got "
                f"{tip_signal!r}"
            )
        sensor = tip_sensor(tip_signal)
        if self.modal.tip_sensor != sensor:
            #: a root strain gauge or an accelerometer is the model's tip output
            self.modal = replace(self.modal, tip_sensor=sensor)
        friction.check()
        if sensor == "tip_acceleration" and friction.dry:
            raise ConfigError(
                "a tip accelerometer (tip_signal tip_acceleration) is simulated without Coulomb "
                "friction (friction.coulomb, friction.stiction 0)"
            )
        self.ss = ss = state_space(self.modal)
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ConfigError(f"plant dt must be positive; got {dt!r}")
        self._x0 = self._initial_state(x0, ss.nstates)
        if not u_max > 0.0:
            raise ConfigError(f"u_max must be positive; got {u_max!r}")
        _check_finite(
            disturbance=disturbance,
            disturbance_amplitude=disturbance_amplitude,
            disturbance_frequency=disturbance_frequency,
        )
        if not disturbance_frequency >= 0.0:
            raise ConfigError(f"disturbance_frequency must be >= 0; got {disturbance_frequency!r}")
        #: the command's arrival (the input delay)
        self.commands = CommandQueue(delay, substeps)
        #: the sensor of both channels
        self.sensor = Sensor(
            noise_std, quantization, deflection=tip_signal == "deflection", seed=seed
        )
        self.dt = float(dt)
        #: the actuator (modal.actuator): with a DC motor the state space takes volts, and every
        #: torque below (disturbance, friction) is held in volts too, torque / gain
        self.actuator = act = self.modal.actuator
        if act.motor:
            g = act.gain
            friction = Friction(friction.coulomb / g, friction.viscous, friction.stiction / g)
            disturbance, disturbance_amplitude = disturbance / g, disturbance_amplitude / g
        self.current_limited = act.motor and act.current_limit > 0.0
        self.friction = friction
        #: the exact propagation, viscous friction folded into A
        self.linear = LinearPropagation(
            ss.with_hub_damping(friction.viscous).A,
            ss.B,
            self.dt,
            substeps,
            amplitude=disturbance_amplitude,
            frequency=disturbance_frequency,
        )
        #: the dry friction's events on the hub velocity w = cv . x (theta' + sum phi_i'(0) p_i')
        self.hub = HubFriction(friction, self.linear, ss.hub_velocity_row())
        self.Ad, self.Bd = self.linear.Ad, self.linear.Bd
        self.disturbance = float(disturbance)
        self.disturbance_amplitude = float(disturbance_amplitude)
        self.disturbance_frequency = float(disturbance_frequency)
        self.delay = self.commands.delay
        self.substeps = int(substeps)
        #: the exact path (one product per period) unless sub-steps are needed
        self.exact = not (friction.dry or self.commands.delayed)
        #: how :meth:`period` takes a period (:data:`PERIOD_PATHS`)
        self.paths = "whole"
        self._dry = friction.dry
        self._one_product = not self.disturbance_amplitude  # a period may be one product
        self.u_max = float(u_max)
        self._c0 = np.ascontiguousarray(ss.C[0])
        self._c1 = np.ascontiguousarray(ss.C[1])  # the tip channel as measured
        self._ct = np.ascontiguousarray(ss.tip_row)  # the tip angle
        #: an accelerometer's feedthrough: its reading at t_k has the torque acting just before
        self._ft = ss.feedthrough
        self.x = self._x0.copy()
        self._xn = np.zeros(ss.nstates)
        self.k = 0
        #: the actuator's command averaged over the last period (what a driver reports as the
        #: hub's effort: the command after saturation and delay; no disturbance, no friction;
        #: volts for a DC motor)
        self.torque = 0.0
        self.stuck = friction.dry and self.hub_velocity == 0.0

    @staticmethod
    def _initial_state(x0, nx: int) -> np.ndarray:
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.size > nx:
            raise ConfigError(f"initial_state has {x0.size} values but the plant has {nx} states")
        if not np.all(np.isfinite(x0)):
            raise ConfigError("initial_state must hold only finite numbers")
        x = np.zeros(nx)
        x[: x0.size] = x0
        return x

    @property
    def nstates(self) -> int:
        """Number of states (2 n + 2)."""
        return self.ss.nstates

    @property
    def t(self) -> float:
        """The time of the current sample [s]."""
        return self.k * self.dt

    @property
    def deflection(self) -> bool:
        """Whether the tip sensor measures the deflection theta_t - theta_c."""
        return self.sensor.deflection

    @property
    def noise_std(self) -> np.ndarray:
        """Standard deviation of the noise on theta_c, theta_t [rad]."""
        return self.sensor.noise_std

    @property
    def quantization(self) -> np.ndarray:
        """Encoder resolution per channel [rad]."""
        return self.sensor.quantization

    @property
    def noisy(self) -> bool:
        """Whether either channel has noise."""
        return self.sensor.noisy

    @classmethod
    def from_config(cls, cfg) -> "Plant":
        """The plant of a :class:`~flexlink_control.core.parameters.config.PlantConfig`.

        Parameters
        ----------
        cfg : PlantConfig
            The plant's validated configuration.
        """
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
        self.sensor.reset()
        self.commands.reset()
        self.stuck = self.friction.dry and self.hub_velocity == 0.0

    def noise_samples(self, n: int) -> np.ndarray:
        """The next n measurement-noise pairs (n x 2), as n calls of measure() would draw them.

        Parameters
        ----------
        n : int
            Number of pairs.
        """
        return self.sensor.noise_samples(n)

    @property
    def hub_velocity(self) -> float:
        """d/dt theta_c [rad/s]."""
        return float(self.hub.cv @ self.x)

    def quantize(self, y: float, channel: int = 0) -> float:
        """An angle as the encoder of ``channel`` (0 hub, 1 tip) reports it (0: unchanged).

        Parameters
        ----------
        y : float
            The value.
        channel : int
            0 for the hub, 1 for the tip channel.
        """
        return self.sensor.quantize(y, channel)

    def saturate(self, u: float) -> float:
        """The command the actuator applies for ``u``: within +-u_max and, with a current
        limit, within the voltages that keep the current below it at the hub's present rate.

        Parameters
        ----------
        u : float
            The command asked for.
        """
        um = self.u_max
        if self.current_limited:
            lo, hi = self.actuator.command_bounds(um, self.hub_velocity)
            return hi if u > hi else (lo if u < lo else float(u))
        return um if u > um else (-um if u < -um else float(u))

    def load_state(self, x: np.ndarray, samples: int) -> None:
        """Set the state after ``samples`` more samples were simulated elsewhere (fused loop).

        Parameters
        ----------
        x : ndarray
            The state reached.
        samples : int
            How many samples it took.
        """
        self.x[:] = x
        self.k += int(samples)

    def channels(self) -> tuple[float, float]:
        """The noise-free values of the hub and tip channels at the current sample (an
        accelerometer's with the command and disturbance acting just before it).
        """
        yc = float(self._c0 @ self.x)
        yt = float(self._c1 @ self.x)
        if self._ft:  # l theta_t'' just before t_k: the command and disturbance acting then
            u = self.torque if self.exact else self.commands.active
            yt += self._ft * self.linear.external(u + self.disturbance, self.k * self.dt)
        return yc, yt

    def measure(self) -> tuple[float, float]:
        """theta_c, theta_t at the current sample (noise and quantisation applied). With a
        deflection sensor the noise and resolution of channel 1 act on alpha = theta_t -
        theta_c and theta_t is theta_c + alpha as measured.
        """
        yc, yt = self.channels()
        return self.sensor.read(yc, yt, *self.sensor.noise())

    def published(self, yc: float, yt: float) -> tuple[float, float]:
        """What the tip joint carries for a measurement of :meth:`measure`: theta_t, or the
        deflection theta_t - theta_c.

        Parameters
        ----------
        yc, yt : float
            A reading of :meth:`measure`: hub and tip angle [rad].
        """
        return self.sensor.published(yc, yt)

    def step(self, u: float) -> float:
        """Advance one sample with command u (held, or after ``delay``); returns the torque
        applied (saturated) from the end of the delay on.

        Parameters
        ----------
        u : float
            The command computed at this sample.
        """
        ua = self.saturate(u)
        if self.exact:
            np.dot(self.Ad, self.x, out=self._xn)
            self._xn += self.linear.bd * (ua + self.disturbance)
            if self.disturbance_amplitude:
                self._xn += self.linear.sinusoid(self.k * self.dt)
            self.x, self._xn = self._xn, self.x
            self.k += 1
            self.torque = ua
            return ua
        self.period(self.commands.push(ua))
        return ua

    def advance(self, changes: list[tuple[float, float]]) -> None:
        """Advance one period with the commands that arrived during it (realtime plant_sim).

        ``changes`` lists (fraction of the period at which a command arrived, command); the
        command acting before the first one is the last of the previous period. Fractions are
        resolved to sub-steps (h / substeps).

        Parameters
        ----------
        changes : list of (float, float)
            The commands that arrived, each with its arrival as a fraction of the period, in order.
        """
        self.period(self.commands.arrivals([(f, self.saturate(u)) for f, u in changes]))

    def hold(self, u: float) -> None:
        """One period under ``u`` from its start, the delay queue bypassed (a channel outside
        the plant delays the commands: :class:`~.commands.CommandChannel`).

        Parameters
        ----------
        u : float
            The command acting over the period.
        """
        if self.exact:  # no queue: the plant's own step, the same arithmetic
            self.step(u)
        else:
            self.advance([(0.0, u)])

    def period(self, changes: list[tuple[int, float]]) -> None:
        """One period; the plant's period kernel for every path but the exact one.

        ``changes`` = [(sub-step index, command), ...] ascending, the first at sub-step 0. In
        one product where that is exact (a hub slipping one way throughout, or a stuck hub that
        stays stuck, or no dry friction), else from friction event to friction event, else (a
        sinusoidal disturbance) on sub-steps; :attr:`paths` may force the slower ones.

        Parameters
        ----------
        changes : list of (int, float)
            (sub-step, command) pairs, ascending, the first at sub-step 0.
        """
        if self._one_product and self.paths == "whole" and self._whole_period(changes):
            return
        if self.disturbance_amplitude or self.paths == "substeps":
            self._substep_period(changes)
            return
        S = self.substeps
        u_sub = sub_torques(changes, S)
        self.x, self.stuck = self.hub.event_period(
            self.x, self.stuck, u_sub + self.disturbance, self.k * self.dt
        )
        self.torque = float(u_sub.sum()) / S
        self.k += 1

    def _whole_period(self, changes: list[tuple[int, float]]) -> bool:
        if not self._dry:
            xn, mean = self.linear.period(self.x, changes, self.disturbance)
        elif self.stuck:
            u_sub = sub_torques(changes, self.substeps)
            xn = self.hub.stuck_period(self.x, u_sub + self.disturbance)
            if xn is None:
                return False
            mean = float(np.mean(u_sub))
        else:
            r = self.hub.slip_period(self.x, changes, self.disturbance)
            if r is None:
                return False
            xn, mean = r
        self.x = xn
        self.torque = mean
        self.k += 1
        return True

    def _substep_period(self, changes: list[tuple[int, float]]) -> None:
        """One period on sub-steps, one :meth:`HubFriction.substep` each."""
        S, hs = self.substeps, self.dt / self.substeps
        t0 = self.k * self.dt
        ci, u = 0, changes[0][1]
        total = 0.0
        x, stuck = self.x, self.stuck
        for j in range(S):
            while ci + 1 < len(changes) and changes[ci + 1][0] <= j:
                ci += 1
                u = changes[ci][1]
            total += u
            x, stuck = self.hub.substep(x, stuck, u + self.disturbance, t0 + j * hs)
        self.x, self.stuck = x, stuck
        self.torque = total / S
        self.k += 1

    def truth(self) -> GroundTruth:
        """The true configuration at the current sample."""
        n = self.modal.nmodes
        p = self.x[1 : n + 1].copy()
        return GroundTruth(
            theta=float(self.x[0]),
            p=p,
            tip_deflection=float(self.modal.phi_tip @ p),
            theta_c=float(self._c0 @ self.x),
            theta_t=float(self._ct @ self.x),
        )
