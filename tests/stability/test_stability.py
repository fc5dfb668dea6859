"""flexquant.stability: the conditions of Theorem 1 against hand computations,
the closed-form feasibility against the numerical sigma search, and the
certified bounds against simulation."""

from __future__ import annotations

import math

import flexquant as fq
import numpy as np
import pytest
from flexquant import stability as st
from flexquant.cli import main as cli_main
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st_h

# One set of round numbers, worked by hand below.
SIGMAS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.1, 0.7)


def hand_scenario(**ctl) -> fq.Scenario:
    gains = dict(
        k=110.0,
        k_theta=3.0,
        beta=0.2,
        k1=0.0,
        o2=0.1,
        w=0.2,
        mu=(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0),
    )
    gains.update(ctl)
    return fq.Scenario(
        plant=fq.PlantParams(L=1.0, EI=2.0, T=10.0, I=0.5, c=1.0, rho=0.5),
        controller=fq.ProposedController(**gains),
        quantizer=fq.HysteresisQuantizer(u_min=0.1, eps=0.5),  # delta = 1/3
        dead_zone=fq.DeadZone(g=2.0, l1=0.3, l2=-0.5),
        disturbance=fq.SineDisturbance(offset=1.0, amplitudes=(), scale=0.5),  # F = z/2
        theta_d=0.5,
    )


def test_formula_notation():
    from flexquant.stability.formula import Formula

    f = Formula("beta c L^2/s4 - s6 |T+k1| L")
    v = {"beta": 2.0, "c": 3.0, "L": 0.5, "s4": 4.0, "s6": 1.5, "T": 1.0, "k1": -3.0}
    assert f(v) == 2.0 * 3.0 * 0.5**2 / 4.0 - 1.5 * abs(1.0 - 3.0) * 0.5
    assert str(f) == "beta c L^2/s4 - s6 |T+k1| L"
    assert str(f.lead) == "beta c L^2/s4"
    assert Formula("mu2/(2 e1)")({"mu2": 1.0, "e1": 4.0}) == 0.125
    assert Formula("beta max(rho(1+L), 2)")({"beta": 2.0, "rho": 0.5, "L": 1.0}) == 4.0
    for bad in ("(a", "a)", "|a", "a $ b"):
        with pytest.raises(ValueError, match="formula"):
            Formula(bad)


def test_report_prints_the_formula_it_evaluates():
    for name in st.VARIANTS:
        pr = st._problem(hand_scenario(), name)
        rep = st.check(hand_scenario(), sigmas=SIGMAS, variant=name)
        shown = {c.name: c.expression for c in rep.conditions}
        for req in pr.variant.requirements:
            assert shown[req.name] == str(req.formula)
        values = pr.with_sigmas(np.array(SIGMAS))
        for req, c in zip(pr.variant.zetas, rep.conditions, strict=False):
            assert c.value == req.formula(values)


def test_constants_by_hand():
    c = st.proof_constants(hand_scenario())
    # q1 >= 1 - delta = 2/3, q_min = g q1_min = 4/3, e1 = 3/4; q2_bar = u_min,
    # e2 = g u_min = 0.2; r_bar = g max(l1, -l2) = 1.0; F_bar = 0.5 * L * 1.
    assert c.q_min == pytest.approx(4.0 / 3.0)
    assert c.e1 == pytest.approx(0.75)
    assert c.e2 == pytest.approx(0.2)
    assert c.r_bar == pytest.approx(1.0)
    assert c.F_bar == pytest.approx(0.5)


def test_conditions_by_hand_corrected():
    rep = st.check(hand_scenario(), sigmas=SIGMAS)
    v = {c.name: c.value for c in rep.conditions}
    # zeta_1 = c - s1 - beta rho - beta c s4 - beta c L s5 = 1 - .1 - .1 - .08 - .1
    assert v["zeta_1"] == pytest.approx(0.62)
    # zeta_2 = beta EI - s2 beta L^4 = 0.4 - 0.04
    assert v["zeta_2"] == pytest.approx(0.36)
    # zeta_3 = beta T - beta c L^2/s4 - s6 |T + k1| L = 2 - 0.5 - 1.0
    assert v["zeta_3"] == pytest.approx(0.5)
    # zeta_4 = k - |T + k1|/s6 - s7 = 110 - 100 - 0.7
    assert v["zeta_4"] == pytest.approx(9.3)
    # zeta_5 = beta k_theta - beta c L^2/s5 - s3 beta L^3/3 = 0.6 - 0.4 - 0.02
    assert v["zeta_5"] == pytest.approx(0.18)
    # zeta_6..9 = mu2/(2 e1), mu4/2, mu6/2, mu8/2
    assert [v[f"zeta_{i}"] for i in (6, 7, 8, 9)] == pytest.approx([4.0 / 3.0, 2.0, 3.0, 4.0])
    # chi_1 = beta max(1 + L, rho L^2/T, rho L^2/k_theta) = 0.2 * 2
    assert rep.chi1 == pytest.approx(0.4)
    assert (rep.gamma1, rep.gamma2) == pytest.approx((0.6, 1.4))
    # gamma_3 = min(2.48, 0.36, 0.1, 37.2, 0.12, mu1 mu2 = 2, 12, 30, 56) = 0.1
    assert rep.gamma3 == pytest.approx(0.1)
    assert rep.gamma == pytest.approx(0.1 / 1.4)
    # epsilon: w/e1 + mu2 e1/2 + mu4 I^2/2 + 0.2785 r_bar o2 + mu6 r_bar^2/2
    #          + mu8 T^2/2 + e2^2/s7 + (1/s1 + beta/s2 + beta/s3) L F_bar^2
    eps = (
        0.2 / 0.75
        + 0.75
        + 0.5
        + 0.02785
        + 3.0
        + 400.0
        + 0.04 / 0.7
        + (10.0 + 1.0 + 0.2 / 0.3) * 0.25
    )
    assert rep.epsilon == pytest.approx(eps)
    assert rep.epsilon == pytest.approx(407.5183262, rel=1e-9)
    assert rep.alpha_bound == pytest.approx(math.sqrt(2 * eps / (10 * 0.6 * (0.1 / 1.4))))
    assert rep.theta_n_bound == pytest.approx(math.sqrt(2 * eps / (3 * 0.6 * (0.1 / 1.4))))
    # Omega(0): 1/2 EI L + 1/2 T L^3/3 (alpha = z^2/2) + 1/2 I (beta theta_n)^2
    # + 1/2 k_theta theta_n^2 + eta(0) with e1~ = 0.25, I~ = -0.5, r~ = -1, T~ = -10.
    om0 = (
        1.0
        + 5.0 / 3.0
        + 0.5 * 0.5 * 0.01
        + 0.5 * 3 * 0.25
        + 0.0625 / 1.5
        + 0.25 / 6
        + 1.0 / 10
        + 100.0 / 14
    )
    assert rep.omega0 == pytest.approx(om0)
    assert rep.certified and rep.failed == []


def test_conditions_by_hand_paper_variant():
    rep = st.check(hand_scenario(), sigmas=SIGMAS, variant="paper")
    v = {c.name: c.value for c in rep.conditions}
    # printed (49): beta k_theta - beta c L/s5 + s3 beta L^2 = 0.6 - 0.4 + 0.06
    assert v["zeta_5"] == pytest.approx(0.26)
    # printed chi_1 = beta max(rho(1 + L), beta L^2/T, rho L/k_theta) = 0.2 * 1
    assert rep.chi1 == pytest.approx(0.2)
    # printed gamma_3 uses 2 zeta_6..9, gamma = gamma_3/gamma_1
    assert rep.gamma3 == pytest.approx(0.1)
    assert rep.gamma == pytest.approx(0.1 / 0.8)


@pytest.mark.parametrize(
    ("change", "fails"),
    [
        ({"k": 100.0}, "zeta_4"),
        ({"k_theta": 0.5}, "zeta_5"),
        ({"mu": (1.0, 0.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)}, "zeta_6"),
    ],
)
def test_one_violated_condition_is_the_only_failure(change, fails):
    rep = st.check(hand_scenario(**change), sigmas=SIGMAS)
    assert rep.failed == [fails]
    assert not rep.certified
    assert math.isinf(rep.alpha_bound)


def test_chi1_failure_alone():
    # beta (1 + L) = 1: chi_1 fails; these sigmas keep every zeta positive.
    sc = hand_scenario(beta=0.5, k=200.0, k_theta=10.0)
    rep = st.check(sc, sigmas=(0.1, 0.2, 0.3, 0.5, 0.3, 0.1, 0.7))
    assert rep.failed == ["chi_1"]


def paper_variants():
    base = fq.scenarios.paper("proposed")
    return [
        base,
        base.set("controller.k", 20.0),
        base.set("controller.beta", 0.1).set("controller.k_theta", 20.0),
        base.replace(quantizer=fq.LogarithmicQuantizer()),
        base.replace(quantizer=fq.UniformQuantizer(step=0.05), dead_zone=None),
        fq.scenarios.quanser("proposed"),
    ]


@pytest.mark.parametrize("objective", ["bound", "rate"])
@pytest.mark.parametrize("i", range(6))
def test_searched_sigmas_satisfy_every_condition(i, objective):
    sc = paper_variants()[i]
    assert st.certifiable(sc).certifiable
    rep = st.check(sc, objective=objective)
    assert rep.certified, rep.table()
    assert all(c.passed for c in rep.conditions)
    assert np.isfinite(rep.alpha_bound) and np.isfinite(rep.theta_n_bound)
    # Re-evaluating with the reported sigmas gives the same report.
    again = st.check(sc, sigmas=rep.sigmas)
    assert again.gamma == pytest.approx(rep.gamma)
    assert again.epsilon == pytest.approx(rep.epsilon)


def test_search_is_not_beaten_by_random_sigmas():
    """A local optimality check of the searched epsilon/gamma: 20000 random
    perturbations of the sigmas (relative sizes log-uniform from 1e-9 to 1e-2,
    random signs; the feasible set is thin because the binding rates are
    equalised at the optimum). None that passes every condition may do better
    by more than 1e-6."""
    sc = fq.scenarios.paper("proposed")
    rep = st.check(sc)
    pr = st._problem(sc, "corrected")
    rng = np.random.default_rng(3)
    size = (7, 20000)
    rel = 10.0 ** rng.uniform(-9, -2, size=size) * rng.choice([-1.0, 1.0], size=size)
    s = np.array(rep.sigmas)[:, None] * (1.0 + rel)
    ok = np.all(pr.zetas(s) > 0, axis=0)
    ratio = pr.epsilon(s) / pr.gamma(s)
    assert ok.sum() > 100
    assert np.min(ratio[ok]) >= (1 - 1e-6) * rep.epsilon / rep.gamma


def _beta_threshold(sc: fq.Scenario) -> float:
    """beta where the closed-form margin Phi_c crosses 0 (bisection)."""
    lo, hi = 1e-4, 0.2
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if st.certifiable(sc.set("controller.beta", mid)).certifiable:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_closed_form_feasibility_agrees_with_search_at_the_edge():
    sc = fq.scenarios.paper("proposed")
    b = _beta_threshold(sc)
    assert 0.18 < b < 0.2  # the paper's beta = 0.18 sits just inside
    inside = sc.set("controller.beta", b * (1 - 1e-3))
    outside = sc.set("controller.beta", b * (1 + 1e-3))
    assert st.check(inside).certified
    out = st.certifiable(outside)
    assert not out.certifiable and out.limiting == "zeta_1"
    rep = st.check(outside)
    assert not rep.certified
    assert "zeta_1" in rep.failed or "zeta_3" in rep.failed or "zeta_4" in rep.failed


@pytest.mark.parametrize(
    ("path", "value", "limit"),
    [
        ("controller.k", 1.0, "zeta_3"),
        ("plant.c", 0.0, "zeta_1"),
        ("controller.beta", 0.9, "chi_1"),
    ],
)
def test_closed_form_names_the_limiting_condition(path, value, limit):
    sc = fq.scenarios.paper("proposed").set(path, value)
    c = st.certifiable(sc)
    assert not c.certifiable
    assert c.limiting == limit
    assert not st.check(sc).certified


def test_certified_bounds_contain_the_simulation():
    sc = fq.scenarios.paper("proposed")
    rep = st.check(sc)
    assert rep.certified
    res = fq.simulate(sc)
    cmp = rep.compare(res, window_s=2.0)
    assert cmp["alpha_max"] < cmp["alpha_bound_window"]
    assert cmp["theta_n_max"] < cmp["theta_n_bound_window"]
    assert cmp["alpha_factor"] > 1 and cmp["theta_n_factor"] > 1
    # The bound at every recorded time holds too, not only over the window.
    ab, tb = rep.bounds_at(res.t)
    assert np.all(np.max(np.abs(res.alpha), axis=1) <= ab)
    assert np.all(np.abs(res.theta_n) <= tb)


def test_bad_input_is_named():
    sc = fq.scenarios.paper("proposed")
    with pytest.raises(fq.InvalidParameterError, match="sigmas"):
        st.check(sc, sigmas=(1.0, 2.0))
    with pytest.raises(fq.InvalidParameterError, match="sigmas"):
        st.check(sc, sigmas=(1.0, -2.0, 1, 1, 1, 1, 1))
    with pytest.raises(fq.InvalidParameterError, match="variant"):
        st.check(sc, variant="printed")
    with pytest.raises(fq.InvalidParameterError, match="objective"):
        st.check(sc, objective="fast")
    with pytest.raises(fq.InvalidParameterError, match="controller"):
        st.check(fq.scenarios.paper("pid"))
    with pytest.raises(fq.InvalidParameterError, match="controller.beta"):
        st.check(sc.set("controller.beta", -0.1))
    # The core's rules for the controller and the plant apply here too.
    with pytest.raises(fq.InvalidParameterError, match="controller.w"):
        st.check(sc.set("controller.w", 0.0))
    with pytest.raises(fq.InvalidParameterError, match="controller.e1_hat0"):
        st.check(sc.set("controller.e1_hat0", math.nan))
    with pytest.raises(fq.InvalidParameterError, match="plant.T"):
        st.check(sc.set("plant.T", -1.0))
    with pytest.raises(fq.InvalidParameterError, match="controller.mu"):
        st.check(sc.set("controller.mu", (1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)))


def test_sampled_controller_is_flagged():
    rep = st.check(fq.scenarios.quanser("proposed"), sigmas=None)
    assert any("sampled" in n for n in rep.notes)


def test_sweep_certify_column_and_overlay_plot(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    sc = fq.scenarios.paper("proposed").replace(t_end=0.2, dt=1e-4)
    df = fq.sweep(
        sc,
        {"controller.beta": [0.1, 0.3], "controller.k": [1.0, 10.0]},
        certify=True,
        progress=False,
    )
    assert list(df["certified"]) == [
        st.certifiable(sc.set("controller.beta", b).set("controller.k", k)).certifiable
        for b, k in zip(df["controller.beta"], df["controller.k"], strict=True)
    ]
    assert df["certified"].any() and not df["certified"].all()
    fig, _ = fq.plotting.plot_certified_map(df, "controller.k", "controller.beta")
    fig.savefig(tmp_path / "cert.png")
    assert (tmp_path / "cert.png").stat().st_size > 0
    with pytest.raises(fq.InvalidParameterError, match="certify"):
        fq.sweep(fq.scenarios.paper("pid"), {"controller.kp": [1.0]}, certify=True, progress=False)
    with pytest.raises(fq.InvalidParameterError, match="certified"):
        fq.plotting.plot_certified_map(
            df.drop(columns="certified"), "controller.k", "controller.beta"
        )


def test_cli_check_gains(tmp_path, capsys):
    path = tmp_path / "p.toml"
    fq.scenarios.paper("proposed").save(path)
    assert cli_main(["check-gains", str(path)]) == 0
    out = capsys.readouterr().out
    assert "zeta_1" in out and "CERTIFIED" in out
    bad = tmp_path / "bad.toml"
    fq.scenarios.paper("proposed").set("controller.k", 1.0).save(bad)
    assert cli_main(["check-gains", str(bad)]) == 1
    assert "NOT CERTIFIED" in capsys.readouterr().out
    assert cli_main(["check-gains", str(path), "--sigmas", "1,2"]) == 2
    assert "sigmas" in capsys.readouterr().err
    assert cli_main(["check-gains", str(path), "--sigmas", "1,x,3"]) == 2
    assert "sigmas" in capsys.readouterr().err
    assert cli_main(["check-gains", "paper-proposed", "--sigmas", ",".join(["0.1"] * 7)]) == 1
    assert cli_main(["check-gains", "nope.toml"]) == 2
    assert "scenario" in capsys.readouterr().err


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    beta=st_h.floats(0.01, 0.5),
    k=st_h.floats(0.1, 200.0),
    k_theta=st_h.floats(0.5, 200.0),
    k1=st_h.floats(-0.5, 0.5),
    c=st_h.floats(0.005, 0.2),
)
def test_search_finds_sigmas_exactly_when_the_closed_form_says_so(beta, k, k_theta, k1, c):
    sc = fq.scenarios.paper("proposed")
    sc = sc.replace(
        plant=fq.PlantParams(c=c),
        controller=fq.ProposedController(beta=beta, k=k, k_theta=k_theta, k1=k1),
    )
    verdict = st.certifiable(sc)
    rep = st.check(sc)
    if verdict.certifiable and verdict.margin > 1e-6:
        assert rep.certified, (verdict, rep.table())
    elif not verdict.certifiable:
        assert not rep.certified
        assert math.isinf(rep.alpha_bound)
    assert all(math.isfinite(c.value) or c.name == "chi_1" for c in rep.conditions)


@pytest.mark.parametrize(
    ("path", "value", "must_fail"),
    [
        ("plant.T", 0.0, "chi_1"),
        ("controller.k_theta", 0.0, "chi_1"),
        ("controller.k_theta", -1.0, "zeta_5"),
        ("plant.c", 0.0, "zeta_1"),
    ],
)
def test_degenerate_parameters_give_a_failing_report(path, value, must_fail):
    rep = st.check(fq.scenarios.paper("proposed").set(path, value))
    assert not rep.certified
    assert must_fail in rep.failed
    assert math.isinf(rep.alpha_bound) and math.isinf(rep.theta_n_bound)
    assert "NOT CERTIFIED" in rep.table()


def test_search_blames_a_zero_leakage_alone():
    mu = (1.0, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1)
    rep = st.check(fq.scenarios.paper("proposed").set("controller.mu", mu))
    assert rep.failed == ["zeta_6"]
    assert st.certifiable(fq.scenarios.paper("proposed").set("controller.mu", mu)).limiting == "mu2"


def test_numpy_scalars_are_accepted():
    sc = fq.scenarios.paper("proposed").set("controller.k", np.int64(20))
    assert st.check(sc).certified


def test_cli_sweep_certify_key(tmp_path):
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(
        'scenario = "paper-proposed"\ncertify = true\n'
        "[overrides]\nt_end = 0.05\ndt = 1e-4\nstride = 100\n"
        '[space]\n"controller.beta" = [0.1, 0.5]\n'
    )
    out = tmp_path / "r.parquet"
    assert cli_main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    df = fq.sweeps.load_parquet(out)
    # beta = 0.1 is inside the certified range (beta < 0.1823), 0.5 outside it.
    assert list(df["certified"]) == [True, False]
    assert df["certify_limit"].iloc[1] == "zeta_1"


def test_a_frozen_estimate_law_fails_mu_rates_alone(tmp_path):
    mu = (0.0, 0.01, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1)
    sc = fq.scenarios.paper("proposed").set("controller.mu", mu)
    rep = st.check(sc)
    assert rep.failed == ["mu_rates"]
    assert rep.omega0 == math.inf  # eta(0) with weight 1/(2 mu1 e1) and e1_hat(0) != e1
    assert st.certifiable(sc).limiting == "mu1"
    path = tmp_path / "frozen.toml"
    sc.save(path)
    assert cli_main(["check-gains", str(path)]) == 1
