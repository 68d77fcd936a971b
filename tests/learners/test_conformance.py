"""check_learner over every option of the ``learner`` config group (adding a YAML adds its tests).

Each option is instantiated from its YAML file with Hydra, as the pipeline does, then checked:
fit returns self, multi-output shapes (X (n, 3) -> y (n, 6)), refit idempotence, seeding (a
second instance from the same config predicts the same), clone, YAML keys = get_params(), and a
skops round trip that needs no types outside the store's trusted prefixes.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import skops.io as sio
from hydra.utils import instantiate
from omegaconf import OmegaConf
from sklearn.base import clone, is_regressor
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted

LEARNER_DIR = Path(__file__).resolve().parents[2] / "conf" / "learner"
LEARNER_FILES = sorted(LEARNER_DIR.glob("*.yaml"))
#: What the store lets skops rebuild (pipeline/store/serialize.py, DESIGN.md "no pickle").
TRUSTED_PREFIXES = ("sklearn.", "numpy.", "scipy.", "motorlab.learners.", "builtins.", "collections.")


def reaching_data(n: int = 300, n_query: int = 40, seed: int = 0):
    """A small inverse-model problem shaped like chapter 4: fingertip positions (m, a few cm)
    -> 6 activations in [0, 1]."""
    rng = np.random.default_rng(seed)
    u = rng.random((n + n_query, 6))
    A = rng.normal(0.0, 0.01, (6, 3))
    q = np.tanh(u - 0.5) @ A + 0.002 * np.sin(7 * u[:, :3])
    return q[:n], u[:n], q[n:]


def check_learner(make: Callable[[], object], n: int = 300) -> None:
    """The conformance contract of a learner built by ``make()`` (a fresh instance per call), on
    ``n`` training samples."""
    X, y, Xq = reaching_data(n)
    est = make()
    assert is_regressor(est), f"{type(est).__name__} is not a scikit-learn regressor"
    with pytest.raises(NotFittedError):
        check_is_fitted(est)

    assert est.fit(X, y) is est, "fit must return self"
    P = est.predict(Xq)
    assert P.shape == (Xq.shape[0], y.shape[1])
    assert np.all(np.isfinite(P))

    est.fit(X, y)
    np.testing.assert_allclose(est.predict(Xq), P, rtol=1e-9, atol=1e-12,
                               err_msg="refitting on the same data changed the predictions")
    np.testing.assert_allclose(make().fit(X, y).predict(Xq), P, rtol=1e-9, atol=1e-12,
                               err_msg="a second instance of the same config predicts differently")

    twin = clone(est)
    with pytest.raises(NotFittedError):
        check_is_fitted(twin)
    assert sorted(twin.get_params(deep=False)) == sorted(est.get_params(deep=False))
    np.testing.assert_allclose(twin.fit(X, y).predict(Xq), P, rtol=1e-9, atol=1e-12)

    blob = sio.dumps(est)
    untrusted = sio.get_untrusted_types(data=blob)
    outside = [t for t in untrusted if not t.startswith(TRUSTED_PREFIXES)]
    assert not outside, f"skops needs types outside the trusted prefixes: {outside}"
    # (allclose: a forest with n_jobs > 1 sums its trees in thread order, last-bit differences)
    np.testing.assert_allclose(sio.loads(blob, trusted=untrusted).predict(Xq), P, rtol=1e-12,
                               atol=1e-15)


def _from_yaml(path: Path) -> Callable[[], object]:
    """Instantiate the YAML as the pipeline does; cap iterative solvers at 50 iterations so the
    check stays fast (it tests the contract, not convergence)."""
    cfg = OmegaConf.load(path)

    def make():
        est = instantiate(cfg)
        caps = {k: min(v, 50) for k, v in est.get_params(deep=True).items()
                if k.split("__")[-1] == "max_iter" and isinstance(v, int)}
        return est.set_params(**caps)

    return make


#: options whose fits dominate the check (four fits of 300 samples: the kriging MLE, six forests;
#: 10-30 s): the default run checks the same contract on 120 samples (``-quick``); the 300-sample
#: check is marked ``slow`` (CI's second step, ``.ci/run``)
HEAVY = {"kriging", "kriging_inverse", "rf_per_output"}


def _learner_cases():
    for path in LEARNER_FILES:
        yield pytest.param(path, 300, id=path.stem, marks=[pytest.mark.slow, pytest.mark.full] if path.stem in HEAVY else [])
        if path.stem in HEAVY:
            yield pytest.param(path, 120, id=f"{path.stem}-quick")


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("path, n", list(_learner_cases()))
def test_learner_option(path: Path, n: int) -> None:
    check_learner(_from_yaml(path), n)


@pytest.mark.parametrize("path", LEARNER_FILES, ids=lambda p: p.stem)
def test_yaml_keys_are_constructor_params(path: Path) -> None:
    """YAML keys = __init__ arguments = get_params() (what the cache key hashes)."""
    cfg = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    assert "_target_" in cfg, f"{path.name} has no _target_"
    est = instantiate(OmegaConf.load(path))
    est._validate_params()  # sklearn's _parameter_constraints: checkable before any fit
    params = est.get_params(deep=False)
    for key, value in cfg.items():
        if key.startswith("_") or isinstance(value, dict):
            continue
        assert key in params, f"{path.name}: {key!r} is not a parameter of {type(est).__name__}"
        assert params[key] == value and type(params[key]) is type(value), (
            f"{path.name}: {key} = {params[key]!r} after instantiate, {value!r} in the YAML")


def test_any_sklearn_regressor_by_target_alone() -> None:
    check_learner(lambda: instantiate(OmegaConf.create({"_target_": "sklearn.linear_model.Ridge",
                                                        "alpha": 1e-6})))


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_mlp_list_override_stays_a_plain_list() -> None:
    """hidden_layer_sizes as a list (several layers) reaches sklearn as a list, not a ListConfig
    (a ListConfig would leak into get_params, the cache key and skops)."""
    cfg = OmegaConf.load(LEARNER_DIR / "mlp.yaml")
    cfg.hidden_layer_sizes = [4, 3]
    est = instantiate(cfg)
    assert type(est.hidden_layer_sizes) is list and est.hidden_layer_sizes == [4, 3]
    X, y, Xq = reaching_data(n=80, n_query=5)
    assert est.set_params(max_iter=50).fit(X, y).predict(Xq).shape == (5, 6)


def test_misspelled_key_fails_at_instantiate() -> None:
    cfg = OmegaConf.load(LEARNER_DIR / "knn.yaml")
    cfg.n_neighbours = 3
    with pytest.raises(Exception, match="n_neighbours"):
        instantiate(cfg)
