"""exact_moments against recorded 30-digit references, rtol 1e-12, and its node steps.

The reference rows were computed once with ``tests/test_projected.py``'s ``_mp_moments``
(mpmath.quad at 30 digits of the general projected-normal density written in the error
e, not the whitened, Moebius-mapped integral the code evaluates) and recorded here as
floats: (u1, u2, s1, s2, r, mean, var), two points of each quadrature class, drawn from
u1, u2 uniform in 0.2..2 V, s1, s2 uniform in 1e-3..0.3 of the amplitude, r in
-0.9..0.9. The comment gives the class, the whitened SNR kappa and the graded
breakpoints per side nj.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr

from gyrocalc import _projected as P
from gyrocalc._projected import exact_moments

REFERENCE = np.array([
    # gauss-hermite, kappa 21.9, nj 0
    (0.29330998274557113, 0.3380613015375715, 0.015083537417577028, 0.04055763289291626, -0.08346613717458196,
     0.003542867410516977, 0.0045152442256733965),
    # gauss-hermite, kappa 34.3, nj 0
    (1.5278546636184398, 0.8743714820638568, 0.11062910102942529, 0.11994902914547849, -0.8093168074506334,
     -0.0014297880222737174, 0.007385556132540684),
    # full circle, kappa 3.12, nj 2
    (0.9002073830687991, 0.8393440542144892, 0.35341533063833425, 0.2942831159747421, 0.5099245913140759,
     -0.01329598021866068, 0.05376729942556259),
    # full circle, kappa 3.02, nj 2
    (1.6250203966727523, 1.8525398189175757, 0.6751739846831829, 0.6842241471754702, 0.44761171566792857,
     -0.004387424877713376, 0.06515195456263168),
    # outer arcs, kappa 3.85, nj 2
    (1.845969970807855, 1.7872993344053558, 0.741656087190224, 0.7151898740320787, -0.16250046809401697,
     -0.0031075235149997152, 0.09610434254188942),
    # outer arcs, kappa 6.92, nj 2
    (0.3452476871859075, 0.35593475150689846, 0.09763241309668348, 0.12979187920630722, -0.5869053044871424,
     0.013541734941303356, 0.07741701186150186),
    # window, Phi computed, kappa 11.9, nj 2
    (1.123516589926355, 1.1201414470410156, 0.09669525346360112, 0.3104580453044071, 0.10633246390647166,
     0.017316537813448458, 0.021717671563153518),
    # window, Phi computed, kappa 10.2, nj 2
    (0.8916778759833874, 1.4684802364840424, 0.3554038991091732, 0.14485165328906557, 0.350293141472824,
     -0.018233040531066252, 0.0294990315316062),
    # window, Phi = 1, kappa 29.4, nj 2
    (1.08330388821217, 1.8030207567334253, 0.03691735325466537, 0.2550795745340881, 0.2748944182479961,
     0.00622417604171515, 0.003910376808235085),
    # window, Phi = 1, kappa 23.7, nj 0
    (1.0536017076300452, 1.8089745440962217, 0.31404306963846945, 0.22343783853201288, -0.8817090865428974,
     0.0019645387100553843, 0.030307568370141775),
    # graded nj>=3, kappa 3.54, nj 3
    (1.5803656694047976, 0.4658171649877461, 0.4874947916023783, 0.17516701353937564, 0.4249022836162385,
     -0.013385803339368002, 0.018023696808255947),
    # graded nj>=3, kappa 6.78, nj 3
    (0.250408068033631, 1.8080849662000014, 0.3409831111239041, 0.5463123769943098, -0.8150399143481354,
     0.05289655713347752, 0.06641967802970301),
])


def test_against_recorded_mpmath_references():
    u1, u2, s1, s2, r, mean_ref, var_ref = REFERENCE.T
    mean, var = exact_moments(u1, u2, s1, s2, r)
    sd_ref = np.sqrt(var_ref)
    np.testing.assert_allclose(np.sqrt(var), sd_ref, rtol=1e-12, atol=0.0)
    assert np.all(np.abs(mean - mean_ref) <= 1e-12 * sd_ref)


def test_the_rows_cover_every_quadrature_class():
    u1, u2, s1, s2, r = REFERENCE[:, :5].T
    k, b, g = P._reduced_parameters(u1, u2, s1, s2, r)
    hi = P._is_high_snr(k, b, g)
    lo = ~hi
    assert hi.sum() == 2
    assert np.any(lo & (k < P._KAPPA_MID)) and np.any(lo & (k >= P._KAPPA_MID) & (k < P._KAPPA_FULL))
    # in the window, nodes where Phi(m) is computed and points where it is 1 at every node
    wc = np.minimum(np.pi, P._WIN / k)
    assert np.any(lo & (k >= P._KAPPA_FULL) & (k * np.cos(wc) < P._M_ONE))
    assert np.any(lo & (k * np.cos(wc) >= P._M_ONE))
    assert np.any(P._graded_counts(k, b, g) >= 3)


def test_chunked_with_one_workspace_equals_one_chunk(monkeypatch):
    u1, u2, s1, s2, r = REFERENCE[:, :5].T
    whole = exact_moments(u1, u2, s1, s2, r)
    monkeypatch.setattr(P, "_CHUNK_NODES", 1)   # one point a chunk, the workspace reused
    chunked = exact_moments(u1, u2, s1, s2, r)
    for a, b in zip(whole, chunked):
        assert np.array_equal(a, b)


def _panels(n=400, seed=3):
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.2, 2.0, n)
    al = rng.uniform(-np.pi, np.pi, n)
    s1, s2 = a * rng.uniform(1e-3, 0.3, n), a * rng.uniform(1e-3, 0.3, n)
    k, b, g = P._reduced_parameters(a * np.sin(al), a * np.cos(al), s1, s2, rng.uniform(-0.9, 0.9, n))
    nj = P._graded_counts(k, b, g)
    return P._Panels.of(P._breakpoints(k, b, g, nj, int(nj.max()))), k


def test_node_sines_and_cosines_by_symmetry_and_sqrt():
    panels, _ = _panels()
    (sp, cp, *_), half = P._Work(panels.pid.size).arrays(panels.pid.size)
    panels.node_sincos(sp, cp, half)
    phi = panels.mid + panels.half[:, None] * P._GL_X
    assert np.max(np.abs(panels.half)) * np.max(P._GL_X) < 0.4     # inside the Taylor range
    np.testing.assert_allclose(sp, np.sin(phi), rtol=0, atol=4e-16)
    np.testing.assert_allclose(cp, np.cos(phi), rtol=0, atol=4e-16)


def test_weight_with_phi_taken_as_one_beyond_m_one():
    panels, k = _panels()
    (sp, cp, f, m, *_), half = P._Work(panels.pid.size).arrays(panels.pid.size)
    panels.node_sincos(sp, cp, half)
    kk = k[panels.pid, None]
    P._scaled_weight(kk, sp, cp, f, m)
    mm = kk * cp
    want = np.exp(-0.5 * kk * kk) / np.sqrt(2 * np.pi) + mm * ndtr(mm) * np.exp(-0.5 * (kk * sp) ** 2)
    assert np.any(mm >= P._M_ONE) and np.any(mm < P._M_ONE)
    np.testing.assert_allclose(f, want, rtol=1e-15, atol=1e-300)


def test_symmetric_rule_is_gauss_legendre():
    x, w = np.polynomial.legendre.leggauss(P._GL_N)
    np.testing.assert_allclose(P._GL_X, x, rtol=0, atol=1e-15)
    np.testing.assert_allclose(P._GL_W, w, rtol=0, atol=1e-15)
    assert np.array_equal(P._GL_X, -P._GL_X[::-1]) and np.array_equal(P._GL_W, P._GL_W[::-1])
    # exact for polynomials of degree 2 N - 1 on [-1, 1]
    for d in range(2 * P._GL_N):
        assert abs(P._GL_W @ P._GL_X ** d - (2.0 / (d + 1) if d % 2 == 0 else 0.0)) < 1e-14
