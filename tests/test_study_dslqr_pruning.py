"""The dslqr_pruning study runs in quick mode and writes consistent figures and numbers."""

import csv
import json

import numpy as np
import pytest

from studies import dslqr_pruning


def test_dslqr_pruning_quick(tmp_path):
    summary = dslqr_pruning.main(str(tmp_path), seed=0, quick=True)
    for name in ("set_sizes.png", "set_sizes.csv", "suboptimality.png", "suboptimality.csv",
                 "certificates.png", "certificates.csv", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    with (tmp_path / "set_sizes.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    horizon = summary["horizon"]
    assert len(rows) == horizon + 1
    # without pruning the sets hold one matrix per mode sequence (random data: no coincidences)
    np.testing.assert_allclose([float(r["exact"]) for r in rows], 3.0 ** np.arange(horizon + 1))
    for row in rows:
        sizes = [float(v) for k, v in row.items() if k.startswith("additive")]
        assert float(row["exact"]) >= sizes[0]
        assert all(a >= b for a, b in zip(sizes, sizes[1:]))  # larger eps, smaller sets
    with (tmp_path / "suboptimality.csv").open() as handle:
        runs = list(csv.DictReader(handle))
    for run in runs:
        v_star, lb = float(run["v_star"]), float(run["lower_bound"])
        pol, w_n, v_eps = float(run["policy_cost"]), float(run["w_n"]), float(run["v_eps"])
        tol = 1e-7 * v_star
        assert lb <= v_star + tol and v_star <= pol + tol and pol <= w_n + tol
        assert w_n <= v_eps + tol
        if float(run["eps"]) == 0.0:
            assert abs(v_eps - v_star) <= tol
    # the certificate check: every verified bound below the exact optimum (can come out either
    # way: the study computes it against V* in rationals and reports what it finds)
    cert = summary["certificates"]
    assert cert["instances"] == 4 and cert["invalid_bounds"] == 0
    with (tmp_path / "certificates.csv").open() as handle:
        checks = list(csv.DictReader(handle))
    assert len(checks) == 4
    for row in checks:
        assert row["valid"] == "True" and float(row["bound"]) <= float(row["v_star"]) * (1 + 1e-15)

    # the numbers in summary.json: pruned sets never hold more than the m^k matrices of the
    # unpruned recursion, a larger eps never keeps more, and V* of every instance is the
    # brute-force optimum over all m^N mode sequences (an independent solver)
    from hsiopt.dslqr.problem import random_problem
    from hsiopt.dslqr.solve import solve

    saved = json.loads((tmp_path / "summary.json").read_text())
    m = saved["modes"]
    bound = [m ** k for k in range(horizon + 1)]
    assert saved["mean_set_sizes"]["exact"] == bound
    for run, sizes in saved["max_set_sizes"].items():
        assert len(sizes) == horizon + 1 and all(1 <= s <= b for s, b in zip(sizes, bound)), run
    additive = sorted((float(k.split("_eps_")[1]), v) for k, v in saved["mean_set_sizes"].items()
                      if k.startswith("additive"))
    for (_, small), (_, large) in zip(additive, additive[1:]):
        assert all(a >= b for a, b in zip(small, large))
    for inst in saved["per_instance"]:
        problem = random_problem(n_states=3, n_modes=m, horizon=horizon, seed=inst["seed"])
        assert inst["v_star"] == pytest.approx(solve(problem, "brute").value, rel=1e-9)


def test_instances_puts_each_run_back_with_its_instance():
    """One task per pruned run: the reassembled result equals solving each run directly."""
    from hsiopt.dslqr.problem import random_problem
    from hsiopt.dslqr.solve import solve

    runs = [("additive", 0.0), ("additive", 0.5), ("relative", 0.05)]
    solved = dslqr_pruning.instances([3, 4], horizon=3, runs=runs)
    assert [inst["seed"] for inst in solved] == [3, 4]
    for inst in solved:
        problem = random_problem(n_states=3, n_modes=3, horizon=3, seed=inst["seed"])
        assert inst["v_star"] == pytest.approx(solve(problem, "exact").value, rel=1e-12)
        assert len(inst["runs"]) == len(runs)
        for (rule, eps), run in zip(runs, inst["runs"]):
            direct = solve(problem, "pruned", eps=eps, relative=(rule == "relative"))
            assert run["value"] == pytest.approx(direct.value, rel=1e-12)
            assert run["set_sizes"] == list(direct.set_sizes)
