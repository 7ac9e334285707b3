"""The theory's formulas against the paper's closed forms and limits (the bullets after 'def: norm-conv')."""

import math

import numpy as np
import pytest

from redgraf_env import theory
from redgraf_env.geometry import min_enclosing_ball
from redgraf_env.scenario import make_scenario


@pytest.mark.parametrize("gamma", [0.0, 0.3, 0.8])
def test_radius_norm_for_gamma_below_one(gamma):
    assert theory.radius_norm(gamma, 1e-12) == pytest.approx(0.0, abs=1e-5)  # R*|alpha~=0 = 0
    assert theory.radius_norm(gamma, 1.0) == pytest.approx(1.0)  # R*|alpha~=1 = r_c sqrt(kappa)
    peak = theory.radius_norm(gamma, 1 - gamma)
    assert peak == pytest.approx(1 / math.sqrt(1 - gamma))  # R* <= r_c sqrt(kappa) / sqrt(1 - gamma)
    grid = np.linspace(1e-6, 1, 2001)
    assert max(theory.radius_norm(gamma, a) for a in grid) <= peak * (1 + 1e-9)
    a = 1e-8  # small-step asymptote: R_norm ~ alpha~^(1/2) / (1 - sqrt(gamma))
    assert theory.radius_norm(gamma, a) == pytest.approx(math.sqrt(a) / (1 - math.sqrt(gamma)), rel=1e-3)


def test_radius_norm_gamma_one_and_above():
    a = 1e-8
    assert theory.radius_norm(1.0, a) == pytest.approx(2 / math.sqrt(a), rel=1e-3)
    gamma, hat = 2.0, 1e-7
    expected = (2 / gamma) * math.sqrt(1 - 1 / gamma) / hat
    assert theory.radius_norm(gamma, 1 - 1 / gamma + hat) == pytest.approx(expected, rel=1e-3)
    # optimal radius for gamma >= 1 at alpha = 1/L~: R* = r_c / (1 - sqrt(gamma) sqrt(1 - 1/kappa))
    kappa = 1.5
    assert math.sqrt(kappa) * theory.radius_norm(gamma, 1 / kappa) == pytest.approx(
        1 / (1 - math.sqrt(gamma) * math.sqrt(1 - 1 / kappa))
    )


def test_rate_and_diameter_norm():
    assert theory.rate(2.0, 0.75) == pytest.approx(math.sqrt(2) * 0.5)
    k, g, a = 2.0, 1.5, 0.45
    assert theory.diameter_norm(k, g, a) == pytest.approx(
        k * a * (1 + math.sqrt(k * g * a) / (1 - math.sqrt(g * (1 - a))))
    )


def test_reduction_types():
    assert theory.reduction_type(0.5, 0.1, 1.0, 2.0)[0] == "I"
    assert theory.reduction_type(1.0, 0.1, 1.0, 2.0)[0] == "II"
    assert theory.reduction_type(1.0, 0.6, 1.0, 2.0)[0] is None  # alpha > 1/L~
    assert theory.reduction_type(2.5, 0.5, 1.0, 2.0)[0] is None  # gamma >= 1/(1 - mu/L) = 2
    assert theory.reduction_type(1.5, 0.2, 1.0, 2.0)[0] is None  # alpha <= (1 - 1/gamma)/mu = 1/3
    assert theory.reduction_type(1.5, 0.4, 1.0, 2.0)[0] == "II"


def test_analyse_paper_and_isotropic(paper44):
    cw = theory.analyse(paper44, "cwtm")
    assert cw.gamma == 2 and cw.R_star is None and "Type-II" in cw.reason
    sd = theory.analyse(paper44, "sdmmfd")
    assert sd.gamma == 1 and sd.reduction == "II" and sd.robustness_needed == 11
    assert sd.r_c == pytest.approx(sd.r_c_bound) and sd.r_c_bound == pytest.approx((math.sqrt(2) + 1) * sd.r_star)
    assert theory.analyse(paper44, "sdfd").robustness_needed == 5
    assert theory.analyse(paper44, "dgd").R_star is None
    iso = make_scenario("isotropic", seed=44)
    for alg in ["cwtm", "sdfd", "sdmmfd"]:
        t = theory.analyse(iso, alg)
        assert t.reduction == "II" and t.R_star > 0 and t.two_R_star == pytest.approx(2 * t.R_star)
        expected = t.r_c * math.sqrt(t.alpha * t.L) / (1 - t.beta * math.sqrt(t.gamma))
        assert t.R_star == pytest.approx(expected)
        assert t.R_star == pytest.approx(t.r_c * math.sqrt(t.kappa) * t.R_norm)


def test_y_inf_estimate_sets_contraction_centre(paper44):
    y = paper44.x_star
    t = theory.analyse(paper44, "sdfd", y_inf=y)
    assert t.x_c == pytest.approx(list(y))
    assert t.r_c == pytest.approx(np.linalg.norm(paper44.local_minimisers[paper44.regular] - y, axis=1).max())
    assert t.r_c <= t.r_c_bound


def test_min_enclosing_ball_exact_cases():
    c, r = min_enclosing_ball(np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.3]]))
    assert np.allclose(c, [1, 0], atol=1e-7) and r == pytest.approx(1.0, abs=1e-7)
    tri = np.array([[math.cos(t), math.sin(t)] for t in (0, 2 * math.pi / 3, 4 * math.pi / 3)]) * 3 + 5
    c, r = min_enclosing_ball(tri)
    assert np.allclose(c, [5, 5], atol=1e-7) and r == pytest.approx(3.0, abs=1e-7)
    pts = np.random.default_rng(0).normal(size=(40, 3))
    c, r = min_enclosing_ball(pts)
    for shift in np.random.default_rng(1).normal(size=(200, 3)) * 1e-3:
        assert np.linalg.norm(pts - (c + shift), axis=1).max() >= r - 1e-9


def hand_instance():
    """K4, node 0 Byzantine (F = 1); regular Q_i diagonal with x_i* = (0, 0), (2, 0), (1, 1): mu~ = 1, L~ = 4,
    c* = (1, 0), r* = 1, x* = (sum Q)^-1 sum Q_i x_i* = (5/4, 1/2)."""
    from redgraf_env.instance import from_arrays

    Q = np.array([np.eye(2), np.diag([1.0, 2.0]), np.diag([2.0, 2.0]), np.diag([1.0, 4.0])])
    xs = np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    b = -np.einsum("nij,nj->ni", Q, xs)
    return from_arrays(np.ones((4, 4)), [0], Q, b, alpha=0.2, F=1)


def test_theory_on_a_hand_instance():
    """Every figure computed by hand: beta = sqrt(1 - 0.2) = 2/sqrt(5), so for gamma = 1
    R* / r_c = sqrt(alpha L~) / (1 - beta) = (2/sqrt(5)) / (1 - 2/sqrt(5)) = 4 + 2 sqrt(5)."""
    sc = hand_instance()
    assert sc.x_star == pytest.approx([1.25, 0.5]) and sc.c_star == pytest.approx([1.0, 0.0], abs=1e-7)
    assert sc.r_star == pytest.approx(1.0, abs=1e-7)
    factor = 4 + 2 * math.sqrt(5)
    rvo = theory.analyse(sc, "rvo")
    assert (rvo.mu, rvo.L, rvo.kappa, rvo.gamma) == (1.0, 4.0, 4.0, 1.0)
    assert rvo.beta == pytest.approx(2 / math.sqrt(5)) and rvo.reduction == "II"
    assert rvo.R_star == pytest.approx(factor, rel=1e-7) and rvo.two_R_star == pytest.approx(2 * factor, rel=1e-7)
    assert theory.radius_factor(sc, "rvo") == pytest.approx(factor)
    assert rvo.robustness_needed == 4  # (d + 1) F + 1
    cwtm = theory.analyse(sc, "cwtm")  # gamma = d = 2 >= 1 / (1 - 1/4) = 4/3: no reduction property
    assert cwtm.gamma == 2.0 and cwtm.R_star is None and math.isnan(theory.radius_factor(sc, "cwtm"))
    sdfd = theory.analyse(sc, "sdfd", y_inf=sc.x_star)  # r_c = ||(0, 0) - (5/4, 1/2)|| = sqrt(29)/4
    assert sdfd.r_c == pytest.approx(math.sqrt(29) / 4) and sdfd.R_star == pytest.approx(math.sqrt(29) / 4 * factor)
    assert sdfd.R_star_bound == pytest.approx((math.sqrt(2) + 1) * factor, rel=1e-7)  # Lemma: (sqrt(d) + 1) r*
    assert theory.analyse(sc, "rvo", alpha=0.3).R_star is None  # alpha > 1/L~ = 0.25


def three_node_instance(alpha: float = 0.4):
    """Node 0 Byzantine; regular f_1 = 1/2 ||x||^2 (x_1* = 0), f_2 = ||x - (2, 0)||^2 (Q_2 = 2I): mu~ = 1, L~ = 2,
    c* = (1, 0), r* = 1."""
    from redgraf_env.instance import from_arrays

    Q = np.array([np.eye(2), np.eye(2), 2 * np.eye(2)])
    xs = np.array([[5.0, 5.0], [0.0, 0.0], [2.0, 0.0]])
    return from_arrays(np.ones((3, 3)), [0], Q, -np.einsum("nij,nj->ni", Q, xs), alpha=alpha, F=1)


def test_cap_and_anytime_bounds_by_hand():
    """alpha = 0.4: q_C = (1 - alpha mu~) sqrt(gamma); C = alpha L~ r_c / (1 - q_C).
    RVO (gamma = 1): q_C = 0.6, C = 0.8 / 0.4 = 2. CWTM (gamma = 2): q_C = 0.6 sqrt(2), C = 0.8 / (1 - 0.6 sqrt(2)),
    while its R* needs kappa < 2 (here kappa = 2). SDFD with y[inf] = (0, 0): r_c = 2, C = 4."""
    sc = three_node_instance()
    rvo, cwtm = theory.analyse(sc, "rvo"), theory.analyse(sc, "cwtm")
    assert sc.c_star == pytest.approx([1.0, 0.0], abs=1e-7) and rvo.r_c == pytest.approx(1.0, abs=1e-7)
    assert rvo.cap_rate == pytest.approx(0.6) and rvo.cap == pytest.approx(2.0, rel=1e-7) and rvo.anytime
    assert rvo.R_star == pytest.approx(math.sqrt(0.8) / (1 - math.sqrt(0.6)), rel=1e-7) and rvo.cap < rvo.R_star
    assert cwtm.cap_rate == pytest.approx(0.6 * math.sqrt(2)) and cwtm.R_star is None
    assert cwtm.cap == pytest.approx(0.8 / (1 - 0.6 * math.sqrt(2)), rel=1e-7)
    sdfd = theory.analyse(sc, "sdfd", y_inf=np.zeros(2))
    assert sdfd.cap == pytest.approx(4.0) and not sdfd.anytime  # c[k] != 0: a limsup only
    assert theory.cap_factor(sc, "rvo") == pytest.approx(2.0)
    assert theory.analyse(sc, "rvo", alpha=0.6).cap is None  # alpha > 1/L~ = 0.5
    assert theory.analyse(three_node_instance(0.2), "cwtm").cap is None  # q_C = 0.8 sqrt(2) >= 1
    # the any-time bound q^k M0 + drive (1 - q^k) / (1 - q): M0 = 3, q = 0.6, drive = 0.8 -> 3, 2.6, 2.36
    bound = theory.anytime_bound(np.array([3.0]), 2, np.array([0.6]), np.array([0.8]))
    assert bound[:, 0] == pytest.approx([3.0, 2.6, 2.36])
    assert theory.anytime_bound(np.array([3.0]), 2, np.array([1.0]), np.array([0.5]))[:, 0] == pytest.approx(
        [3.0, 3.5, 4.0]
    )  # q = 1: M0 + k drive
