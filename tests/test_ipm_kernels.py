"""The interior point's fused passes in C (vicopt.designer.native.Kernels) against ipm's numpy
functions, bit for bit: random stage arrays of the stage derivatives' layout, with and without
infinite bounds, with NaN and inf entries; arguments of the wrong type or layout refused; the same
iterates with and without them."""

from __future__ import annotations

import numpy as np
import pytest

from vicopt import compile_cache
from vicopt.designer import ipm, native
from conftest import native_built_afresh

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the numpy references on NaN and inf
needs_cc = pytest.mark.skipif(compile_cache._compiler() is None, reason="no C compiler")


@pytest.fixture(scope="module")
def K(tmp_path_factory):
    """The kernels built afresh into a new cache (once for the module)."""
    return native_built_afresh(tmp_path_factory, native.kernels)


def _case(n, p, ms, seed, masks, poison=False):
    """Random inputs of one iteration: J, H as the stage derivatives' transposed views."""
    rng = np.random.default_rng(seed)
    w, m, size = 3 * p, n + 2, n * p
    J = rng.normal(size=(w * ms, m)).reshape(w, ms, m).transpose(1, 0, 2)
    H = rng.normal(size=(w * w, m)).reshape(w, w, m).transpose(1, 0, 2)
    st = lambda: rng.random((ms, m)) + 0.05  # noqa: E731
    vec = lambda: rng.normal(size=size)  # noqa: E731
    s, z, c = st(), st(), rng.normal(size=(ms, m))
    zl, zu, dl, du = (rng.random(size) + 0.05 for _ in range(4))
    hl = hu = None
    if masks:
        hl, hu = rng.random(size) < 0.7, rng.random(size) < 0.5
        zl, zu = np.where(hl, zl, 0.0), np.where(hu, zu, 0.0)
        dl, du = np.where(hl, dl, 1.0), np.where(hu, du, 1.0)
    d = dict(J=J, H=H, s=s, z=z, c=c, sig=z / s, zl=zl, zu=zu, dl=dl, du=du, zl_dl=zl / dl, zu_du=zu / du,
             grad=vec(), dx=vec(), cs=rng.normal(size=(ms, m)) * 1e-3, r=rng.normal(size=(ms, m)),
             cl=vec() * 1e-3, cu=vec() * 1e-3, hl=hl, hu=hu)
    if poison and size:
        for key, val in (("dx", np.nan), ("grad", np.inf), ("zl_dl", -np.inf)):
            d[key][rng.integers(size)] = val
        if ms:
            d["s"][0, rng.integers(m)] = np.nan
            d["J"][0, 1, rng.integers(m)] = np.inf
        d["H"][2, 1, rng.integers(m)] = np.nan
    sel = [ipm._selector(np.ones(size, bool) if h is None else h) for h in (hl, hu)]
    return d, sel


def _same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    np.testing.assert_array_equal(a, b)  # NaN where NaN
    np.testing.assert_array_equal(np.signbit(a), np.signbit(b))


SHAPES = [(700, 1, 3), (9, 1, 3), (1, 1, 2), (2, 1, 1), (300, 2, 4), (7, 3, 2), (1, 2, 3), (5, 1, 0),
          (300, 2, 5), (40, 2, 9), (6, 2, 1), (6, 2, 0)]  # p >= 2: the stage rows by 4, 3, 2 and 1 at once


@needs_cc
@pytest.mark.parametrize("poison", [False, True])
@pytest.mark.parametrize("masks", [False, True])
@pytest.mark.parametrize("n,p,ms", SHAPES)
def test_the_fused_passes_are_numpys_bit_for_bit(K, n, p, ms, masks, poison):
    d, (L, U) = _case(n, p, ms, n * 100 + p * 10 + ms, masks, poison)
    lay = ipm._Layout(n, p)
    ml, mu_ = d["hl"], d["hu"]
    band, top = K.band(n, p, d["J"], d["H"], d["sig"], d["zl_dl"], d["zu_du"], ml, mu_)
    band_np, top_np = ipm._band_np(lay, d["J"], d["H"], d["sig"], d["zl_dl"], d["zu_du"], L, U)
    _same(band, band_np)
    assert top == top_np or (np.isnan(top) and np.isnan(top_np))
    _same(K.jt(n, p, d["J"], d["z"]), lay.scatter_vec(np.einsum("rai,ri->ai", d["J"], d["z"])))
    for mu in (0.1, 1e-9):
        for cs, r, cl, cu in ((None, None, None, None), (d["cs"], d["r"], d["cl"], d["cu"])):
            got = K.rhs(n, p, d["J"], d["grad"], mu, cs, d["s"], d["sig"], r, cl, cu, d["dl"], d["du"], ml, mu_)
            want = ipm._rhs_np(lay, d["J"], d["grad"], mu, cs, d["s"], d["sig"], r, cl, cu, d["dl"], d["du"], L, U)
            for g, w_ in zip(got, want, strict=True):
                _same(g, w_)
            mcs, mcl, mcu = got[1:]
            for corr in ((mcs, mcl, mcu), (None, None, None)):  # the step, and the affine one
                args = (d["dx"], d["c"], d["s"], d["z"], d["sig"], corr[0], d["zl"], d["zu"], d["dl"], d["du"],
                        corr[1], corr[2], d["zl_dl"], d["zu_du"])
                got_s = K.step(n, p, d["J"], *args, ml, mu_)
                want_s = ipm._step_np(lay, d["J"], *args, L, U, ml, mu_)
                for g, w_ in zip(got_s[:5] + got_s[6:], want_s[:5] + want_s[6:], strict=True):
                    _same(g, w_)
                # the smallest ratios (their zeros' signs aside) and the steps they give
                np.testing.assert_array_equal(got_s[5] + 0.0, want_s[5] + 0.0)
                for tau in (1.0, ipm.TAU):
                    assert [ipm._to_boundary(v, tau) for v in got_s[5]] == [ipm._to_boundary(v, tau) for v in want_s[5]]


@needs_cc
def test_the_smallest_ratio_is_max_step_s():
    # _step_np's ratios (_min_ratio) give _max_step's steps, and both the fraction to the boundary
    # written out: tau / max(-dv / v) over the entries that decrease (where the mask holds; NaN
    # entries ignored), at most 1
    rng = np.random.default_rng(3)
    for _ in range(50):
        v, dv = rng.random(40) + 0.01, rng.normal(size=40)
        if rng.random() < 0.3:
            dv[rng.integers(40)] = np.nan
        mask = rng.random(40) < 0.5 if rng.random() < 0.5 else None
        dec = (dv < 0) & (np.ones(40, bool) if mask is None else mask)
        want = min(1.0, ipm.TAU / float(np.max(-dv[dec] / v[dec]))) if dec.any() else 1.0
        assert ipm._to_boundary(ipm._min_ratio(dv, v, mask)) == ipm._max_step(v, dv, mask) == want
    nan = np.full(3, np.nan)
    assert ipm._to_boundary(ipm._min_ratio(nan, np.ones(3))) == ipm._max_step(np.ones(3), nan) == 1.0
    assert ipm._max_step(np.ones(0), np.ones(0)) == 1.0


@needs_cc
def test_arguments_of_the_wrong_type_or_layout_are_refused(K):
    n, p, ms = 20, 1, 3
    d, _ = _case(n, p, ms, 5, True)
    args = dict(J=d["J"], H=d["H"], sig=d["sig"], zl_dl=d["zl_dl"], zu_du=d["zu_du"], hl=d["hl"], hu=d["hu"])
    K.band(n, p, **args)  # as it should be
    bad = {"J": [np.ascontiguousarray(d["J"].transpose(0, 2, 1)), d["J"][:, :, ::2], d["J"].astype(np.float32),
                 d["J"][:2], list(d["J"])],
           "sig": [np.asfortranarray(np.zeros((ms, n + 2)))[:, :], d["sig"].T.copy(), d["sig"][:, 1:], "sig",
                   np.ma.masked_array(d["sig"]), d["sig"].astype(">f8")],
           "zl_dl": [d["zl_dl"][::-1], d["zl_dl"][:-1], None, d["zl_dl"][None, :]],
           "hl": [d["hl"].astype(np.uint8), d["hl"][:-1], 1.0]}
    for key, values in bad.items():
        for v in values:
            with pytest.raises(ValueError, match="band: argument"):
                K.band(n, p, **{**args, key: v})
    ro = d["dx"].copy()
    out = np.empty(n * p)
    out.flags.writeable = False
    with pytest.raises(ValueError, match="jt: argument 4"):
        K._ok(K._jt(n, p, ms, d["J"], d["z"], out), "jt")
    with pytest.raises(ValueError, match="step"):
        K.step(n, p, d["J"], ro.astype(np.float32), d["c"], d["s"], d["z"], d["sig"], None, d["zl"], d["zu"], d["dl"],
               d["du"], None, None, d["zl_dl"], d["zu_du"], None, None)
    with pytest.raises(ValueError, match="rhs: argument 1"):
        K.rhs(n, 0, d["J"], d["grad"], 0.1, None, d["s"], d["sig"], None, None, None, d["dl"], d["du"], None, None)


@needs_cc
def test_the_probe_of_numpys_array_layout_refuses_a_mismatch(K, monkeypatch):
    assert K.probe_ok()
    real = K._lib.ipm_probe

    def shifted(a, out):
        real(a, out)
        np.frombuffer((np.ctypeslib.c_intp * 10).from_address(out), dtype=np.intp)[1] += 1  # another nd

    monkeypatch.setattr(K, "_lib", type("L", (), {"ipm_probe": staticmethod(shifted)})())
    assert not K.probe_ok()


def _floor_with_open_bounds(n):
    """min sum (x - a)^2 + 0.1 (x_i+1 - x_i)^2 s.t. x >= floor, some samples without one bound or both."""
    import casadi as ca

    from test_ipm import _nlp

    a = np.sin(np.linspace(0, 6, n))
    params = np.vstack([np.r_[0.0, a, 0.0], np.r_[-1e3, np.full(n, 0.2), -1e3], np.r_[0.0, np.ones(n), 0.0]])
    lb, ub = np.full(n, -10.0), np.full(n, 10.0)
    lb[::3], ub[1::4] = -np.inf, np.inf

    def f(z, P):
        return P[2] * ((z[1] - P[0]) ** 2 + 0.1 * (z[2] - z[1]) ** 2)

    def c(z, P):
        return [P[2] * (z[1] - P[1]) + (1 - P[2]), P[2] * (ca.sqrt(1.0 + z[1] ** 2) - 0.5) + (1 - P[2])]

    return _nlp(f, c, params, lb, ub)


@needs_cc
@pytest.mark.parametrize("barrier", ["monotone", "adaptive"])
def test_the_interior_point_takes_the_same_iterates_with_the_fused_passes(monkeypatch, barrier):
    assert ipm._kernels() is not None or native.kernels() is not None
    results = []
    for k in (native.kernels(), None):
        monkeypatch.setattr(ipm, "_KERNELS", [k])
        res = ipm.solve(_floor_with_open_bounds(400), np.full(400, 1.0), barrier=barrier)
        assert res.success, res.status
        results.append(res)
    a, b = results
    assert a.iterations == b.iterations and a.status == b.status
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.z, b.z)
    assert a.kkt_error == b.kkt_error and a.mu == b.mu


@needs_cc
@pytest.mark.parametrize("poison", [False, True])
@pytest.mark.parametrize("masks", [False, True])
@pytest.mark.parametrize("n,p,ms", SHAPES)
def test_the_multipliers_update_is_numpys_bit_for_bit(K, n, p, ms, masks, poison):
    """K.update (the dual step, the kappa_sigma safeguard, the new bound distances) against
    ipm._update_np: entries clipped from below and from above, NaN and inf ones, infinite bounds."""
    d, (L, U) = _case(n, p, ms, n * 100 + p * 10 + ms + 1, masks, poison)
    rng = np.random.default_rng(n + 7 * ms)
    size, m = n * p, n + 2
    dz = rng.normal(size=(ms, m)) * 10.0 ** rng.integers(-12, 12, size=(ms, m))  # clipped both ways
    dzl, dzu = (rng.normal(size=size) * 10.0 ** rng.integers(-12, 12, size=size) for _ in range(2))
    x = rng.normal(size=size)
    lb, ub = x - rng.random(size) - 1e-3, x + rng.random(size) + 1e-3
    if masks:
        lb, ub = np.where(d["hl"], lb, -np.inf), np.where(d["hu"], ub, np.inf)
    if poison and size and ms:
        dz[0, rng.integers(m)] = np.nan
        dzl[rng.integers(size)], dzu[rng.integers(size)] = np.inf, np.nan
    for ad, mu in ((0.0, 0.1), (0.37, 1e-9), (1.0, 2.5e-3)):
        got = K.update(n, p, ad, mu, ipm.KAPPA_SIGMA, d["z"], dz, d["s"], d["zl"], dzl, d["zu"], dzu, x, lb, ub,
                       d["hl"], d["hu"])
        want = ipm._update_np(ad, mu, ipm.KAPPA_SIGMA, d["z"], dz, d["s"], d["zl"], dzl, d["zu"], dzu, x, lb, ub,
                              L, U)
        for g, w_ in zip(got, want, strict=True):
            _same(g, w_)
    with pytest.raises(ValueError, match="update"):
        K.update(n, p, 1.0, 0.1, ipm.KAPPA_SIGMA, d["z"], dz, d["s"], d["zl"], dzl, d["zu"], dzu, x,
                 lb.astype(np.float32), ub, d["hl"], d["hu"])


@needs_cc
@pytest.mark.parametrize("poison", [False, True])
@pytest.mark.parametrize("masks", [False, True])
@pytest.mark.parametrize("n,p,ms", SHAPES)
def test_the_convergence_tests_passes_are_numpys_bit_for_bit(K, n, p, ms, masks, poison):
    """K.kkt and K.comp_mu (the products s z, the bounds' ones, the residuals' and complementarity's
    largest entries) against ipm._kkt_np and ipm._comp_mu_np, with NaN and inf entries."""
    d, (L, U) = _case(n, p, ms, n * 100 + p * 10 + ms + 2, masks, poison)
    jtz = np.random.default_rng(n).normal(size=n * p)
    for rp in (None, d["r"]):
        got = K.kkt(n, p, d["grad"], jtz, d["zl"], d["zu"], d["s"], d["z"], rp, d["dl"], d["du"], d["hl"], d["hu"])
        want = ipm._kkt_np(d["grad"], jtz, d["zl"], d["zu"], d["s"], d["z"], rp, d["dl"], d["du"], L, U)
        for g, w_ in zip(got[:3] + got[4:], want[:3] + want[4:], strict=True):
            _same(g, w_)
        np.testing.assert_array_equal(got[3], want[3])  # NaN where NaN (the maxima feed comparisons only)
        for mu in (0.1, 1e-9):
            np.testing.assert_array_equal(
                K.comp_mu(n, p, mu, got[0], d["zl"], d["zu"], d["dl"], d["du"], d["hl"], d["hu"]),
                ipm._comp_mu_np(mu, want[0], d["zl"], d["zu"], d["dl"], d["du"], L, U))
    if poison and ms:
        assert np.isnan(got[3][0])  # s holds a NaN: so does max s z


@needs_cc
@pytest.mark.parametrize("poison", [False, True])
@pytest.mark.parametrize("masks", [False, True])
@pytest.mark.parametrize("n,p,ms", SHAPES)
def test_the_predictors_products_and_corrections_are_numpys_bit_for_bit(K, n, p, ms, masks, poison):
    """K.predictor (Mehrotra's predictor: the complementarity products at the affine-scaling trial point
    and the second-order corrections) against ipm._predictor_np, with NaN and inf entries and infinite
    bounds, and the average complementarity (ipm._mean_comp) from either."""
    d, (L, U) = _case(n, p, ms, n * 100 + p * 10 + ms + 3, masks, poison)
    rng = np.random.default_rng(n + 11 * ms)
    size, m = n * p, n + 2
    ds, dz = rng.normal(size=(ms, m)), rng.normal(size=(ms, m))
    dzl, dzu = rng.normal(size=size), rng.normal(size=size)
    if poison and size and ms:
        # where s and dx are finite: of two NaN operands (s + 0 inf) gcc may keep either (the sign of a NaN)
        ds[0, int(np.argmax(np.isfinite(d["s"][0])))] = np.inf
        dzu[int(np.argmax(np.isfinite(d["dx"])))] = np.nan
    for ap, ad in ((0.0, 1.0), (0.37, 0.91), (1.0, 1.0)):
        args = (d["s"], ds, d["z"], dz, d["dl"], d["dx"], d["zl"], dzl, d["du"], d["zu"], dzu)
        got = K.predictor(n, p, ap, ad, *args, d["hl"], d["hu"])
        want = ipm._predictor_np(ap, ad, *args, L, U)
        for g, w_ in zip(got, want, strict=True):
            _same(g, w_)
        count = ms * m + size
        a, b = ipm._mean_comp(*got[:3], count), ipm._mean_comp(*want[:3], count)
        assert a == b or (np.isnan(a) and np.isnan(b))
    with pytest.raises(ValueError, match="predictor"):
        K.predictor(n, p, 1.0, 1.0, d["s"], ds, d["z"], dz, d["dl"], d["dx"], d["zl"], dzl.astype(np.float32),
                    d["du"], d["zu"], dzu, d["hl"], d["hu"])


@needs_cc
@pytest.mark.parametrize("poison", [False, True])
@pytest.mark.parametrize("masks", [False, True])
@pytest.mark.parametrize("n,p,ms", SHAPES)
def test_the_barriers_products_are_numpys_bit_for_bit(K, n, p, ms, masks, poison):
    """K.log_factors (the products of each stage's slacks and of each variable's bound distances, and
    their range) against ipm._log_factors_np, and ipm._log_sums on either: products in range, an
    underflowing one (the factors' logarithms then) and NaN entries."""
    d, (L, U) = _case(n, p, ms, n * 100 + p * 10 + ms + 4, masks, poison)
    rng = np.random.default_rng(n + 13 * ms)
    size, m = n * p, n + 2
    x = rng.normal(size=size)
    lb, ub = x - rng.random(size) - 1e-3, x + rng.random(size) + 1e-3
    if masks:
        lb, ub = np.where(d["hl"], lb, -np.inf), np.where(d["hu"], ub, np.inf)
    ss = rng.random((ms, m)) + 1e-3
    for case in ("plain", "tiny", "nan"):
        if case == "tiny" and ms:
            ss[:, rng.integers(m)] = 1e-90  # a product below PROD_RANGE
        if case == "nan" and size:
            x = x.copy()
            x[rng.integers(size)] = np.nan
        got = K.log_factors(n, p, ss, x, lb, ub, d["hl"], d["hu"])
        want = ipm._log_factors_np(x, ss, lb, ub, L, U)
        for g, w_ in zip(got[:2], want[:2], strict=True):
            _same(g, w_)
        np.testing.assert_array_equal(got[2:], want[2:])
        a = ipm._log_sums(x, ss, lb, ub, L, U, lambda xx, s_: K.log_factors(n, p, s_, xx, lb, ub, d["hl"], d["hu"]))
        np.testing.assert_array_equal(a, ipm._log_sums(x, ss, lb, ub, L, U))
    with pytest.raises(ValueError, match="log_factors"):
        K.log_factors(n, p, ss, x, lb.astype(np.float32), ub, d["hl"], d["hu"])
