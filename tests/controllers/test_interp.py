import numpy as np
import pytest

from controllers.interp import IDWInterpolator, gains_features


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
