"""FO-SMC design: the paper's numbers, the theorem's conditions, refusal of invalid designs.

Numbers from ../shared/docs/paper-review.md sections 3-5 (computed from the
paper's Table 1 and printed matrices) and the paper's Table 2.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from flexlink_control.core.assembly import build_design
from flexlink_control.core.design import (
    FunctionalObserver,
    SlidingSurface,
    closed_loop_matrix,
    darouach_order_q,
    functional_matrix,
    observer_from_free,
    smallest_feasible_order,
    spectral_radius,
    surface_from_poles,
    verify_observer,
)
from flexlink_control.core.errors import ConfigError, DesignError
from flexlink_control.core.model import modal_from_table, state_space
from flexlink_control.core.model import paper as paper_data
from flexlink_control.core.params import load_params_file
from flexlink_control.core.resources import config_path

GAMMA = [6.3461, 1.8134, 4.1048, 0.8301, -0.0635, -0.1765]  # paper Table 2
K1, K2 = 67.71, 0.001
J = 0.002 + 0.5 / 3  # paper eq. 1b with Table 1


@pytest.fixture(scope="module")
def paper():
    md = modal_from_table(**paper_data.TABLE1, J=J, length=1.0, zeta=0.05)
    d2, t5 = state_space(md, 2), state_space(md, 5)
    S = SlidingSurface.make(GAMMA, K1, K2, d2.B)
    return md, d2, t5, S, functional_matrix(d2.A, d2.B, S)


def test_gamma_b_and_F1_review(paper):
    _, d2, _, S, F = paper
    assert S.GB(d2.B) == pytest.approx(1.0003, abs=1e-4)
    np.testing.assert_allclose(
        F[0], [-429.57, -149.51, -828.84, -62.53, 2.3552, 6.8578], atol=0.006, rtol=2e-4
    )
    # the paper prints F1 = [-429.69, -149.55, -829.13, -62.55, 2.3555, 6.8609]: rounding of Gamma.
    np.testing.assert_allclose(
        F[0], [-429.6914, -149.5454, -829.1284, -62.5493, 2.3555, 6.8609], rtol=1e-3
    )
    np.testing.assert_array_equal(F[1], GAMMA)


def test_no_stable_order2_observer_continuous(paper):
    _, d2, _, _, F = paper
    r = darouach_order_q(d2.A, d2.C, F, discrete=False)
    assert r.rank_condition_1 and r.exact
    np.testing.assert_allclose(np.sort(r.N_eigenvalues.real), [-72.87, 14.85], atol=0.01)
    assert r.feasible is False


def test_no_stable_order2_observer_discrete(paper):
    _, d2, _, _, F = paper
    Ad, _ = d2.discretize(1e-3)
    r = darouach_order_q(Ad, d2.C, F, discrete=True)
    assert r.feasible is False
    assert np.max(np.abs(r.N_eigenvalues)) == pytest.approx(np.exp(14.855e-3), abs=1e-4)


def test_smallest_order_search_reports_4(paper):
    _, d2, _, _, F = paper
    Ad, _ = d2.discretize(1e-3)
    rep = smallest_feasible_order(Ad, d2.C, F, tries=30)
    assert rep["orders"][2]["feasible"] is False
    assert rep["orders"][3]["feasible"] is False  # search evidence (review section 4)
    assert rep["smallest"] == 4


def test_printed_observer_violates_theorem(paper):
    _, d2, _, _, F = paper
    N = np.array([[-0.5, 2], [-2, -0.5]])
    L = np.eye(2)
    G = np.array([[216.8704, -10.7626], [0.1858, 0.0924]])
    D = np.array([[-984.9503, 159.5181], [9.6574, -1.0438]])
    H = np.array([[0.5678], [-0.7321]])
    T = np.array(
        [
            [0.5882, -0.1581, -0.0039, 0.0969, -0.0004, 0.0005],
            [-0.3529, -0.1216, -0.0181, 0.3183, -0.0788, -0.0033],
        ]
    )
    R2 = T @ d2.A - N @ T - L @ d2.C
    assert np.max(np.abs(R2)) == pytest.approx(32.5, abs=0.1)  # review: entries up to 32.5
    assert (G @ d2.C + D @ T)[0, 1] == pytest.approx(7250.2, abs=0.5)  # review: vs F[0,1] = -149.5
    np.testing.assert_allclose((T @ d2.B)[:, 0], [0.5666, -0.7333], atol=1e-3)  # review: TB
    v = verify_observer(FunctionalObserver(N, L, H, G, D, T, None), d2.A, d2.B, d2.C, F)
    fails = v.failures()
    assert any("condition 2" in f for f in fails) and any("condition 4" in f for f in fails)


def test_paper_as_printed_config_refused():
    params = load_params_file(config_path("paper_as_printed.yaml"), "fo_smc")
    with pytest.raises(
        DesignError,
        match=r"condition 2 \(T A - N T - L C = 0\) fails: relative residual .*condition 4",
    ):
        build_design(params)


def test_ideal_full_state_smc_on_truth(paper):
    # review section 5: true first six states fed back, 5-mode plant, max Re eig = -5.07
    _, d2, t5, S, F = paper
    K = np.zeros((1, 12))
    K[0, [0, 1, 2, 6, 7, 8]] = F[0]
    ev = np.linalg.eigvals(t5.A + t5.B @ K)
    assert np.max(ev.real) == pytest.approx(-5.07, abs=0.01)


def test_state_space_discretize_matches_scipy(paper):
    _, d2, _, _, _ = paper
    Ad, Bd = d2.discretize(1e-3)
    Ad2, Bd2, *_ = signal.cont2discrete((d2.A, d2.B, d2.C, np.zeros((2, 1))), 1e-3, method="zoh")
    np.testing.assert_allclose(Ad, Ad2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, Bd2, rtol=1e-12, atol=1e-16)


def test_observer_from_free_meets_conditions_and_error_decays_as_N(paper):
    _, d2, _, _, F = paper
    Ad, Bd = d2.discretize(1e-3)
    rng = np.random.default_rng(3)
    N = np.diag([0.95, 0.96, 0.97, 0.98])
    L = rng.standard_normal((4, 2))
    o = observer_from_free(Ad, Bd, d2.C, F, N, L, 1e-3)
    v = verify_observer(o, Ad, Bd, d2.C, F)
    assert v.failures() == []
    assert max(v.sylvester, v.input, v.output) < 1e-9
    # e_k = T x_k - eta_k obeys e_{k+1} = N e_k for any input.
    x = rng.standard_normal(6)
    eta = np.zeros(4)
    e = o.T @ x - eta
    for k in range(50):
        u = np.sin(0.1 * k)
        y = d2.C @ x
        x, eta = Ad @ x + Bd[:, 0] * u, N @ eta + L @ y + o.H[:, 0] * u
        e = N @ e
    np.testing.assert_allclose(o.T @ x - eta, e, atol=1e-10)
    # and g_hat - F x = -D e
    np.testing.assert_allclose(o.G @ (d2.C @ x) + o.D @ eta - F @ x, -o.D @ e, atol=1e-8)


def test_surface_from_poles_places_sliding_dynamics(paper):
    _, d2, _, _, _ = paper
    poles = np.array([-8.0, -15 + 20j, -15 - 20j, -30 + 50j, -30 - 50j])
    S = surface_from_poles(d2.A, d2.B, poles, 40.0, 0.001)
    assert S.GB(d2.B) == pytest.approx(1.0)
    F = functional_matrix(d2.A, d2.B, S)
    ev = np.linalg.eigvals(d2.A + d2.B @ F[:1])
    expected = np.concatenate([poles, [-40.0]])
    np.testing.assert_allclose(
        np.sort_complex(ev), np.sort_complex(expected), rtol=1e-6, atol=1e-6
    )


def test_gamma_b_zero_refused(paper):
    _, d2, _, _, _ = paper
    g = np.zeros(6)
    g[0] = 1.0  # position only: Gamma B = 0
    with pytest.raises(DesignError, match="Gamma B != 0"):
        SlidingSurface.make(g, K1, K2, d2.B)


def test_wrong_shapes_and_nan(paper):
    _, d2, _, _, F = paper
    with pytest.raises(
        DesignError, match="surface.gamma has the wrong shape; expected 1x6 instead of 5"
    ):
        SlidingSurface.make(GAMMA[:5], K1, K2, d2.B)
    with pytest.raises(DesignError, match="surface.gamma must hold only finite"):
        SlidingSurface.make([np.nan] * 6, K1, K2, d2.B)
    with pytest.raises(DesignError, match="surface.k1 must be positive"):
        SlidingSurface.make(GAMMA, -1.0, K2, d2.B)
    Ad, Bd = d2.discretize(1e-3)
    with pytest.raises(
        DesignError, match="observer.L has the wrong shape; expected 4x2 instead of 3x2"
    ):
        observer_from_free(Ad, Bd, d2.C, F, np.eye(4) * 0.9, np.ones((3, 2)), 1e-3)


def _shipped():
    return load_params_file(config_path("fo_smc_paper.yaml"), "fo_smc")


def test_non_schur_N_refused():
    p = _shipped()
    p["observer.time_domain"] = "discrete"
    N = np.diag(np.exp(np.diag(np.array(p["observer.N"]).reshape(4, 4)) * 1e-3))
    N[0, 0] = 1.02
    p["observer.N"] = N.ravel().tolist()
    with pytest.raises(
        DesignError, match=r"condition 1 \(N Schur\) fails: spectral radius of observer.N is 1.02"
    ):
        build_design(p)


def test_non_hurwitz_continuous_N_refused():
    p = _shipped()
    p["observer.time_domain"] = "continuous"
    p["observer.N"] = np.diag([-10.0, -20.0, 3.0, -40.0]).ravel().tolist()
    with pytest.raises(DesignError, match=r"condition 1 \(N Hurwitz\) fails"):
        build_design(p)


def test_unknown_and_mistyped_parameters_refused():
    p = _shipped()
    p["surface.kk1"] = 3.0
    with pytest.raises(ConfigError, match="unknown parameter 'surface.kk1'"):
        build_design(p)
    p = _shipped()
    p["surface.k1"] = "fast"
    with pytest.raises(ConfigError, match="parameter surface.k1 must be of type double"):
        build_design(p)


def test_order2_with_paper_F_refused_clearly():
    p = _shipped()
    p["observer.time_domain"] = "discrete"
    p["observer.order"] = 2
    p["observer.N"] = [0.99, 0.0, 0.0, 0.98]
    p["observer.L"] = [1.0, 0.0, 0.0, 1.0]
    with pytest.raises(DesignError, match=r"condition 4 \(F = G C \+ D T\) cannot hold"):
        build_design(p)


def test_spillover_refused_for_truth():
    # An exact observer that is fine on the design model but unstable with the 5-mode truth.
    p = _shipped()
    p["observer.time_domain"] = "discrete"
    p["observer.N"] = np.diag(np.exp(-np.array([20.0, 30.0, 40.0, 50.0]) * 1e-3)).ravel().tolist()
    p["observer.L"] = [1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, -1.0]
    with pytest.raises(DesignError, match="truth model is unstable"):
        build_design(p)
    d = build_design(p, check_truth=False)
    assert d.rho_design < 1.0 < d.rho_truth


@pytest.fixture(scope="module")
def design():
    return build_design(_shipped())


class TestPaperOnlyDesign:
    """config/fo_smc_paper.yaml: the paper's method (observer of F x), tuned against spillover."""

    def test_conditions(self, design):
        v = design.verification
        assert v.failures() == []
        assert v.sylvester < 1e-9 and v.input < 1e-9 and v.output < 1e-9
        assert v.n_stability < 1.0 and v.rank_F_minus_GC <= design.observer.order

    def test_uses_paper_surface(self, design):
        np.testing.assert_array_equal(design.surface.Gamma[0], GAMMA)
        assert (design.surface.k1, design.surface.k2) == (K1, K2)

    def test_stable_on_design_and_truth(self, design):
        assert design.rho_design < 1.0
        # review section 5: its design reached 0.9917 (-8.4 1/s) on the nominal truth; ours ties it
        # there and, unlike the nominal optimum, stays stable across +-10 % frequency errors.
        assert design.rho_truth <= 0.9917

    def test_composite_matrix_stable(self, design):
        # Paper eq. 24: A_C Hurwitz on the design model.
        assert np.max(design.composite_eigs.real) < 0.0

    def test_robust_to_frequency_errors(self, design):
        md = modal_from_table(**paper_data.TABLE1, J=J, length=1.0, zeta=0.05)
        for s in (0.9, 0.95, 1.05, 1.1):
            t = state_space(md.with_frequency_scale(s), 5)
            Ad, Bd = t.discretize(1e-3)
            assert spectral_radius(closed_loop_matrix(design.observer, Ad, Bd, t.C)) < 0.997, s

    def test_conditioning(self, design):
        assert design.verification.cond_CT < 6.5e3  # review section 5: cond([C; T]) = 6.5e3


def test_continuous_N_gives_the_same_design_at_other_rates():
    # The shipped N is continuous-time: at 500 Hz it is re-discretised and still stable on the
    # truth.
    p = _shipped()
    p["rate_hz"] = 500.0
    d = build_design(p)
    assert d.rho_truth < 1.0
    # Reading the 1 kHz discrete N as if it were for 500 Hz is refused: spillover.
    p["observer.time_domain"] = "discrete"
    p["observer.N"] = (
        np.diag(np.exp(np.diag(np.array(_shipped()["observer.N"]).reshape(4, 4)) * 1e-3))
        .ravel()
        .tolist()
    )
    with pytest.raises(DesignError, match="truth model is unstable"):
        build_design(p)


@pytest.mark.slow  # about a minute of tuning
def test_tune_from_shipped_start_stays_valid_and_robust():
    from flexlink_control.tools.tuning import SearchOptions, TuneObjective, tune_observer

    p = _shipped()
    d = build_design(p)
    md = modal_from_table(**paper_data.TABLE1, J=J, length=1.0, zeta=0.05)
    z0 = np.concatenate(
        [np.log(-np.diag(np.array(p["observer.N"]).reshape(4, 4))), np.array(p["observer.L"])]
    )
    res = tune_observer(md, 2, 5, d.F, 1e-3, TuneObjective(), SearchOptions(restarts=1, start=z0))
    v = verify_observer(res.observer, d.Ad, d.Bd, d.design_model.C, d.F)
    assert v.failures() == []
    assert all(r < 1.0 for r in res.rho.values()), res.rho  # stable at every frequency scale


def test_rest_state_map_least_deflection(paper):
    from flexlink_control.core.design import rest_state_map

    _, d2, _, _, _ = paper
    M = rest_state_map(d2.C)
    # an undeformed link at rest is recovered exactly
    np.testing.assert_allclose(M @ np.array([0.7, 0.7]), [0.7, 0, 0, 0, 0, 0], atol=1e-15)
    # any y is explained, with zero velocities and the least modal deflection
    y = np.array([0.4, 0.43])
    x = M @ y
    np.testing.assert_allclose(d2.C @ x, y, atol=1e-14)
    assert np.all(x[3:] == 0.0)
    a = d2.C[0, 1:3] - d2.C[1, 1:3]
    p_other = x[1:3] + 0.01 * np.array([a[1], -a[0]])  # another p on the same constraint line
    assert np.linalg.norm(x[1:3]) < np.linalg.norm(p_other)


def test_delayed_closed_loop_matrix_closed_form():
    # x+ = x + u with u = -1.5 x: stable at once (|1 - 1.5| = 0.5); one period late the loop is
    # z^2 - z + 1.5 = 0, |z| = sqrt(1.5) > 1.
    from flexlink_control.core.design import delayed_closed_loop_matrix

    o = FunctionalObserver(
        N=np.zeros((1, 1)),
        L=np.zeros((1, 2)),
        H=np.zeros((1, 1)),
        G=np.array([[-1.5, 0.0], [0.0, 0.0]]),
        D=np.zeros((2, 1)),
        T=np.zeros((1, 1)),
        dt=1e-3,
    )
    A, B, C = np.eye(1), np.ones((1, 1)), np.array([[1.0], [0.0]])
    assert spectral_radius(closed_loop_matrix(o, A, B, C)) == pytest.approx(0.5)
    assert spectral_radius(delayed_closed_loop_matrix(o, A, B, C)) == pytest.approx(1.5**0.5)
    # d periods late the loop is z^(d+1) - z^d + g = 0 (g the gain): its roots, the radii
    from flexlink_control.core.design import delay_radii

    for g in (0.2, 0.5, 0.7, 1.5):
        o.G[0, 0] = -g
        want = [max(abs(np.roots([1.0, -1.0] + [0.0] * (d - 1) + [g]))) for d in (1, 2, 3)]
        assert delay_radii(o, A, B, C, 3) == pytest.approx(want, rel=1e-9)
    o.G[0, 0] = -0.7  # stable one period late (sqrt 0.7), not two (1.037)
    assert delay_radii(o, A, B, C, 2)[0] < 1.0 < delay_radii(o, A, B, C, 2)[1]


def test_shipped_design_stable_with_a_one_sample_delay(design):
    assert design.rho_delay < 1.0
    assert design.report()["spectral_radius_one_sample_delay"] == design.rho_delay
    # and two and three periods late: the loop's hold then allows answers two periods beyond
    # the one in time (a driver's jitter of a period or more, docs/safety.md)
    assert design.report()["spectral_radius_command_late_periods"] == list(design.rho_delays)
    assert len(design.rho_delays) == 3 and max(design.rho_delays) < 1.0
    assert design.late_periods == 3


def test_a_design_unstable_two_periods_late_keeps_the_hold_at_one_period():
    """config/paper_root_strain: stable with the command one period late, not two (its radius
    two periods late, computed here, beyond 1): the hold allows one period, as before."""
    from flexlink_control.core.guards.holding import allowed_periods

    d = build_design(load_params_file(config_path("paper_root_strain/fo_smc.yaml"), "fo_smc"))
    assert d.rho_delays[0] < 1.0 <= d.rho_delays[1]
    assert d.late_periods == 1 and allowed_periods(d.late_periods) == 1


def test_tune_reports_progress_inside_a_restart():
    """tune_observer's heartbeat: called inside a restart (one restart here, cut by the time
    budget), its seconds increasing and its lowest cost never rising, the last one no lower than
    the result's cost (which is the lowest evaluated)."""
    from flexlink_control.tools.tuning import SearchOptions, tune_observer

    p = _shipped()
    d = build_design(p)
    md = modal_from_table(**paper_data.TABLE1, J=J, length=1.0, zeta=0.05)
    beats = []
    res = tune_observer(
        md,
        2,
        5,
        d.F,
        1e-3,
        search=SearchOptions(restarts=1, time_budget=2.0, heartbeat_every=0.3),
        heartbeat=lambda i, s, f, n: beats.append((i, s, f, n)),
    )
    assert len(beats) >= 3, beats
    assert all(b[0] == 0 for b in beats)
    secs, costs, evals = ([b[k] for b in beats] for k in (1, 2, 3))
    # (the last heartbeat may fall on the last evaluation, when the budget ends right after it)
    assert secs == sorted(secs) and evals == sorted(evals) and evals[-1] <= res.evaluations
    assert all(a >= b for a, b in zip(costs, costs[1:], strict=False))
    assert costs[-1] >= res.cost - 1e-12
