"""KrigingRegressor: interpolation, likelihood gradient, agreement with SMT, sklearn conformance."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from motorlab.learners.kriging import KrigingRegressor, _nll, _PairData, _trend_matrix


def _data(n=50, d=3, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(size=(n, d))
    Y = np.c_[np.sin(3 * X[:, 0]) + X[:, 1] ** 2, np.cos(2 * X.sum(axis=1)) + 0.5 * X[:, 2]]
    return X, Y, rng.uniform(size=(30, d))


@pytest.mark.parametrize("kw", [
    dict(optimizer="manual", theta=3.0, rho=1.5),
    dict(optimizer="manual", theta=(1.0, 5.0, 2.0), rho=2.0, output_params="per_output"),
    dict(optimizer="manual", theta=4.0, rho=1.0, theta_mode="shared", trend="constant"),
    dict(optimizer="manual", theta=4.0, rho=1.8, trend="linear_no_intercept", input_scaling="minmax"),
])
def test_interpolates_training_data(kw):
    X, Y, _ = _data()
    m = KrigingRegressor(**kw).fit(X, Y)
    np.testing.assert_allclose(m.predict(X), Y, atol=1e-7)


def test_mle_interpolates_and_improves_likelihood():
    X, Y, _ = _data()
    manual = KrigingRegressor(optimizer="manual", theta=2.0, rho=2.0).fit(X, Y)
    mle = KrigingRegressor(optimizer="mle", theta=2.0, rho=2.0).fit(X, Y)
    assert mle.neg_log_likelihood_[0] < manual.neg_log_likelihood_[0]
    np.testing.assert_allclose(mle.predict(X), Y, atol=1e-4)
    assert np.all(mle.rho_ <= 2.0) and np.all(mle.rho_ > 0)


@pytest.mark.parametrize("shared", [False, True])
def test_likelihood_gradient_matches_finite_differences(shared):
    X, Y, _ = _data(n=40)
    pairs, Phi = _PairData(X), _trend_matrix(X, "linear")
    th = np.array([1.3]) if shared else np.array([0.7, 1.5, 2.2])
    rho = 1.6
    g = _nll(Phi, Y, pairs, th, rho, 1e-10, shared, True)["grad"]
    x = np.r_[np.log(th), rho]
    for i in range(len(x)):
        e = np.zeros(len(x))
        e[i] = 1e-6
        fp = _nll(Phi, Y, pairs, np.exp((x + e)[:-1]), (x + e)[-1], 1e-10, shared, False)["f"]
        fm = _nll(Phi, Y, pairs, np.exp((x - e)[:-1]), (x - e)[-1], 1e-10, shared, False)["f"]
        assert g[i] == pytest.approx((fp - fm) / 2e-6, rel=1e-5, abs=1e-6)


def test_shared_and_per_output_agree_for_fixed_parameters():
    X, Y, Xq = _data()
    a = KrigingRegressor(optimizer="manual", theta=2.5, rho=1.7).fit(X, Y)
    b = KrigingRegressor(optimizer="manual", theta=2.5, rho=1.7, output_params="per_output").fit(X, Y)
    np.testing.assert_allclose(a.predict(Xq), b.predict(Xq), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("corr,power", [("squar_exp", 2.0), ("pow_exp", 1.5)])
def test_matches_smt_with_fixed_theta(corr, power):
    smt = pytest.importorskip("smt.surrogate_models")
    X, Y, Xq = _data()
    theta_smt = np.array([0.5, 1.0, 2.0])
    opts = dict(poly="linear", corr=corr, theta0=list(theta_smt), hyper_opt="NoOp",
                print_global=False, nugget=1e-10)
    if corr == "pow_exp":
        opts["pow_exp_power"] = power
    sm = smt.KRG(**opts)
    sm.set_training_values(X, Y[:, 0])
    sm.train()
    # SMT standardises inputs by the sample std (ddof=1): θ_ours = θ_smt / s^ρ
    s = X.std(axis=0, ddof=1)
    mine = KrigingRegressor(optimizer="manual", theta=tuple(theta_smt / s ** power), rho=power,
                            nugget=1e-10).fit(X, Y[:, 0])
    np.testing.assert_allclose(mine.predict(Xq), sm.predict_values(Xq)[:, 0], atol=1e-6)


def test_mle_comparable_to_smt():
    smt = pytest.importorskip("smt.surrogate_models")
    rng = np.random.default_rng(3)
    X = rng.uniform(size=(60, 3))
    y = np.sin(4 * X[:, 0]) + np.cos(3 * X[:, 1]) * X[:, 2] + 0.5 * X[:, 2]
    Xq = rng.uniform(size=(30, 3))
    power = 1.5                              # SMT estimates θ only; ρ fixed on both sides
    sm = smt.KRG(poly="linear", corr="pow_exp", pow_exp_power=power, print_global=False,
                 nugget=1e-10, n_start=5, seed=0)
    sm.set_training_values(X, y)
    sm.train()
    s = X.std(axis=0, ddof=1)
    theta_smt = np.asarray(sm.optimal_theta) / s ** power
    mine = KrigingRegressor(optimizer="mle", theta=1.0, rho=power, rho_bounds=(power, power),
                            theta_bounds=(1e-6, 1e3), nugget=1e-10, n_starts=3).fit(X, y)
    pairs, Phi = _PairData(X), _trend_matrix(X, "linear")
    f_smt = _nll(Phi, y[:, None], pairs, theta_smt, power, 1e-10, False, False)["f"]
    # SMT maximises a slightly different criterion (σ² with n − p, log10), so compare under ours
    # (eq. 3.6): our optimum is at least as good as SMT's θ and not far from it.
    f_mine = mine.neg_log_likelihood_[0]
    assert f_mine <= f_smt + 1e-6 * abs(f_smt)
    assert f_mine >= f_smt - 0.02 * abs(f_smt)
    ratio = mine.theta_[0] / theta_smt
    assert np.all((ratio > 0.5) & (ratio < 2.0)), (mine.theta_, theta_smt)
    np.testing.assert_allclose(mine.predict(Xq), sm.predict_values(Xq)[:, 0], atol=0.02 * np.ptp(y))


def test_sklearn_conformance():
    X, Y, Xq = _data()
    est = KrigingRegressor(optimizer="mle", theta=2.0, rho=1.9, theta_mode="shared")
    params = est.get_params()
    assert params["theta_mode"] == "shared" and params["rho"] == 1.9
    c = clone(est)
    assert c.get_params() == params and not hasattr(c, "theta_")
    c.set_params(rho=1.5)
    assert c.rho == 1.5 and est.rho == 1.9
    with pytest.raises(NotFittedError):
        est.predict(Xq)
    assert est.fit(X, Y) is est
    p1 = est.predict(Xq)
    fitted = {k: v for k, v in vars(est).items() if k.endswith("_")}
    assert {"theta_", "rho_", "beta_", "gamma_", "X_train_"} <= set(fitted)
    est.fit(X, Y)
    np.testing.assert_array_equal(est.predict(Xq), p1)
    assert est.get_params() == params          # fit does not touch hyperparameters
    assert est.predict(Xq[:1]).shape == (1, 2)
    assert est.fit(X, Y[:, 0]).predict(Xq).shape == (30,)
    assert 0.9 < est.score(X, Y[:, 0]) <= 1.0
    with pytest.raises(ValueError):
        KrigingRegressor(theta_mode="bogus").fit(X, Y)
    with pytest.raises(ValueError):
        KrigingRegressor(rho=2.5).fit(X, Y)


def test_fitted_model_is_plain_arrays_and_skops_roundtrip():
    X, Y, Xq = _data()
    est = KrigingRegressor(optimizer="manual", theta=2.0, clip=(0.0, 1.0)).fit(X, Y)
    for k, v in vars(est).items():
        assert isinstance(v, (np.ndarray, float, int, str, bool, tuple, type(None))), k
    sio = pytest.importorskip("skops.io")
    blob = sio.dumps(est)
    untrusted = sio.get_untrusted_types(data=blob)
    back = sio.loads(blob, trusted=untrusted)
    assert all(t.startswith("motorlab.learners.kriging") for t in untrusted)
    np.testing.assert_array_equal(back.predict(Xq), est.predict(Xq))
    assert np.all(est.predict(Xq) >= 0) and np.all(est.predict(Xq) <= 1)


def test_sklearn_check_estimator():
    from sklearn.utils.estimator_checks import check_estimator

    results = check_estimator(KrigingRegressor(optimizer="manual", trend="constant", nugget=1e-8),
                              on_fail=None)
    failed = [(r["check_name"], str(r["exception"])[:200]) for r in results
              if r["status"] == "failed"]
    assert not failed, failed


def test_shared_theta_likelihood_equals_dense_formula_at_fixed_parameters():
    """The shared-θ likelihood (block power sums, ρ cache, dpotri inverse — issue 24) equals the
    textbook dense computation at fixed (θ, ρ), value and gradient, also on a repeated ρ."""
    rng = np.random.default_rng(3)
    X = rng.uniform(size=(40, 9))
    X[5, 2] = X[7, 2]                                   # a zero coordinate difference
    Y = np.c_[np.sin(2 * X[:, 0]) + X[:, 3], X[:, 1] ** 2]
    Phi = _trend_matrix(X, "linear")
    pairs = _PairData(X)
    for theta, rho in ((0.7, 1.9), (0.7, 1.9), (2.5, 1.2)):
        D = np.abs(X[:, None, :] - X[None, :, :])
        R = np.exp(-theta * (D ** rho).sum(axis=2)) + 1e-10 * np.eye(len(X))
        Ri = np.linalg.inv(R)
        beta = np.linalg.solve(Phi.T @ Ri @ Phi, Phi.T @ Ri @ Y)
        res = Y - Phi @ beta
        sigma2 = np.einsum("ij,ik,kj->j", res, Ri, res) / len(X)
        f_ref = len(X) * np.log(sigma2).sum() + Y.shape[1] * np.linalg.slogdet(R)[1]
        out = _nll(Phi, Y, pairs, np.array([theta]), rho, 1e-10, True, True)
        assert out["f"] == pytest.approx(f_ref, rel=1e-9)
        ref = _nll(Phi, Y, pairs, np.array([theta] * 9), rho, 1e-10, False, True)   # per-input path
        assert out["f"] == pytest.approx(ref["f"], rel=1e-12)
        assert out["grad"][0] == pytest.approx(ref["grad"][:-1].sum(), rel=1e-9)
        assert out["grad"][-1] == pytest.approx(ref["grad"][-1], rel=1e-9)


def test_power_sums_do_not_depend_on_the_thread_count(monkeypatch):
    """The shared-θ power sums split their row blocks between threads; every pair's sums are
    the same bit for bit with one thread or three (and equal the dense formula)."""
    import motorlab.learners.kriging as K

    X = np.random.default_rng(7).uniform(size=(120, 9))
    X[5] = X[6]                                   # a zero difference (0^ρ = 0, 0·log 0 = 0)
    monkeypatch.setattr(K._PairData, "_BLOCK", 512)   # 7140 pairs: several blocks per thread
    out = {}
    for k in (1, 3):
        monkeypatch.setattr(K, "POWER_SUM_THREADS", k)
        out[k] = _PairData(X).power_sums(1.37, True)
    for a, b in zip(out[1], out[3]):
        assert a.tobytes() == b.tobytes()
    pairs = _PairData(X)
    Dp = pairs.powers(1.37)
    np.testing.assert_allclose(out[1][0], Dp.sum(axis=1), rtol=1e-13)
    np.testing.assert_allclose(out[1][1], (Dp * pairs.logD).sum(axis=1), rtol=1e-12, atol=1e-15)
