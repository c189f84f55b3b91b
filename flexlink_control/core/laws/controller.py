"""The discrete FO-SMC law, one step per sample.

Per sample k, with measurement ``y_k = [theta_c, theta_t]`` and reference
``(theta_d, theta_d', theta_d'')``:

* ``g_hat = G y_k + D eta_k``                              (paper eq. 14b)
* ``sigma_hat = g_hat[1] - Gamma x_d``
* ``u = g_hat[0] - (Gamma B)^-1 k2 sgn(sigma_hat) + (Gamma B)^-1 (Gamma x_d' + k1 Gamma x_d)``
  (eq. 25)
* ``u_applied = clip(u, -u_max, u_max)`` (optionally rate limited)
* ``eta_{k+1} = N eta_k + L y_k + H u_applied``            (eq. 14a, discrete)

with ``x_d = [theta_d, 0.., theta_d', 0..]`` (the paper's), or with ``reference.feedforward:
quasi_static`` the modes' quasi-static deflection under the rigid feedforward torque added
(:func:`~flexlink_control.core.assembly.reference_gains`; the deflection of the modes beyond the
design model is then taken off ``y_k``,
:func:`~flexlink_control.core.assembly.measurement_offsets`).
``sgn`` may be replaced by the boundary layer ``sat(sigma/phi)``.  The observer always receives
the torque that was actually applied.

The per-sample path allocates no arrays: one 2-D dot product into a preallocated buffer,
scalar arithmetic, and the small :class:`StepResult` record it returns (a few Python floats;
the fused offline loop calls :meth:`FOSMC.law` and avoids even that).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexlink_control.core.design import FunctionalObserver, SlidingSurface
from flexlink_control.core.errors import ConfigError

__all__ = ["FOSMC", "StepResult", "dither_table"]

_TWO_OVER_PI = 2.0 / math.pi


def dither_table(amplitude: float, frequency: float, rate_hz: float) -> np.ndarray | None:
    """One period of a sinusoidal dither, sampled at ``rate_hz``: ``amplitude sin(2 pi k / n)``
    for k = 0 .. n - 1, n = rate_hz / frequency rounded (at least 2 samples); None for none.

    Added to the command, a dither of an amplitude above the hub's breakaway torque keeps the
    hub slipping: Coulomb friction F sgn(w) then acts on the slow motion like viscous damping
    of about 2 F / (pi W) at a dither rate amplitude W (its describing function for a small
    rate under a large sinusoid), which the friction check (``design.hub_damping_scan``) shows
    the loop stable for, where stick-slip made it hunt.

    Parameters
    ----------
    amplitude : float
        The dither's amplitude [N m] (0: none).
    frequency : float
        Its frequency [Hz].
    rate_hz : float
        The control rate [Hz].
    """
    if not amplitude > 0.0:
        return None
    n = max(2, int(round(rate_hz / frequency)))
    return amplitude * np.sin(2.0 * math.pi * np.arange(n) / n)


@dataclass
class StepResult:
    """What one step produced (all SI units)."""

    u: float  # torque before saturation [N m]
    u_applied: float  # torque after saturation and rate limit [N m]
    sigma: float  # estimated sliding variable
    g0: float  # first functional estimate g_hat[0]
    g1: float  # second functional estimate g_hat[1] = Gamma x_hat


class FOSMC:
    """Discrete functional-observer based sliding mode controller.

    :meth:`step` takes the driver's reported torque (``effort``) to correct the observer.

    Parameters
    ----------
    observer : FunctionalObserver
        A verified discrete observer.
    surface : SlidingSurface
        The sliding surface sigma = Gamma (x - x_d).
    GB : float
        Gamma B of the continuous design model.
    nq : int
        Number of generalised coordinates of the design model (modes + 1):
        theta sits at index 0 and theta' at index nq of the state.
    u_max : float
        Torque limit [N m] (> 0, ``inf`` for none).
    boundary_layer : float
        0 for sgn, else the width phi of sat(sigma/phi).
    rate_limit : float
        Largest torque change per sample [N m/sample], ``inf`` for none.
    dither : ndarray, optional
        One period of a dither added to the command after the rate limit, within u_max
        (:func:`dither_table`); the observer is fed the command with it.
    friction : (float, int, float), optional
        Hub friction compensation under the dither, (F, n, W): F (2 / pi) asin(v / W) added to
        the command (v clipped to +-W), v the hub's rate measured over the last n samples (one
        dither period: the dither's own motion averages out), W the hub's rate amplitude under
        the dither (Coulomb friction under a dither acts on the slow motion as this); the
        observer is fed the command without it (what the arm nets).
    x0_map : ndarray, shape (v, 2)
        Maps the first measurement to the initial observer state
        (``T x_rest(y)``: the state at rest with the least deflection that
        explains y, :func:`~flexlink_control.core.design.rest_state_map`).
    delay_periods : int
        The driver's timing contract: periods from a command's computation to its action.
    reference_gains : tuple of 4 float, optional
        Gamma x_d per theta_d and its first three derivatives (default: the paper's x_d,
        Gamma's position and rate entries).
    measurement_offsets : (float, float)
        What the modes beyond the design model add to theta_c, theta_t per unit theta_d''
        (taken off the measurement).
    planned : bool
        The reference is a plan: its tuple carries Gamma x_d, Gamma x_d' and the measurement's
        offsets (:class:`~flexlink_control.core.planning.PlannedReference`).
    feedthrough : float
        A tip accelerometer's feedthrough D (y_t = C x + D u); 0 for none.
    """

    def __init__(
        self,
        observer: FunctionalObserver,
        surface: SlidingSurface,
        GB: float,
        nq: int,
        *,
        u_max: float = 0.5,
        boundary_layer: float = 0.0,
        rate_limit: float = math.inf,
        dither: np.ndarray | None = None,
        friction: tuple[float, int, float] | None = None,
        delay_periods: int = 0,
        x0_map: np.ndarray | None = None,
        reference_gains: tuple[float, float, float, float] | None = None,
        measurement_offsets: tuple[float, float] = (0.0, 0.0),
        planned: bool = False,
        feedthrough: float = 0.0,
    ) -> None:
        self.accepts_effort = True
        #: a tip accelerometer's feedthrough D (y_t = C x + D u): the command that acted just
        #: before the measurement times D is taken off it (the reported effort when there is one)
        self.feedthrough = float(feedthrough)
        if observer.dt is None:
            raise ConfigError("FOSMC runs a discrete-time observer; this one is continuous-time")
        if not u_max > 0.0:
            raise ConfigError(f"control.u_max must be positive; got {u_max!r}")
        if not boundary_layer >= 0.0:
            raise ConfigError(f"control.boundary_layer must be >= 0; got {boundary_layer!r}")
        if not rate_limit > 0.0:
            raise ConfigError(f"control.rate_limit must be positive; got {rate_limit!r}")
        self.observer = observer
        self.surface = surface
        self.dt = float(observer.dt)
        v = observer.order
        p = observer.L.shape[1]
        # One matrix for the per-sample product: [g_hat; N eta' + L y] = M @ [y; eta; e], with
        # eta' = eta + H e the observer corrected by a reported effort's difference e from the
        # torque it was fed (0 without one): the correction is a column of the product
        D, N, H = observer.D, observer.N, observer.H
        self._M = np.ascontiguousarray(
            np.vstack([np.hstack([observer.G, D, D @ H]), np.hstack([observer.L, N, N @ H])])
        )
        self._H = np.ascontiguousarray(H[:, 0])
        self._w = np.zeros(p + v + 1)
        self._p, self._v = p, v
        # the product's result and H side by side: [g_hat; N eta' + L y; H], so that the
        # update eta_{k+1} = (N eta' + L y) + H u is one product too, of X = [N eta' + L y, H]
        # (a view, its columns the two) with (1, u)
        self._buf = np.zeros(2 + 2 * v)
        self._buf[2 + v :] = self._H
        self._c2 = np.array([1.0, 0.0])
        self._views()
        self._hu = np.zeros(v)
        gam = surface.Gamma[0]
        self._g_pos = float(gam[0])
        self._g_vel = float(gam[nq])
        # Gamma x_d = sum_k r_k (k-th derivative of theta_d): the paper's x_d = [theta_d, 0..,
        # theta_d', 0..] gives (Gamma_theta, Gamma_theta', 0, 0); a reference state with the
        # modes' deflection (reference.feedforward: quasi_static) has terms in the second and
        # third derivatives too.
        r = (self._g_pos, self._g_vel, 0.0, 0.0) if reference_gains is None else reference_gains
        self.reference_gains = tuple(float(v) for v in r)
        self._g_pos, self._g_vel, self._g_acc, self._g_jerk = self.reference_gains
        self._higher = bool(self._g_acc or self._g_jerk)
        # (theta_c, theta_t) per unit theta_d'' that the modes beyond the design model add
        # statically (reference.feedforward: quasi_static), taken off the measurement before the
        # observer sees it
        self.measurement_offsets = tuple(float(v) for v in measurement_offsets)
        self._off_c, self._off_t = self.measurement_offsets
        self._offsets = bool(self._off_c or self._off_t)
        #: a planned reference (:class:`~flexlink_control.core.planning.PlannedReference`): its
        #: tuple is (theta_d, Gamma x_d, Gamma x_d', dy_c, dy_t), the products and the
        #: measurement's offsets along the plan given, not made from theta_d's derivatives
        self.planned = bool(planned)
        self._inv_gb = 1.0 / GB
        self._k1 = surface.k1
        self._k2_gb = surface.k2 / GB
        self.u_max = float(u_max)
        self.boundary_layer = float(boundary_layer)
        self.rate_limit = float(rate_limit)
        self._rate_limited = math.isfinite(self.rate_limit)
        self._x0_map = np.zeros((v, p)) if x0_map is None else np.asarray(x0_map, dtype=float)
        self._u_prev = 0.0
        #: one period of the dither added to the command (:func:`dither_table`), or None
        self.dither = (
            None if dither is None or not np.any(dither) else tuple(float(v) for v in dither)
        )
        self._dither_k = 0
        self.friction = None
        if friction is not None and friction[0] > 0.0:
            fc, n, wd = friction
            if not (int(n) >= 1 and wd > 0.0):
                raise ConfigError(f"friction compensation needs a window and a rate: {n}, {wd}")
            self.friction = (float(fc), int(n), float(wd))
        self._ring = [0.0] * (self.friction[1] if self.friction else 1)
        self._ring_i = 0
        self._ring_n = 0
        #: the torques fed, newest last (the last one is what the observer was last fed): the
        #: one fed delay_periods before the last is what the driver's timing contract says
        #: acted over the period a reported effort describes
        self.set_delay_periods(delay_periods)
        self.initialised = False

    def __setstate__(self, state: dict) -> None:
        """A law unpickled (made in another process: the re-planned move's fit): its views onto
        its own buffers again (pickle copies a view as an array of its own).
        """
        self.__dict__.update(state)
        self._views()

    def _views(self) -> None:
        """Preallocated views: the per-sample path makes no new arrays."""
        p, v = self._p, self._v
        self._w_eta = self._w[p : p + v]
        self._out = self._buf[: 2 + v]
        self._out_eta = self._buf[2 : 2 + v]
        self._X = self._buf[2:].reshape(2, v).T  # columns: N eta' + L y, and H

    # ------------------------------------------------------------------
    @property
    def product(self) -> np.ndarray:
        """M of the per-sample product ``[g_hat; N eta' + L y] = M @ [y; eta; e]`` (``eta' = eta
        + H e``, ``e`` a reported effort's difference from the torque fed).
        """
        return self._M

    @property
    def input_column(self) -> np.ndarray:
        """H: the observer's update per unit torque applied."""
        return self._H

    @property
    def buffer(self) -> np.ndarray:
        """The working vector ``[y; eta; e]`` (its eta part is the observer's state)."""
        return self._w

    @property
    def update(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(out, X, c, eta)``: ``out`` the product's result ``[g_hat; N eta' + L y]``, then the
        update ``eta = X @ c`` with ``c = (1, u)``, X's columns the end of ``out`` and H; views
        of the law's buffers (:meth:`step` inlined).
        """
        return self._out, self._X, self._c2, self._w_eta

    @property
    def corrects_measurement(self) -> bool:
        """Whether :meth:`corrected` changes a measurement (a planned reference, or the
        quasi-static offsets of modes beyond the design model).
        """
        return self.planned or self._offsets

    def corrected(self, theta_c: float, theta_t: float, ref) -> tuple[float, float]:
        """The measurement the observer takes: what the reference ``ref`` (theta_d with its
        derivatives, or a planned reference's tuple) says the modes beyond the design model add,
        taken off.

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        ref : tuple of float
            The reference tuple of the sample (as :meth:`law` takes it).
        """
        if self.planned:  # the plan's modes beyond the design model, along the plan
            return theta_c - ref[3], theta_t - ref[4]
        if self._offsets:
            return theta_c - self._off_c * ref[2], theta_t - self._off_t * ref[2]
        return theta_c, theta_t

    @property
    def eta(self) -> np.ndarray:
        """Observer state (a view of the internal buffer)."""
        return self._w_eta

    def initial_eta(self, y: tuple[float, float] | np.ndarray) -> np.ndarray:
        """The observer's start for measurement y: T times the least-deflection rest state.

        Parameters
        ----------
        y : (float, float)
            The first measurement (theta_c, theta_t) [rad].
        """
        return self._x0_map @ np.asarray(y, dtype=float)

    def reset(self, y: tuple[float, float] | np.ndarray | None = None) -> None:
        """Re-initialise the observer, from measurement y when given (else zero).

        Parameters
        ----------
        y : (float, float), optional
            The first measurement (theta_c, theta_t) [rad]; None: zero.
        """
        p = self._p
        self._w[:] = 0.0
        if y is not None:
            self._w[p : p + self._v] = self.initial_eta(y)
        self._u_prev = 0.0
        self._dither_k = 0
        self._ring_i = self._ring_n = 0
        self.set_delay_periods(self.delay_periods)  # the history forgotten
        self.initialised = y is not None

    def law(
        self,
        g0: float,
        g1: float,
        theta_d: float,
        dtheta_d: float,
        ddtheta_d: float,
        d3theta_d: float = 0.0,
        d4theta_d: float = 0.0,
    ) -> tuple[float, float, float]:
        """The scalar part of the law: (u, u_applied, sigma) from the functional estimates and
        the reference with its derivatives (the third and fourth only matter with
        ``reference_gains`` that use them).

        Updates the rate limiter's memory; does not touch the observer.

        Parameters
        ----------
        g0, g1 : float
            The functional estimates (g0 = the equivalent control's estimate, g1 = Gamma x).
        theta_d, dtheta_d, ddtheta_d : float
            The reference and its first two derivatives (with a planned reference: theta_d, Gamma
            x_d and Gamma x_d').
        d3theta_d, d4theta_d : float
            The third and fourth derivatives (with a planned reference: the measurement's offsets,
            not used here).
        """
        if self.planned:  # the reference tuple carries Gamma x_d and Gamma x_d' themselves
            gxd, gdxd = dtheta_d, ddtheta_d
        else:
            gxd = self._g_pos * theta_d + self._g_vel * dtheta_d
            gdxd = self._g_pos * dtheta_d + self._g_vel * ddtheta_d
        if self._higher and not self.planned:
            gxd += self._g_acc * ddtheta_d + self._g_jerk * d3theta_d
            gdxd += self._g_acc * d3theta_d + self._g_jerk * d4theta_d
        sigma = g1 - gxd
        phi = self.boundary_layer
        if phi > 0.0:
            sw = sigma / phi
            sw = 1.0 if sw > 1.0 else (-1.0 if sw < -1.0 else sw)
        else:
            sw = 1.0 if sigma > 0.0 else (-1.0 if sigma < 0.0 else 0.0)
        u = g0 - self._k2_gb * sw + self._inv_gb * (gdxd + self._k1 * gxd)
        ua = u
        if self._rate_limited:
            lo, hi = self._u_prev - self.rate_limit, self._u_prev + self.rate_limit
            ua = hi if ua > hi else (lo if ua < lo else ua)
        um = self.u_max
        ua = um if ua > um else (-um if ua < -um else ua)
        self._u_prev = ua
        dither = self.dither
        if dither is not None:  # after the rate limiter (which sees the law's torque)
            k = self._dither_k
            ua += dither[k]
            self._dither_k = k + 1 if k + 1 < len(dither) else 0
            ua = um if ua > um else (-um if ua < -um else ua)
        return u, ua, sigma

    def _compensated(self, ua: float, yc: float) -> tuple[float, float]:
        """The command with the friction compensation, and what the observer is fed (the
        command without it); ``yc`` the measured hub angle.
        """
        fc, n, wd = self.friction
        ring, i = self._ring, self._ring_i
        old = ring[i]
        ring[i] = yc
        self._ring_i = i + 1 if i + 1 < n else 0
        if self._ring_n < n:  # not a window yet
            self._ring_n += 1
            return ua, ua
        x = (yc - old) / (n * self.dt * wd)
        x = 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
        comp = fc * _TWO_OVER_PI * math.asin(x)
        um = self.u_max
        uc = ua + comp
        uc = um if uc > um else (-um if uc < -um else uc)
        return uc, uc - comp

    @property
    def _fed(self) -> float:
        """The torque the observer was last fed."""
        return self._fed_hist[-1]

    @_fed.setter
    def _fed(self, u: float) -> None:
        self._fed_hist[-1] = u

    @property
    def expected_effort(self) -> float:
        """The torque the timing contract says acts over the period the next measurement ends:
        the command fed ``delay_periods`` before the last one.
        """
        return self._fed_hist[0]

    def set_delay_periods(self, d: int) -> None:
        """The driver's timing contract (see ``control.delay_periods``); forgets the history.

        Parameters
        ----------
        d : int
            Periods from a command's computation to its action (>= 0).
        """
        if isinstance(d, bool) or not isinstance(d, int) or d < 0:
            raise ConfigError(f"control.delay_periods must be an integer >= 0; got {d!r}")
        self.delay_periods = d
        self._fed_hist = [0.0] * (d + 1)

    def retract(self, acted: float) -> None:
        """The last step's command was not sent (fo_smc's no-burst rule: the answer to a
        measurement that waited in a queue is withheld); ``acted`` is the torque that acts
        instead (the last one sent). The observer's last update and the rate limiter's memory
        are corrected to it, exactly as :meth:`step` corrects with a reported effort.

        Parameters
        ----------
        acted : float
            The torque that acts instead [N m].
        """
        np.multiply(self._H, acted - self._fed, out=self._hu)
        np.add(self._w_eta, self._hu, out=self._w_eta)
        self._fed = float(acted)
        self._u_prev = float(acted)

    def step(
        self,
        theta_c: float,
        theta_t: float,
        theta_d: float,
        dtheta_d: float = 0.0,
        ddtheta_d: float = 0.0,
        d3theta_d: float = 0.0,
        d4theta_d: float = 0.0,
        effort: float | None = None,
    ) -> StepResult:
        """One control step; returns torque and signals.  Initialises on first call.

        ``effort``: the torque that actually acted over the period that ended at this
        measurement, as the driver reports it (``JointState.effort``). The observer is fed
        each command as it is computed; under the driver's timing contract the period's torque
        is the command fed ``delay_periods`` before the last one. A reported effort that differs
        from it (a command that came late, was lost or clamped) corrects the observer by the
        difference, exactly as the update is linear in the torque: ``eta_k += H (effort -
        expected)``. With ``delay_periods`` 0 the expected torque is the last one fed.

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        theta_d, dtheta_d, ddtheta_d, d3theta_d, d4theta_d : float
            The reference and its derivatives (a planned reference's tuple: theta_d, Gamma x_d,
            Gamma x_d', dy_c, dy_t).
        effort : float, optional
            The torque the driver reports as acting over the period that ended at this measurement.
        """
        yc_measured = theta_c
        w = self._w
        # the reported effort's correction eta += H (effort - expected): the product's column
        w[-1] = effort - self._fed_hist[0] if effort is not None and self.initialised else 0.0
        if self.feedthrough:  # an accelerometer: D times the command acting before t_k
            acted = effort if effort is not None else self._fed_hist[0]
            theta_t -= self.feedthrough * (acted if self.initialised else 0.0)
        if self.planned or self._offsets:
            theta_c, theta_t = self.corrected(
                theta_c, theta_t, (theta_d, dtheta_d, ddtheta_d, d3theta_d, d4theta_d)
            )
        if not self.initialised:
            self.reset((theta_c, theta_t))
        w[0] = theta_c
        w[1] = theta_t
        out = self._out
        np.dot(self._M, w, out=out)
        g0, g1 = out[:2].tolist()
        u, ua, sigma = self.law(g0, g1, theta_d, dtheta_d, ddtheta_d, d3theta_d, d4theta_d)
        fed = ua
        if self.friction is not None:
            ua, fed = self._compensated(ua, yc_measured)
        # eta_{k+1} = N eta' + L y + H u_applied: one product
        c2 = self._c2
        c2[1] = fed
        np.dot(self._X, c2, out=self._w_eta)
        hist = self._fed_hist  # (reset() above may have made a new one)
        hist.pop(0)
        hist.append(ua)
        return StepResult(u=u, u_applied=ua, sigma=sigma, g0=g0, g1=g1)
