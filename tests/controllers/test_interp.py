import numpy as np
import pytest

from motorlab.controllers.interp import IDWInterpolator, gains_features


def test_exact_hit_and_weights():
    X = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [5.0, 5.0]])
    Y = np.array([[1.0], [2.0], [3.0], [4.0]])
    f = IDWInterpolator(k=3).fit(X, Y)
    np.testing.assert_array_equal(f.predict_one([1.0, 0.0]), [2.0])
    x = np.array([0.5, 0.5])
    d = np.linalg.norm(X[:3] - x, axis=1)
    w = (1 / d) / (1 / d).sum()
    np.testing.assert_allclose(f.predict_one(x), [w @ Y[:3, 0]])
    np.testing.assert_allclose(f.predict(x[None]), [[w @ Y[:3, 0]]])


@pytest.mark.parametrize("n, k", [(200, 3), (3000, 30), (3000, 1)])
def test_brute_force_and_tree_agree(n, k):
    rng = np.random.default_rng(n + k)
    X, Y = rng.normal(size=(n, 4)), rng.normal(size=(n, 2, 3))
    a = IDWInterpolator(k=k, brute_max=10**9).fit(X, Y)
    b = IDWInterpolator(k=k, brute_max=0).fit(X, Y)
    for x in rng.normal(size=(20, 4)):
        np.testing.assert_allclose(a.predict_one(x), b.predict_one(x), rtol=1e-12)
        np.testing.assert_allclose(a.predict_one(x), b.predict(x[None])[0], rtol=1e-12)


def test_validation_and_features():
    with pytest.raises(ValueError, match="k must be"):
        IDWInterpolator(k=0)
    with pytest.raises(ValueError, match="non-finite"):
        IDWInterpolator().fit(np.array([[np.nan]]), np.array([1.0]))
    f = gains_features(np.ones(3), 2 * np.ones(3), 0.003)
    np.testing.assert_allclose(f, [1, 1, 1, 0.003, 0.003, 0.003])
    assert IDWInterpolator(k=50).fit(np.eye(3), np.ones(3)).k_ == 3


def test_gains_lookup_metric_scales_position_and_velocity_comparably():
    from motorlab.controllers.hierarchical import HierarchicalController

    rng = np.random.default_rng(0)
    n = 400
    q = rng.uniform(0, 0.05, (n, 3))      # spread ~ 1.4 cm
    qd = rng.uniform(-0.5, 0.5, (n, 3))   # spread ~ 0.29 m/s
    kp = rng.uniform(10, 100, n)
    gains = {"q": q, "qd": qd, "kp": kp, "kd": 2 * kp}
    avm = {"R_init": np.eye(3, 6), "R": np.eye(3, 6)}
    std = HierarchicalController(avm="fixed", gains="scheduled", gains_k=1).attach(
        avm_table=avm, gains_table=gains)
    dt_ = HierarchicalController(avm="fixed", gains="scheduled", gains_k=1,
                                 gains_metric="dt").attach(avm_table=avm, gains_table=gains)
    s = np.sqrt(np.mean(np.var(q, 0))) / np.sqrt(np.mean(np.var(qd, 0)))
    assert std._feat_h == pytest.approx(s) and dt_._feat_h == 0.0015
    # 1-NN in the standardized metric: both halves count
    x_q, x_qd = q[7] + 1e-4, qd[123]
    f = np.concatenate([q, qd * s], axis=1)
    j = np.argmin(np.linalg.norm(f - np.r_[x_q, x_qd * s], axis=1))
    assert std.gains_at(x_q, x_qd) == pytest.approx((kp[j], 2 * kp[j]))
    # the Δt/2 metric is position-only in practice: the nearest position wins
    assert dt_.gains_at(x_q, x_qd) == pytest.approx((kp[7], 2 * kp[7]))
    c = HierarchicalController(avm="fixed", gains="scheduled", gains_k=1, gains_scale=0.5,
                               kd_scale=4.0).attach(avm_table=avm, gains_table=gains)
    assert c.gains_at(x_q, x_qd) == pytest.approx((0.5 * kp[j], 0.5 * 4 * 2 * kp[j]))
