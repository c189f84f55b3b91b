"""The joint sensors: what a driver reads of the two channels at a sample.

Channel 0 is the hub angle theta_c. Channel 1 is the tip channel: the tip angle theta_t, a root
strain or a tip acceleration (the model's output row), or a deflection sensor that measures
alpha = theta_t - theta_c (the Quanser convention), whose noise and resolution act on alpha.
Each channel adds Gaussian noise, then rounds to its encoder's resolution.
:meth:`Sensor.read` is the kernel every closed loop uses.
"""

from __future__ import annotations

import numpy as np

from flexlink_control.core.errors import ConfigError

__all__ = ["Sensor"]


class Sensor:
    """Noise and resolution of the hub and tip channels.

    Parameters
    ----------
    noise_std : (float, float)
        Standard deviation of the noise on channel 0 and 1 (>= 0).
    quantization : float or (float, float)
        Resolution of each channel (0: none).
    deflection : bool
        The tip channel measures alpha = theta_t - theta_c (noise and resolution act on it);
        :meth:`read` still returns the tip angle theta_c + alpha.
    seed : int
        Seed of the noise generator.
    """

    def __init__(
        self,
        noise_std: tuple[float, float] = (0.0, 0.0),
        quantization: float | tuple[float, float] = 0.0,
        *,
        deflection: bool = False,
        seed: int = 0,
    ) -> None:
        ns = np.asarray(noise_std, dtype=float)
        if ns.shape != (2,) or np.any(ns < 0.0) or not np.all(np.isfinite(ns)):
            raise ConfigError(f"noise_std must be two non-negative numbers; got {noise_std!r}")
        q = np.broadcast_to(np.asarray(quantization, dtype=float), (2,)).copy()
        if np.any(q < 0.0) or not np.all(np.isfinite(q)):
            raise ConfigError(f"quantization must be >= 0 on both channels; got {quantization!r}")
        self.noise_std = ns
        self.quantization = q
        self.deflection = bool(deflection)
        self.seed = seed
        self._q0, self._q1 = float(q[0]), float(q[1])
        self.reset()

    @property
    def noisy(self) -> bool:
        """Whether either channel has noise."""
        return bool(self.noise_std[0] > 0.0 or self.noise_std[1] > 0.0)

    @property
    def quantized(self) -> bool:
        """Whether either channel rounds to a resolution."""
        return bool(self._q0 or self._q1)

    @property
    def ideal(self) -> bool:
        """Whether :meth:`read` returns its arguments plus the noise (no resolution, the tip
        channel as given): a fused loop may then add the noise itself.
        """
        return not (self.quantized or self.deflection)

    def reset(self) -> None:
        """The noise generator re-seeded (a run repeats)."""
        self._rng = np.random.default_rng(self.seed)

    def noise(self) -> tuple[float, float]:
        """The next noise pair (zeros without noise: no draw)."""
        if not self.noisy:
            return 0.0, 0.0
        nz = self._rng.standard_normal(2) * self.noise_std
        return float(nz[0]), float(nz[1])

    def noise_samples(self, n: int) -> np.ndarray:
        """The next ``n`` noise pairs (n x 2), as ``n`` calls of :meth:`noise` draw them.

        Parameters
        ----------
        n : int
            Number of pairs.
        """
        return self._rng.standard_normal((int(n), 2)) * self.noise_std

    def quantize(self, y: float, channel: int = 0) -> float:
        """A value as the encoder of ``channel`` (0 hub, 1 tip) reports it (0: unchanged).

        Parameters
        ----------
        y : float
            The value.
        channel : int
            0 for the hub, 1 for the tip channel.
        """
        q = self._q0 if channel == 0 else self._q1
        return q * round(y / q) if q > 0.0 else y

    def read(self, yc: float, yt: float, n0: float = 0.0, n1: float = 0.0) -> tuple[float, float]:
        """The reading of noise-free channel values ``yc``, ``yt`` with the noise pair (n0, n1).

        With a deflection sensor the noise and resolution of channel 1 act on ``yt - yc`` and
        the tip angle returned is theta_c + alpha as measured.

        Parameters
        ----------
        yc, yt : float
            Noise-free hub angle and tip channel (the tip angle for a deflection sensor).
        n0, n1 : float
            The noise of each channel for this reading.
        """
        defl = self.deflection
        if defl:
            yt -= yc
        yc += n0
        yt += n1
        q = self._q0
        if q > 0.0:
            yc = q * round(yc / q)
        q = self._q1
        if q > 0.0:
            yt = q * round(yt / q)
        return (yc, yc + yt) if defl else (yc, yt)

    def published(self, yc: float, yt: float) -> tuple[float, float]:
        """What the tip joint carries for a reading: theta_t, or the deflection theta_t -
        theta_c.

        Parameters
        ----------
        yc, yt : float
            A reading of :meth:`read`: hub and tip angle [rad].
        """
        return (yc, yt - yc) if self.deflection else (yc, yt)
