"""The closed loop of a design with a (truth) plant: its matrix, spectral radius, the
saturation gain scan, and the paper's composite matrix (eq. 24).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from flexlink_control.core.design.observer import FunctionalObserver

__all__ = [
    "closed_loop_matrix",
    "delayed_closed_loop_matrix",
    "delay_radii",
    "spectral_radius",
    "spectral_radii",
    "GAIN_GRID",
    "GainScan",
    "gain_reduction_scan",
    "DAMPING_GRID",
    "DampingScan",
    "hub_damping_scan",
    "hub_damping_truths",
    "NoiseGain",
    "noise_gain",
    "composite_matrix",
]


def _loop_parts(
    obs: FunctionalObserver, Ad_t: np.ndarray, Bd_t: np.ndarray, C_t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(M0, M1) with the loop of :func:`closed_loop_matrix` at gain g equal to M0 + g M1."""
    nx = Ad_t.shape[0]
    Ky, Ke = obs.G[:1] @ C_t, obs.D[:1]
    M0 = np.zeros((nx + obs.order, nx + obs.order))
    M0[:nx, :nx] = Ad_t
    M0[nx:, :nx] = obs.L @ C_t
    M0[nx:, nx:] = obs.N
    M1 = np.vstack([np.hstack([Bd_t @ Ky, Bd_t @ Ke]), np.hstack([obs.H @ Ky, obs.H @ Ke])])
    return M0, M1


def closed_loop_matrix(
    obs: FunctionalObserver, Ad_t: np.ndarray, Bd_t: np.ndarray, C_t: np.ndarray, gain: float = 1.0
) -> np.ndarray:
    """Discrete closed loop of the observer-based controller and a (truth) plant.

    Linear part only (no switching term, no saturation): ``u = gain [1 0] g_hat``,
    the same torque applied to the plant and fed to the observer. ``gain < 1`` is
    what a saturated actuator does to the loop (see ``gain_reduction_scan``).

    Parameters
    ----------
    obs : FunctionalObserver
        The discrete observer of the law.
    Ad_t, Bd_t, C_t : ndarray
        The (truth) plant's ZOH matrices and output matrix.
    gain : float
        A factor on the command (saturation's describing function).
    """
    M0, M1 = _loop_parts(obs, Ad_t, Bd_t, C_t)
    return M0 + gain * M1


def delayed_closed_loop_matrix(
    obs: FunctionalObserver,
    Ad_t: np.ndarray,
    Bd_t: np.ndarray,
    C_t: np.ndarray,
    gain: float = 1.0,
    periods: int = 1,
) -> np.ndarray:
    """The closed loop of :func:`closed_loop_matrix` with the command reaching the plant
    ``periods`` periods late (``x_{k+1} = Ad x_k + Bd u_{k-periods}``) while the observer is fed
    the command it computed (``u_k``): state ``[x; eta; u_{k-1}; ...; u_{k-periods}]``. A
    realtime loop answers within a period, so one period bounds what its transport delay does;
    more bound answers that miss the driver's next tick.

    Parameters
    ----------
    obs : FunctionalObserver
        The discrete observer of the law.
    Ad_t, Bd_t, C_t : ndarray
        The (truth) plant's ZOH matrices and output matrix.
    gain : float
        A factor on the command.
    periods : int
        The periods from the command's computation to its action (1 or more).
    """
    if periods < 1:
        raise ValueError(f"the command is at least one period late here; got {periods}")
    nx, v = Ad_t.shape[0], obs.order
    Ky = gain * (obs.G[:1] @ C_t)
    Ke = gain * obs.D[:1]
    n = nx + v + periods
    M = np.zeros((n, n))
    M[:nx, :nx] = Ad_t
    M[:nx, -1:] = Bd_t
    M[nx : nx + v, :nx] = obs.L @ C_t + obs.H @ Ky
    M[nx : nx + v, nx : nx + v] = obs.N + obs.H @ Ke
    M[nx + v, :nx] = Ky[0]
    M[nx + v, nx : nx + v] = Ke[0]
    for j in range(1, periods):  # the commands in flight, one period older each
        M[nx + v + j, nx + v + j - 1] = 1.0
    return M


def delay_radii(
    obs: FunctionalObserver, Ad_t: np.ndarray, Bd_t: np.ndarray, C_t: np.ndarray, most: int
) -> tuple[float, ...]:
    """The closed loop's spectral radius with the command 1, 2, ..., ``most`` periods late
    (:func:`delayed_closed_loop_matrix`).

    Parameters
    ----------
    obs : FunctionalObserver
        The discrete observer of the law.
    Ad_t, Bd_t, C_t : ndarray
        The (truth) plant's ZOH matrices and output matrix.
    most : int
        The longest delay [periods] (1 or more).
    """
    return tuple(
        spectral_radius(delayed_closed_loop_matrix(obs, Ad_t, Bd_t, C_t, periods=d))
        for d in range(1, most + 1)
    )


def spectral_radius(M: np.ndarray) -> float:
    """The largest eigenvalue magnitude of ``M``.

    Parameters
    ----------
    M : ndarray
        A square matrix.
    """
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def spectral_radii(
    obs: FunctionalObserver, truths: Sequence[tuple], gains: Sequence[float] = (1.0,)
) -> np.ndarray:
    """Spectral radii of :func:`closed_loop_matrix` for every truth ``(Ad, Bd, C)`` of ``truths``
    (all with one state dimension) at every loop gain of ``gains``: shape (truths, gains).

    The loop is affine in the gain, M(g) = M0 + g M1, so all matrices are built by broadcasting and
    their eigenvalues come from one stacked ``numpy.linalg.eigvals`` call: the tuner's inner loop.

    Parameters
    ----------
    obs : FunctionalObserver
        The discrete observer of the law.
    truths : sequence of (Ad, Bd, C)
        The plants.
    gains : sequence of float
        Factors on the command.
    """
    g = np.asarray(gains, dtype=float)
    mats = []
    for t in truths:
        M0, M1 = _loop_parts(obs, *t)
        mats.append(M0[None] + g[:, None, None] * M1[None])
    stack = np.concatenate(mats)
    rho = np.max(np.abs(np.linalg.eigvals(stack)), axis=-1)
    return rho.reshape(len(truths), g.size)


#: Loop-gain factors of the saturation scan: 0.02 .. 1, log-spaced (a linear command 50x the torque
#: limit maps to ~0.025).
GAIN_GRID = tuple(float(g) for g in np.logspace(math.log10(0.02), 0.0, 25))


@dataclass(frozen=True)
class GainScan:
    """The closed loop's spectral radius ``rho`` at each loop gain of ``gains`` (ascending).

    ``stable_down_to`` is the smallest grid gain g such that the loop is stable for every
    grid gain in [g, 1] (None if unstable at 1).
    """

    gains: tuple[float, ...]
    rho: tuple[float, ...]
    unstable_gains: tuple[float, ...]
    stable_down_to: float | None


def gain_reduction_scan(
    obs: FunctionalObserver,
    Ad_t: np.ndarray,
    Bd_t: np.ndarray,
    C_t: np.ndarray,
    gains: Sequence[float] = GAIN_GRID,
) -> GainScan:
    """Spectral radius of the closed loop with the control scaled by each factor in ``gains``.

    A saturation ``sat(u)`` acts on a large command like a gain between 0 and 1
    (its describing function). A loop stable at gain 1 but unstable for some
    smaller gain is *conditionally stable*: once the torque saturates it can lock
    into a saturated oscillation although its linearisation is stable. The
    full-state SMC with the paper's surface is stable for every gain in (0, 1];
    an observer-based loop need not be.

    Parameters
    ----------
    obs : FunctionalObserver
        The discrete observer of the law.
    Ad_t, Bd_t, C_t : ndarray
        The (truth) plant's ZOH matrices and output matrix.
    gains : sequence of float
        The factors scanned.
    """
    gs = [float(g) for g in sorted(gains)]
    rho = spectral_radii(obs, [(Ad_t, Bd_t, C_t)], gs)[0].tolist()
    low = None
    for g, r in zip(reversed(gs), reversed(rho), strict=True):
        if r >= 1.0:
            break
        low = g
    return GainScan(
        gains=tuple(gs),
        rho=tuple(rho),
        unstable_gains=tuple(g for g, r in zip(gs, rho, strict=True) if r >= 1.0),
        stable_down_to=low,
    )


#: Hub viscous damping of the friction scan, as multiples of the arm's own scale J * omega_1
#: (rigid inertia times the first natural frequency): 1e-3 .. 1e4, log-spaced.
DAMPING_GRID = tuple(float(c) for c in np.logspace(-3.0, 4.0, 22))


@dataclass(frozen=True)
class DampingScan:
    """The closed loop's spectral radius ``rho`` with viscous hub damping ``c`` [N m s/rad] added
    to the plant, for each ``c`` of ``damping`` (ascending).

    Coulomb friction F_c sgn(w) acts on a hub swinging at velocity amplitude W like viscous
    damping 4 F_c / (pi W) (its describing function), every value from 0 (fast) to infinity
    (stuck) as W varies. A loop that is unstable for some damping c is therefore predicted to
    lock into a friction limit cycle ("hunting") where 4 F_c / (pi W) = c, whatever F_c: a
    Coulomb torque of 0.02 N m made the shipped default swing its hub by +-38 mrad at 1.5 Hz.
    """

    damping: tuple[float, ...]
    rho: tuple[float, ...]
    unstable_damping: tuple[float, ...]

    @property
    def stable(self) -> bool:
        """Whether every scanned damping gives a stable loop."""
        return not self.unstable_damping

    @property
    def worst(self) -> float:
        """The largest spectral radius over the scan."""
        return max(self.rho)


def hub_damping_truths(
    truth, dt: float, scale: float, grid: Sequence[float] = DAMPING_GRID
) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    """``(c, Ad, Bd, C)`` of the continuous model ``truth`` (a StateSpace) with hub damping
    c = ``scale`` * g for each g of ``grid``, zero-order hold at ``dt``: the plants of
    :func:`hub_damping_scan`, computed once.

    Parameters
    ----------
    truth : StateSpace
        The continuous truth model.
    dt : float
        The period [s].
    scale : float
        The damping per unit of the grid [N m s/rad].
    grid : sequence of float
        The relative dampings.
    """
    out = []
    for g in sorted(grid):
        c = float(scale * g)
        m = truth.with_hub_damping(c)
        out.append((c, *m.discretize(dt), m.C))
    return out


def hub_damping_scan(obs: FunctionalObserver, truths: Sequence[tuple]) -> DampingScan:
    """The loop of :func:`closed_loop_matrix` on each plant of :func:`hub_damping_truths`.

    Parameters
    ----------
    obs : FunctionalObserver
        The discrete observer of the law.
    truths : sequence of (c, Ad, Bd, C)
        The plants of :func:`hub_damping_truths`.
    """
    cs = tuple(t[0] for t in truths)
    rho = tuple(spectral_radii(obs, [t[1:] for t in truths])[:, 0].tolist())
    return DampingScan(
        damping=cs,
        rho=rho,
        unstable_damping=tuple(c for c, r in zip(cs, rho, strict=True) if r >= 1.0),
    )


@dataclass(frozen=True)
class NoiseGain:
    """Torque standard deviation [N m] per rad of white measurement noise (per sample), from the
    H2 norm of the discrete linear loop: on theta_c alone, on theta_t alone, on both (equal,
    independent).
    """

    hub: float
    tip: float
    both: float

    def torque_std(self, noise_std: float) -> float:
        """The torque's std for white noise of ``noise_std`` rad on both angles (linear loop).

        Parameters
        ----------
        noise_std : float
            The noise's std on both angles [rad].
        """
        return self.both * noise_std

    def at(self, hub_std: float, tip_std: float) -> float:
        """The torque's std for independent white noise of these stds on the two channels (the
        squared H2 norm adds over independent inputs).

        Parameters
        ----------
        hub_std, tip_std : float
            The noise's std on each channel.
        """
        return math.hypot(self.hub * hub_std, self.tip * tip_std)

    def describe_at(self, sensor_noise: tuple[float, float], u_max: float, unit: str) -> str:
        """One line: the command's std at the sensors' noise (``verify.sensor_noise``), in
        ``unit`` and as a fraction of ``u_max`` (what ``flexlink design`` and ``flexlink tune``
        print).

        Parameters
        ----------
        sensor_noise : (float, float)
            The noise's std on the hub and tip channels.
        u_max : float
            The command limit.
        unit : str
            The command's unit.
        """
        hub, tip = sensor_noise
        at = self.at(hub, tip)
        return (
            f"command std at the sensors' noise (verify.sensor_noise {hub:.3g}, {tip:.3g}): "
            f"{at:.3g} {unit}, {100 * at / u_max:.2g} % of u_max"
        )


def h2_norm(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> float:
    """The H2 norm of the discrete system (A, B, C, D): sqrt(trace(C P C' + D D')) with P the
    controllability Gramian, ``P = A P A' + B B'`` (python-control's ``dlyap``); ``inf`` when
    A is not Schur stable.

    ``control.norm(p=2)`` is not used: it returns ``inf`` for a stable loop whenever an
    eigenvalue of P comes out at -1e-17 instead of 0 (one noise channel does not reach every
    state), which it reads as a pole on the unit circle; for example a tuned design whose hub
    channel it called infinite while this gives 2317 N m/rad.
    """
    import control  # python-control: the Lyapunov solve

    if spectral_radius(A) >= 1.0:
        return math.inf
    P = control.dlyap(A, B @ B.T, method="scipy")
    v = float(np.trace(C @ P @ C.T + D @ D.T))
    return math.sqrt(max(v, 0.0))


def noise_gain(
    obs: FunctionalObserver,
    Ad_t: np.ndarray,
    Bd_t: np.ndarray,
    C_t: np.ndarray,
    dt: float,
    *,
    per_channel: bool = True,
) -> NoiseGain:
    """The H2 norms (python-control, ``control.norm(p=2)``) from measurement noise n on
    y = C x + n to the torque u = G0 y + D0 eta of the loop of :func:`closed_loop_matrix`.

    The std of u for white noise of std s on a channel is s times that channel's norm; the
    saturation makes a real loop quieter than this once the torque reaches the limit. Without
    ``per_channel`` only ``both`` is computed (hub and tip are NaN): a third of the work.

    Parameters
    ----------
    obs : FunctionalObserver
        The discrete observer of the law.
    Ad_t, Bd_t, C_t : ndarray
        The (truth) plant's ZOH matrices and output matrix.
    dt : float
        The period [s].
    per_channel : bool
        Also each channel's norm (hub, tip), not only both's.
    """
    M = closed_loop_matrix(obs, Ad_t, Bd_t, C_t)
    G0, D0 = obs.G[:1], obs.D[:1]
    Bn = np.vstack([Bd_t @ G0, obs.L + obs.H @ G0])
    Cu = np.hstack([G0 @ C_t, D0])

    def h2(cols):
        return h2_norm(M, Bn[:, cols], Cu, G0[:, cols])

    if not per_channel:
        return NoiseGain(hub=math.nan, tip=math.nan, both=h2([0, 1]))
    return NoiseGain(hub=h2([0]), tip=h2([1]), both=h2([0, 1]))


def command_noise_std(
    obs: FunctionalObserver,
    Ad_t: np.ndarray,
    Bd_t: np.ndarray,
    C_t: np.ndarray,
    sensor_noise: tuple[float, float],
) -> float:
    """The command's std under independent white noise of std ``sensor_noise`` (hub, tip
    channel) on the measurements: one H2 solve of :func:`noise_gain`'s loop with the noise
    inputs scaled (``inf`` when the loop is unstable).
    """
    M = closed_loop_matrix(obs, Ad_t, Bd_t, C_t)
    G0, D0 = obs.G[:1], obs.D[:1]
    S = np.diag(np.asarray(sensor_noise, dtype=float))
    Bn = np.vstack([Bd_t @ G0, obs.L + obs.H @ G0]) @ S
    return h2_norm(M, Bn, np.hstack([G0 @ C_t, D0]), G0 @ S)


def composite_matrix(
    A: np.ndarray, B: np.ndarray, F: np.ndarray, obs: FunctionalObserver
) -> np.ndarray:
    """The paper's composite A_C = [[A + B[1 0]F, -B[1 0]D], [0, N]] (eq. 24).

    Parameters
    ----------
    A, B : ndarray
        The design model's state and input matrices.
    F : ndarray
        The functional matrix.
    obs : FunctionalObserver
        The observer.
    """
    nx, v = A.shape[0], obs.order
    top = np.hstack([A + B @ F[:1], -B @ obs.D[:1]])
    bot = np.hstack([np.zeros((v, nx)), obs.N])
    return np.vstack([top, bot])
