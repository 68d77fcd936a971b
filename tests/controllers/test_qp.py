import numpy as np

from motorlab.controllers.qp import CvxpyQP, kkt_residual, qp_objective, solve_qp, solve_qp_cvxpy


def _problems(n, seed=0):
    rng = np.random.default_rng(seed)
    for k in range(n):
        d, m = (3, 6) if k % 3 else (int(rng.integers(1, 5)), int(rng.integers(1, 11)))
        R = rng.normal(size=(d, m)) * rng.choice([1e-2, 0.1, 1.0, 10.0])
        if k % 5 == 0 and m > 1:
            R[:, -1] = R[:, 0]  # rank deficient
        v = rng.normal(size=d) * 2 * np.abs(R).max()  # large: many active bounds
        kind = k % 4
        if kind == 0:
            a, b, g = 1.0, 0.0, 0.0  # degenerate: β = γ = 0
        elif kind == 1:
            a, b, g = 0.984, 0.014, 0.002
        else:
            a, b, g = rng.dirichlet(np.ones(3))
        up = rng.uniform(0, 1, m)
        if k % 7 == 0:
            lo, hi = -0.5 * np.ones(m), rng.uniform(0.1, 2.0, m)
        else:
            lo, hi = np.zeros(m), np.ones(m)
        yield R, v, a, b, g, up, lo, hi


def test_fast_qp_agrees_with_cvxpy():
    refs = {}
    n_active = n_unique = 0
    for R, v, a, b, g, up, lo, hi in _problems(1000):
        key = R.shape
        refs.setdefault(key, CvxpyQP(*key))
        u1 = solve_qp(R, v, alpha=a, beta=b, gamma=g, u_prev=up, lo=lo, hi=hi)
        u2 = refs[key].solve(R, v, alpha=a, beta=b, gamma=g, u_prev=up, lo=lo, hi=hi,
                             polish=True)
        f1 = qp_objective(R, v, u1, a, b, g, up)
        f2 = qp_objective(R, v, u2, a, b, g, up)
        assert np.all(u1 >= lo) and np.all(u1 <= hi)
        assert f1 <= f2 + 1e-8 * max(1.0, abs(f2))
        assert abs(f1 - f2) <= 1e-8 * max(1.0, abs(f2))
        sc = np.abs(R).max() ** 2 + b + g
        assert kkt_residual(R, v, u1, a, b, g, up, lo, hi) <= 1e-10 * sc
        n_active += int(np.any((u1 <= lo) | (u1 >= hi)))
        H = a * R.T @ R + (b + g) * np.eye(R.shape[1])
        if np.linalg.eigvalsh(H).min() > 1e-3 * np.abs(H).max():  # strictly convex → unique
            n_unique += 1
            np.testing.assert_allclose(u1, u2, atol=1e-8)
    assert n_active > 600 and n_unique > 300


def test_warm_start_does_not_change_answer():
    for R, v, a, b, g, up, lo, hi in _problems(300, seed=3):
        u1 = solve_qp(R, v, alpha=a, beta=b, gamma=g, u_prev=up, lo=lo, hi=hi)
        u2 = solve_qp(R, v, alpha=a, beta=b, gamma=g, u_prev=up, lo=lo, hi=hi, warm_start=False)
        f1, f2 = (qp_objective(R, v, u, a, b, g, up) for u in (u1, u2))
        assert abs(f1 - f2) <= 1e-12 * max(1.0, abs(f1))


def test_unconstrained_interior_solution_is_exact():
    rng = np.random.default_rng(5)
    R = rng.normal(size=(3, 6))
    u_true = rng.uniform(0.2, 0.8, 6)
    v = R @ u_true
    u = solve_qp(R, v, alpha=0.5, beta=0.0, gamma=0.5, u_prev=u_true)
    np.testing.assert_allclose(u, u_true, atol=1e-13)
    u = solve_qp_cvxpy(R, v, alpha=0.5, beta=0.0, gamma=0.5, u_prev=u_true)
    np.testing.assert_allclose(u, u_true, atol=1e-6)
