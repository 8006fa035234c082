"""How much algebraic-redundancy pruning shrinks the switched Riccati sets, and what it costs.

On random switched LQR instances (3 states, 3 modes, 1 input, open-loop unstable modes with
spectral radius 1.2, ``Q_f = I``; :func:`hsiopt.dslqr.problem.random_problem`) this study computes

* the exact switched Riccati sets (``|H_k| = 3^k`` unless matrices coincide),
* the pruned sets for several eps, additive (``P + eps I``) and relative (``(1 + eps) P``),
  eps = 0 being the redundancy-free set with the same value function,

and for every run the relaxed value ``V^eps``, the pruned policy's true cost ``J^pi``, the
optimum ``V*`` (exact method) and the certified lower bound (Bellman SDP and its prefix
tightening; with N <= 6 and 3 modes the prefix covers the whole horizon, so it equals ``V*``).

Files written into ``out_dir``:

* ``set_sizes.png`` + ``set_sizes.csv`` -- ``|H_k|`` vs ``k`` (mean over instances, log scale);
* ``suboptimality.png`` + ``suboptimality.csv`` -- ``(V^eps - V*)/V*`` and ``(J^pi - V*)/V*`` vs
  eps (mean and max over instances), plus run time vs eps;
* ``certificates.png`` + ``certificates.csv`` -- the a posteriori check of the Bellman-SDP lower
  bound (issue 14) on badly scaled problems (:func:`hsiopt.dslqr.problem.ill_conditioned_problem`:
  3 states, 2 modes, N = 6, cost eigenvalues over 8 decades; our family, not the paper's):
  the solver's raw value and the verified bound against ``V*`` computed in exact rationals,
  and the time of the check against the time of the SDP (:func:`certificate_check`);
* ``summary.json`` -- the returned summary (format version 1).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from hsiopt.io import save_figure_atomic, write_text_atomic
from studies._runner import write_csv

FORMAT_VERSION = 1


def certificate_check(seeds, decades: float = 8.0, horizon: int = 6, scheduler=None) -> list[dict]:
    """Verified Bellman-SDP bounds against the exact optimum on badly scaled problems.

    For each seed: :func:`hsiopt.dslqr.problem.ill_conditioned_problem` (3 states, 2 modes),
    ``V*`` in exact rationals (:func:`hsiopt.dslqr.riccati.optimum_exact`), and
    :func:`hsiopt.dslqr.certificates.bellman_certificate`. A bound is *valid* if it is at most
    ``V*`` exactly (no tolerance).

    Returns
    -------
    list of dict
        Per instance: ``seed``, ``v_star``, ``raw`` (the solver's value, unverified), ``bound``,
        ``raw_above_v_star``, ``valid``, ``status``, ``repair_relative``, ``max_violation``
        (relative, at the solver's answer), ``exact_steps``, ``fallback`` (the trivial bound 0 was
        used), ``attempts``, ``sdp_seconds``, ``verify_seconds``.

    The seeds run through :func:`hsiopt.sweep.map_tasks` on ``scheduler`` (``None``: here), one
    task per seed (:func:`certificate_point`).
    """
    from hsiopt.sweep.engine import map_tasks

    return map_tasks(certificate_point, [int(s) for s in seeds], scheduler, shared=(decades, horizon))


def certificate_point(decades: float, horizon: int, seed: int) -> dict:
    """One row of :func:`certificate_check` (a pure function of its arguments but the times)."""
    from fractions import Fraction

    from hsiopt.dslqr.certificates import bellman_certificate
    from hsiopt.dslqr.problem import ill_conditioned_problem
    from hsiopt.dslqr.riccati import optimum_exact

    problem = ill_conditioned_problem(decades=decades, horizon=horizon, seed=seed)
    v_star, _ = optimum_exact(problem)
    cert = bellman_certificate(problem)
    raw = cert.raw_value
    return {
        "seed": seed, "v_star": float(v_star), "raw": raw, "bound": cert.bound,
        "raw_above_v_star": bool(raw is not None and Fraction(raw) > v_star),
        "valid": bool(Fraction(cert.bound) <= v_star), "status": cert.status,
        "repair_relative": cert.repair_relative, "max_violation": cert.max_violation,
        "exact_steps": cert.exact_steps, "fallback": cert.fallback is not None,
        "attempts": cert.attempts,
        "sdp_seconds": cert.sdp_seconds,
        "verify_seconds": cert.verify_seconds,
    }


def instance_point(horizon: int, item: tuple) -> dict:
    """One task of the study's instances: the exact solution of an instance, or one pruned run.

    ``item`` is ``(instance_seed, None)`` for the exact solution and its certified lower bound, or
    ``(instance_seed, (rule, eps))`` for one pruned run (``rule`` ``"additive"`` or
    ``"relative"``). A pure function of its arguments (the instance is
    ``random_problem(..., seed=instance_seed)``) but for the ``seconds``, which are measured where
    the task runs. One task per run, not per instance, so that a cluster's workers share an
    instance whose eps = 0 run alone takes most of the study's time (:func:`main` puts the
    parts back together).
    """
    from hsiopt.dslqr.problem import random_problem
    from hsiopt.dslqr.solve import solve

    instance_seed, run = item
    problem = random_problem(n_states=3, n_modes=3, horizon=horizon, seed=instance_seed)
    if run is None:
        from hsiopt.dslqr.certificates import certified_lower_bound

        exact = solve(problem, "exact")
        bound = certified_lower_bound(problem, exact.states)
        return {"seed": instance_seed, "v_star": exact.value, "lower_bound": bound["lower_bound"],
                "lower_bound_sdp": bound["sdp_bound"],
                "lower_bound_prefix_steps": bound["prefix_steps"],
                "exact_modes": exact.modes.tolist(), "exact_seconds": exact.seconds,
                "exact_set_sizes": list(exact.set_sizes)}
    rule, eps = run
    start = time.perf_counter()
    sol = solve(problem, "pruned", eps=eps, relative=(rule == "relative"))
    return {"set_sizes": list(sol.set_sizes), "value": sol.value, "policy_cost": sol.policy_cost,
            "w_n": sol.w_n, "seconds": time.perf_counter() - start}


def instances(seeds, horizon: int, runs: list, scheduler=None) -> list[dict]:
    """The exact solution and every pruned run of each instance, one task each.

    Returns, per seed, :func:`instance_point`'s exact part with ``runs``: the pruned runs' results
    in the order of ``runs``. The tasks run through :func:`hsiopt.sweep.map_tasks` on
    ``scheduler`` (``None``: here).
    """
    from hsiopt.sweep.engine import map_tasks

    seeds = [int(s) for s in seeds]
    items = [(s, None) for s in seeds] + [(s, run) for s in seeds for run in runs]
    parts = iter(map_tasks(instance_point, items, scheduler, shared=(horizon,)))
    out = [next(parts) for _ in seeds]
    for inst in out:
        inst["runs"] = [next(parts) for _ in runs]
    return out


def _plot_certificates(rows, path, save) -> None:
    """Figure 3: raw vs verified bound relative to V*, and the verification's cost."""
    import matplotlib.pyplot as plt

    order = np.argsort([(r["raw"] - r["v_star"]) / r["v_star"] for r in rows])
    raw = np.array([(rows[j]["raw"] - rows[j]["v_star"]) / rows[j]["v_star"] for j in order])
    ver = np.array([(rows[j]["bound"] - rows[j]["v_star"]) / rows[j]["v_star"] for j in order])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    x = np.arange(len(rows))
    ax1.plot(x, raw, "x", color="tab:red", label="solver's raw value (unverified)")
    ax1.plot(x, ver, "o", mfc="none", color="tab:blue", label="verified bound (reported)")
    ax1.axhline(0.0, color="k", lw=0.8)
    ax1.set_yscale("symlog", linthresh=1e-12)
    ticks = [10.0**e for e in (-10, -7, -4, -1)]
    ax1.set_yticks([-t for t in ticks[::-1]] + [0.0] + ticks)
    ax1.yaxis.set_minor_locator(plt.NullLocator())
    ax1.set_xlabel("instance (sorted by the raw value)")
    ax1.set_ylabel("(value - V*) / V*   [> 0: not a lower bound]")
    above = sum(r["raw_above_v_star"] for r in rows)
    invalid = sum(not r["valid"] for r in rows)
    ax1.set_title(f"raw above V*: {above} of {len(rows)};  verified above V*: {invalid}",
                  fontsize=10)
    ax1.grid(True, which="major", alpha=0.3)
    ax1.legend(fontsize=8, loc="upper left")
    sdp = np.array([r["sdp_seconds"] for r in rows])
    check = np.array([r["verify_seconds"] for r in rows])
    ax2.loglog(sdp, check, "o", mfc="none", color="tab:green")
    lims = [min(sdp.min(), check.min()) / 2, sdp.max() * 2]
    ax2.loglog(lims, [0.1 * v for v in lims], "k:", label="10 % of the SDP time")
    ax2.set_xlabel("SDP build + solve time (s)")
    ax2.set_ylabel("verification + repair time (s)")
    ratio = check.sum() / sdp.sum()
    ax2.set_title(f"check / SDP time: {100 * ratio:.1f} % overall (shared machine)", fontsize=10)
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(fontsize=8)
    fig.suptitle("Bellman-inequality SDP lower bound (DESIGN.md) checked a posteriori (ours, "
                 "issue 14); badly scaled family and exact-rational V* ours", fontsize=9)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)


def main(out_dir, seed: int = 0, quick: bool = False, scheduler=None) -> dict:
    """Run the study and return a JSON-able summary.

    Parameters
    ----------
    out_dir : path-like
        Directory for the figures and tables (created if missing).
    seed : int
        Seed of the random instances (instance ``j`` uses ``seed + j``).
    quick : bool
        2 instances, N = 4, fewer eps (seconds instead of minutes).
    scheduler : optional
        Where the instances and the certificate checks run (:func:`hsiopt.sweep.map_tasks`:
        ``None`` here, ``"local"``, a Dask scheduler's address or a ``Client``); only the
        ``seconds`` depend on it.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    from hsiopt.sweep.engine import dask_client

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if quick:
        n_instances, horizon = 2, 4
        additive = [0.0, 0.05, 0.5]
        relative = [0.05]
    else:
        n_instances, horizon = 5, 6
        additive = [0.0, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0]
        relative = [0.003, 0.01, 0.03, 0.1, 0.3]
    runs = [("additive", e) for e in additive] + [("relative", e) for e in relative]

    sizes_rows, sub_rows, per_instance = [], [], []
    exact_sizes = np.zeros((n_instances, horizon + 1))
    run_sizes = {run: np.zeros((n_instances, horizon + 1)) for run in runs}
    sub_value = {run: np.zeros(n_instances) for run in runs}
    sub_policy = {run: np.zeros(n_instances) for run in runs}
    seconds = {run: np.zeros(n_instances) for run in runs}
    with dask_client(scheduler) as client:  # one cluster for both grids
        solved = instances([seed + j for j in range(n_instances)], horizon, runs, scheduler=client)
        # figure 3's numbers: certificates checked against exact V* (held-out seeds 1000 + seed + j)
        checks = certificate_check(range(1000 + seed, 1000 + seed + (4 if quick else 40)),
                                   scheduler=client)
    for j, inst in enumerate(solved):
        v_star, lb = inst["v_star"], inst["lower_bound"]
        exact_sizes[j] = inst["exact_set_sizes"]
        per_instance.append({k: inst[k] for k in ("seed", "v_star", "lower_bound", "lower_bound_sdp",
                                                   "lower_bound_prefix_steps", "exact_modes",
                                                   "exact_seconds")})
        for run, sol in zip(runs, inst["runs"]):
            rule, eps = run
            seconds[run][j] = sol["seconds"]
            run_sizes[run][j] = sol["set_sizes"]
            sub_value[run][j] = (sol["value"] - v_star) / v_star
            sub_policy[run][j] = (sol["policy_cost"] - v_star) / v_star
            sub_rows.append([seed + j, rule, eps, v_star, lb, sol["value"], sol["policy_cost"],
                             sol["w_n"], sub_value[run][j], sub_policy[run][j],
                             sol["set_sizes"][-1], seconds[run][j]])
    for k in range(horizon + 1):
        row = [k, float(exact_sizes[:, k].mean())]
        row += [float(run_sizes[run][:, k].mean()) for run in runs]
        sizes_rows.append(row)
    size_header = ["k", "exact"] + [f"{rule}_eps_{eps:g}" for rule, eps in runs]
    write_csv(out / "set_sizes.csv", size_header, sizes_rows)
    write_csv(out / "suboptimality.csv",
               ["seed", "rule", "eps", "v_star", "lower_bound", "v_eps", "policy_cost", "w_n",
                "rel_subopt_value", "rel_subopt_policy", "final_set_size", "seconds"], sub_rows)

    # figure 1: set sizes
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ks = np.arange(horizon + 1)
    ax.semilogy(ks, exact_sizes.mean(axis=0), "k-o", label="exact (no pruning)")
    cmap = plt.get_cmap("viridis")
    for idx, eps in enumerate(additive):
        ax.semilogy(ks, run_sizes[("additive", eps)].mean(axis=0), "-s", ms=4,
                    color=cmap(idx / max(1, len(additive) - 1)),
                    label=("eps = 0 (redundancy-free)" if eps == 0 else f"additive eps = {eps:g}"))
    for eps in relative:
        ax.semilogy(ks, run_sizes[("relative", eps)].mean(axis=0), "--^", ms=4, color="tab:red",
                    alpha=0.4 + 0.6 * (relative.index(eps) + 1) / len(relative),
                    label=f"relative eps = {eps:g}")
    ax.set_xlabel("steps to go k")
    ax.set_ylabel("|H_k| (mean over instances)")
    ax.set_title(f"Switched Riccati set sizes, 3 states, 3 modes, {n_instances} random instances\n"
                 "(pruning rule: Zhang-Hu-Abate via DESIGN.md; instances and eps grid ours)",
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    save_figure_atomic(fig, out / "set_sizes.png", dpi=130)
    plt.close(fig)

    # figure 2: suboptimality and time vs eps
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    floor = 1e-12
    colors = {"additive": "tab:blue", "relative": "tab:red"}
    for rule, marker in (("additive", "o"), ("relative", "^")):
        eps_list = [e for r, e in runs if r == rule and e > 0]
        if not eps_list:
            continue
        val = [max(floor, float(sub_value[(rule, e)].mean())) for e in eps_list]
        pol = [max(floor, float(sub_policy[(rule, e)].mean())) for e in eps_list]
        color = colors[rule]
        ax1.loglog(eps_list, val, "-" + marker, color=color, label=f"{rule}: (V^eps - V*)/V*")
        ax1.loglog(eps_list, pol, "--" + marker, color=color, mfc="white",
                   label=f"{rule}: (J^pi - V*)/V*")
        ax2.loglog(eps_list, [float(seconds[(rule, e)].mean()) for e in eps_list], "-" + marker,
                   color=color, label=rule)
    for axis in (ax1, ax2):
        axis.xaxis.set_minor_formatter(NullFormatter())
        axis.yaxis.set_minor_formatter(NullFormatter())
    if 0.0 in additive:
        ax2.axhline(float(seconds[("additive", 0.0)].mean()), color="k", ls=":",
                    label="eps = 0")
    ax1.set_xlabel("eps")
    ax1.set_ylabel(f"relative suboptimality (mean; floor {floor:g})")
    ax1.set_title("Cost of the relaxation (eps rules: Zhang-Hu-Abate; instances ours)",
                  fontsize=10)
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=7)
    ax2.set_xlabel("eps")
    ax2.set_ylabel("pruned solve time (s, mean)")
    ax2.set_title("Run time")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    save_figure_atomic(fig, out / "suboptimality.png", dpi=130)
    plt.close(fig)

    # figure 3: certificates checked against exact V* (computed above)
    write_csv(out / "certificates.csv", list(checks[0]), [list(r.values()) for r in checks])
    _plot_certificates(checks, out / "certificates.png",
                       lambda fig, path: fig.savefig(path, dpi=130))

    summary = {
        "format_version": FORMAT_VERSION,
        "study": "dslqr_pruning",
        "seed": seed,
        "quick": quick,
        "instances": n_instances,
        "horizon": horizon,
        "per_instance": per_instance,
        "modes": 3,
        "mean_set_sizes": {"exact": exact_sizes.mean(axis=0).tolist(),
                           **{f"{r}_eps_{e:g}": run_sizes[(r, e)].mean(axis=0).tolist()
                              for r, e in runs}},
        "max_set_sizes": {f"{r}_eps_{e:g}": run_sizes[(r, e)].max(axis=0).astype(int).tolist()
                          for r, e in runs},
        "final_set_size_exact": float(exact_sizes[:, -1].mean()),
        "final_set_size": {f"{r}_eps_{e:g}": float(run_sizes[(r, e)][:, -1].mean())
                           for r, e in runs},
        "max_rel_subopt_value": {f"{r}_eps_{e:g}": float(sub_value[(r, e)].max())
                                 for r, e in runs},
        "max_rel_subopt_policy": {f"{r}_eps_{e:g}": float(sub_policy[(r, e)].max())
                                  for r, e in runs},
        "mean_seconds": {f"{r}_eps_{e:g}": float(seconds[(r, e)].mean()) for r, e in runs},
        "lb_fraction_of_v_star": [p["lower_bound"] / p["v_star"] for p in per_instance],
        "sdp_lb_fraction_of_v_star": [p["lower_bound_sdp"] / p["v_star"] for p in per_instance],
        "certificates": {
            "instances": len(checks),
            "raw_above_v_star": sum(r["raw_above_v_star"] for r in checks),
            "invalid_bounds": sum(not r["valid"] for r in checks),
            "max_repair_relative_accurate": max(
                [r["repair_relative"] for r in checks if r["max_violation"] <= 1e-8],
                default=None),
            "verify_over_sdp_time": sum(r["verify_seconds"] for r in checks)
            / sum(r["sdp_seconds"] for r in checks),
        },
    }
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


if __name__ == "__main__":
    from studies._runner import run_module_main

    run_module_main(main, "dslqr_pruning")
