"""The H2 gain of the discrete loop (noise to torque) against a Lyapunov-free computation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import ortho_group

from flexlink_control.core.design.analysis import closed_loop_matrix, h2_norm, noise_gain
from flexlink_control.sim.loader import Setup


@pytest.mark.parametrize("seed", range(8))
def test_h2_of_a_stable_system_one_input_does_not_reach_everywhere(seed):
    """A Schur-stable system whose input reaches one mode only: the Gramian is singular and its
    computed eigenvalues straddle 0 (python-control 0.10's control.norm(p=2) returns inf for 34 of
    40 such seeds). Closed form: (C T e1)^2 / (1 - 0.5^2)."""
    T = ortho_group.rvs(4, random_state=seed)
    A = T @ np.diag([0.5, 0.9, 0.95, 0.99]) @ T.T
    B = T[:, :1]
    C = np.ones((1, 4))
    exact = abs(float((C @ T[:, 0])[0])) / math.sqrt(1.0 - 0.25)
    assert h2_norm(A, B, C, np.zeros((1, 1))) == pytest.approx(exact, rel=1e-10)


def test_h2_of_an_unstable_system_is_inf():
    assert h2_norm(np.array([[1.01]]), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1))) == (
        math.inf
    )


def test_noise_gain_of_the_shipped_loop_is_its_impulse_response_energy():
    """Per channel and both: sqrt(sum_k |Cu M^k Bn|^2 + |D|^2), summed over 40000 samples
    (spectral radius 0.9945: the tail is below 1e-90)."""
    s = Setup.from_files()
    d = s.design
    o = d.observer
    Ad, Bd, C = s.plant.Ad, s.plant.Bd, s.plant.ss.C  # the 5-mode truth
    M = closed_loop_matrix(o, Ad, Bd, C)
    G0, D0 = o.G[:1], o.D[:1]
    Bn = np.vstack([Bd @ G0, o.L + o.H @ G0])
    Cu = np.hstack([G0 @ C, D0])
    x = Bn.copy()
    energy = np.zeros(2)
    for _ in range(40000):
        energy += (Cu @ x)[0] ** 2
        x = M @ x
    direct = np.sqrt(energy + G0[0] ** 2)
    g = noise_gain(o, Ad, Bd, C, s.plant.dt)
    assert g.hub == pytest.approx(direct[0], rel=1e-9)
    assert g.tip == pytest.approx(direct[1], rel=1e-9)
    assert g.both == pytest.approx(math.sqrt(direct[0] ** 2 + direct[1] ** 2), rel=1e-9)
    assert d.noise.both == pytest.approx(g.both, rel=1e-9)  # what flexlink design reports


def test_command_noise_at_per_channel_stds_adds_the_channels():
    """Independent noise of different stds on the two channels: one scaled H2 solve
    (command_noise_std, what the tuner weighs) equals the per-channel norms combined,
    sqrt((g_hub s_hub)^2 + (g_tip s_tip)^2) (NoiseGain.at, what flexlink design prints)."""
    from flexlink_control.core.design import command_noise_std

    s = Setup.from_files()
    o = s.design.observer
    Ad, Bd, C = s.plant.Ad, s.plant.Bd, s.plant.ss.C
    g = noise_gain(o, Ad, Bd, C, s.plant.dt)
    for sn in [(1e-3, 1e-3), (4.4e-4, 1e-4), (0.0, 2e-5)]:
        one = command_noise_std(o, Ad, Bd, C, sn)
        assert one == pytest.approx(g.at(*sn), rel=1e-9)
    assert command_noise_std(o, Ad, Bd, C, (1e-3, 1e-3)) == pytest.approx(
        g.torque_std(1e-3), rel=1e-9
    )
