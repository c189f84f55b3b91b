"""flexlink_control.tools.tuning: the noise term of the cost and flexlink tune's policy for it."""

from __future__ import annotations

import pytest

from flexlink_control.core.assembly import design_problem
from flexlink_control.core.design import command_noise_std, disturbance_functional
from flexlink_control.core.model import state_space
from flexlink_control.core.parameters.config import ControllerConfig
from flexlink_control.sim.loader import controller_params
from flexlink_control.tools.tuning import (
    FRICTION_WEIGHT,
    SENSOR_NOISE_WEIGHT,
    NoiseWeighting,
    SearchOptions,
    TuneObjective,
    noise_weighting,
    tune_observer,
    warm_start,
)


def test_noise_weighting_policy():
    # ideal sensors: no noise term (an arm without noise keeps its speed)
    assert noise_weighting((0.0, 0.0), 0.5) == NoiseWeighting()
    # measured noise: the command std at that noise as a fraction of u_max
    w = noise_weighting((1e-5, 2e-5), 0.5)
    assert w.noise_std == (1e-5, 2e-5)
    assert w.weight == pytest.approx(SENSOR_NOISE_WEIGHT / 0.5)
    assert noise_weighting((1e-5, 2e-5), 10.0).weight == pytest.approx(SENSOR_NOISE_WEIGHT / 10)
    # an explicit weight keeps its old meaning: 1 mrad on both channels
    e = noise_weighting((1e-5, 2e-5), 0.5, weight=0.3)
    assert (e.weight, e.noise_std) == (0.3, (1e-3, 1e-3)) and "--noise-weight 0.3" in e.why


CFG = ControllerConfig.from_params(controller_params())


def _search(w_noise, noise_std):
    md, _, _, F = design_problem(CFG)
    dist = CFG.observer.disturbance
    return tune_observer(
        md,
        CFG.design_modes,
        CFG.verify.truth_modes,
        disturbance_functional(F) if dist else F,
        CFG.dt,
        TuneObjective(noise=NoiseWeighting(w_noise, noise_std)),
        SearchOptions(restarts=1, seed=3, maxiter=400),
        disturbance=dist,
    )


def test_the_noise_term_buys_a_quieter_command():
    """One short seeded search without and with a heavy noise term at (2e-5, 1e-5) rad: the
    weighted one ends with a command std at that noise at most 0.8 x the unweighted one's (a
    cost that ignored noise_std or w_noise would give the same design)."""
    sn = (2e-5, 1e-5)
    plain = _search(0.0, sn)
    weighted = _search(50.0 / 0.5, sn)  # a heavy weight: the wiring, not the default
    tm = state_space(CFG.model.modal(CFG.verify.truth_modes))
    tm = (*tm.discretize(CFG.dt), tm.C)
    q0 = command_noise_std(plain.observer, *tm, sn)
    q1 = command_noise_std(weighted.observer, *tm, sn)
    assert q1 <= 0.8 * q0, (q0, q1)


def test_the_objective_follows_the_designs_requirements():
    """What the result is verified on is in the cost: the friction term when the design must be
    friction-stable, the noise term from the sensors' noise; explicit weights win."""
    from dataclasses import replace

    v = CFG.verify
    plain = TuneObjective.for_design(replace(v, require_friction_stable=False), 0.5)
    assert plain.w_friction == 0.0 and plain.noise == NoiseWeighting()
    strict = TuneObjective.for_design(
        replace(v, require_friction_stable=True, sensor_noise=(1e-5, 1e-5)), 0.5
    )
    assert strict.w_friction == FRICTION_WEIGHT and strict.noise.noise_std == (1e-5, 1e-5)
    given = TuneObjective.for_design(
        replace(v, require_friction_stable=True), 0.5, friction_weight=0.0, noise_weight=0.3
    )
    assert given.w_friction == 0.0 and given.noise.weight == 0.3
    assert plain.rho_max == 0.997  # the default robustness bound; --rho-max sets it
    assert TuneObjective.for_design(v, 0.5, rho_max=0.993).rho_max == 0.993


def test_warm_start_from_the_configs_observer():
    """The shipped N (diagonal, continuous) seeds the search; the codec gives it back."""
    from dataclasses import replace

    import numpy as np

    from flexlink_control.tools.tuning import NLCodec

    z, why = warm_start(CFG.observer, CFG.dt)
    assert why is None
    v = CFG.observer.order
    Nd, L = NLCodec(v, CFG.dt).decode(z)  # the discrete N of the continuous one
    Nc = np.diag(np.reshape(CFG.observer.N, (v, v)))
    np.testing.assert_allclose(np.diag(Nd), np.exp(Nc * CFG.dt), rtol=1e-12)
    np.testing.assert_allclose(L.ravel(), np.ravel(CFG.observer.L), rtol=1e-12)
    z, why = warm_start(replace(CFG.observer, time_domain="discrete"), CFG.dt)
    assert z is None and "discrete" in why
