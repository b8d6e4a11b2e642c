#!/usr/bin/env python3
"""LMI (4-13) (T-S observer design) through CVXPY + Clarabel, for the Rust bench
`design/benches/ts_design.rs`.

    cvxpy_4_13.py --data <json> (--gamma G | --minimize-gamma) [--margin m] [--no-scale]
                  [--repeat N]
    cvxpy_4_13.py --model <toml> ...   # asks the Rust bench to export the data first

The data file is written by the Rust bench (`--export-only`): the augmented matrices, T, H,
F, G, B_M Q of the crate's own `Augmented` / `DecouplingBasis` / `FixedGains`, the state
scaling t of `balancing_scale`, and the margins, so that nothing is re-derived here.

The LMI is the one `solve_once` (design/src/lmis/observer.rs) builds for (4-13), per rule i:

    [ Lam_i + 2aP   PT Bd2_i   -Y_i Dd   -PH Dd ]
    [ *             -g2 I       0         0     ]  <= -margin*(1+backoff) I   (after congruence)
    [ *             *          -g2 I      0     ]
    [ *             *           *        -g2 I  ]
    Lam_i = I + he(PT A_i - Y_i C),   P >= margin*(1+backoff) I               (after congruence)

with PT = P T, PH = P H (N = 0), or PT = P F - Z G C, PH = P (B_M Q) + Z G (N free), and g2 = G^2
fixed or minimised. Scaling (as the Rust code): P = D P~ D, Y_i = D Y~_i, Z = D Z~ with
D = diag(1/t); each LMI is imposed on diag(t, 1, ..., 1) F diag(t, 1, ..., 1), P > 0 on
diag(t) P diag(t). With --no-scale, t = 1 (the margins then apply to F itself).

Prints one JSON line: status, gamma, build/compile/solve/wall seconds, and an independent
numpy check (eigenvalues of every LMI rebuilt from the returned values).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np


def load_data(args: argparse.Namespace) -> dict:
    if args.data:
        with open(args.data, encoding="utf-8") as f:
            return json.load(f)
    # --model: the Rust bench exports the data (same code path as the bench itself).
    import tomli

    with open(args.model, "rb") as f:
        model = tomli.load(f)
    fd, path = tempfile.mkstemp(suffix=".json")
    os.close(fd)
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
    cmd = ["cargo", "bench", "-q", "-p", "fdid-design", "--bench", "ts_design", "--",
           os.path.abspath(args.model), "--export-only", path]
    if args.h_star:
        cmd.append("--h-star")
    subprocess.run(cmd, cwd=root, check=True, stdout=subprocess.DEVNULL)
    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    os.unlink(path)
    rules = len(model.get("ts_fuzzy", {}).get("rule", [])) or 1
    if rules != data["rules"]:
        sys.exit(f"{args.model}: {rules} rules in the file, {data['rules']} in the export")
    return data


def arr(x) -> np.ndarray:
    a = np.array(x, dtype=float)
    return a.reshape(len(x), -1) if a.ndim < 2 else a


def build(d: dict, gamma: float | None, margin: float, scale: bool):
    """The cvxpy problem; returns (problem, variables, pieces for the check)."""
    import cvxpy as cp

    nb, p = d["n_bar"], d["p"]
    c = arr(d["c_bar"])
    dd = arr(d["d_d"]) if d["d_d"] else np.zeros((p, 0))
    a_bars = [arr(a) for a in d["a_bar"]]
    bd2s = [arr(b) if b and len(b[0]) else np.zeros((nb, 0)) for b in d["b_d2_bar"]]
    l_d2 = bd2s[0].shape[1]
    s = dd.shape[1]
    t = np.array(d["scale"], dtype=float) if (scale and d["scale"]) else np.ones(nb)
    dinv = np.diag(1.0 / t)
    imposed = margin * (1.0 + d["margin_backoff"])
    alpha = d.get("decay_rate") or 0.0

    p_t = cp.Variable((nb, nb), symmetric=True, name="P~")
    y_t = [cp.Variable((nb, p), name=f"Y~_{i + 1}") for i in range(len(a_bars))]
    # Z = P·N' with N = N'·Uᵀ: "g" holds Uᵀ (r×p), G = U·Uᵀ (see the Rust export).
    z_t = cp.Variable((nb, arr(d["g"]).shape[0]), name="Z~") if d["free_n"] else None
    g2 = cp.Variable(name="gamma2") if gamma is None else None
    P = dinv @ p_t @ dinv
    Y = [dinv @ y for y in y_t]
    if z_t is not None:
        Z = dinv @ z_t
        g = arr(d["g"])
        PT = P @ arr(d["f"]) - Z @ (g @ c)
        PH = P @ arr(d["h_particular"]) + Z @ g
    else:
        PT = P @ arr(d["t_mat"])
        PH = P @ arr(d["h_mat"])

    def neg_gamma(k):
        return -g2 * np.eye(k) if g2 is not None else -(gamma * gamma) * np.eye(k)

    cons = []
    for a, bd2, y in zip(a_bars, bd2s, Y):
        pr = PT @ a - y @ c
        lam = pr + pr.T + np.eye(nb)
        if alpha > 0:
            lam = lam + 2 * alpha * P
        cols = [lam]
        diag = []
        if l_d2 > 0:
            cols.append(PT @ bd2)
            diag.append(neg_gamma(l_d2))
        if s > 0:
            cols.append(-(y @ dd))
            diag.append(neg_gamma(s))
            cols.append(-(PH @ dd))
            diag.append(neg_gamma(s))
        sizes = [nb] + [m.shape[0] for m in diag]
        rows = [cols]
        for j, dj in enumerate(diag):
            row = [cols[j + 1].T]
            for k in range(len(diag)):
                row.append(dj if k == j else np.zeros((sizes[j + 1], sizes[k + 1])))
            rows.append(row)
        m = cp.bmat(rows)
        sc = np.diag(np.concatenate([t, np.ones(sum(sizes) - nb)]))
        ms = sc @ m @ sc
        ms = (ms + ms.T) / 2
        cons.append(ms << -imposed * np.eye(sum(sizes)))
    cons.append(p_t >> imposed * np.eye(nb))
    obj = cp.Minimize(g2) if g2 is not None else cp.Minimize(0)
    prob = cp.Problem(obj, cons)
    return prob, (p_t, y_t, z_t, g2, t, l_d2, s)


def check(d: dict, vars_, gamma: float | None, margin: float) -> dict:
    """Independent numpy check at the returned values."""
    p_t, y_t, z_t, g2, t, l_d2, s = vars_
    if p_t.value is None:
        return {"verified": False, "failure": "no solution values"}
    nb = d["n_bar"]
    c = arr(d["c_bar"])
    dd = arr(d["d_d"]) if d["d_d"] else np.zeros((d["p"], 0))
    dinv = np.diag(1.0 / t)
    P = dinv @ p_t.value @ dinv
    Y = [dinv @ y.value for y in y_t]
    if z_t is not None:
        Z = dinv @ z_t.value
        g = arr(d["g"])
        PT = P @ arr(d["f"]) - Z @ (g @ c)
        PH = P @ arr(d["h_particular"]) + Z @ g
        N = np.linalg.solve(P, Z)
        H = arr(d["h_particular"]) + N @ g
    else:
        PT = P @ arr(d["t_mat"])
        PH = P @ arr(d["h_mat"])
        H = arr(d["h_mat"])
    Tm = np.eye(nb) - H @ c
    gam2 = float(g2.value) if g2 is not None else gamma * gamma
    alpha = d.get("decay_rate") or 0.0
    required = margin * (1.0 - d["verify_margin_rel"])
    worst, worst_unscaled, max_re = -np.inf, -np.inf, -np.inf
    for a, bd2, y in zip([arr(a) for a in d["a_bar"]],
                         [arr(b) if b and len(b[0]) else np.zeros((nb, 0)) for b in d["b_d2_bar"]],
                         Y):
        pr = PT @ a - y @ c
        k = nb + l_d2 + 2 * s
        m = np.zeros((k, k))
        m[:nb, :nb] = pr + pr.T + np.eye(nb) + 2 * alpha * P
        off = [PT @ bd2] if l_d2 else []
        if s:
            off += [-(y @ dd), -(PH @ dd)]
        j = nb
        for blk in off:
            w = blk.shape[1]
            m[:nb, j:j + w] = blk
            m[j:j + w, :nb] = blk.T
            m[j:j + w, j:j + w] = -gam2 * np.eye(w)
            j += w
        sc = np.concatenate([t, np.ones(k - nb)])
        ms = sc[:, None] * m * sc[None, :]
        worst = max(worst, float(np.linalg.eigvalsh((ms + ms.T) / 2).max()))
        worst_unscaled = max(worst_unscaled, float(np.linalg.eigvalsh((m + m.T) / 2).max()))
        k1 = np.linalg.solve(P, y)
        r = Tm @ a - k1 @ c
        max_re = max(max_re, float(np.linalg.eigvals(r).real.max()))
    p_scaled = t[:, None] * P * t[None, :]
    p_min = float(np.linalg.eigvalsh((p_scaled + p_scaled.T) / 2).min())
    failures = []
    if not worst <= -required:
        failures.append(f"LMI worst eigenvalue {worst:.3e} > -{required:.3e}")
    if not p_min >= required:
        failures.append(f"P min eigenvalue {p_min:.3e} < {required:.3e}")
    if not max_re < 0:
        failures.append(f"R_i not Hurwitz (max Re {max_re:.3e})")
    if alpha > 0 and not max_re < -alpha * (1 - 1e-6):
        failures.append(f"max Re lambda(R_i) {max_re:.3e} not below -alpha")
    return {
        "verified": not failures,
        "failure": "; ".join(failures),
        "worst_eigenvalue": worst,
        "worst_eigenvalue_unscaled": worst_unscaled,
        "p_min_eigenvalue_scaled": p_min,
        "max_re_r": max_re,
        "gamma_checked": float(np.sqrt(max(gam2, 0.0))),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", help="JSON written by the Rust bench (--export-only)")
    src.add_argument("--model", help="model TOML (the Rust bench exports its data)")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--gamma", type=float)
    g.add_argument("--minimize-gamma", action="store_true")
    ap.add_argument("--margin", type=float, help="override the data's margin")
    ap.add_argument("--no-scale", action="store_true", help="solve unscaled")
    ap.add_argument("--h-star", action="store_true", help="with --model: N = 0")
    ap.add_argument("--repeat", type=int, default=1, help="runs; median wall time")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()

    import cvxpy as cp

    d = load_data(args)
    margin = args.margin if args.margin is not None else d["margin"]
    gamma = None if args.minimize_gamma else args.gamma
    cl = d.get("clarabel", {})
    opts = {k: cl[k] for k in ("max_iter", "tol_gap_abs", "tol_gap_rel", "tol_feas") if k in cl}
    runs = []
    for _ in range(max(1, args.repeat)):
        t0 = time.perf_counter()
        prob, vars_ = build(d, gamma, margin, not args.no_scale)
        t1 = time.perf_counter()
        status, err = None, ""
        try:
            prob.solve(solver=cp.CLARABEL, verbose=args.verbose, **opts)
            status = prob.status
        except cp.error.SolverError as e:
            status, err = "solver_error", str(e).splitlines()[0] if str(e) else "SolverError"
        t2 = time.perf_counter()
        stats = prob.solver_stats
        solve_s = getattr(stats, "solve_time", None) if stats is not None else None
        compile_s = getattr(prob, "compilation_time", None)
        runs.append({
            "build_s": t1 - t0,
            "compile_s": compile_s,
            "solve_s": solve_s,
            "solve_call_s": t2 - t1,
            "wall_s": t2 - t0,
            "status": status,
            "error": err,
            "iterations": getattr(stats, "num_iters", None) if stats is not None else None,
            "vars": vars_,
        })
    med = statistics.median(r["wall_s"] for r in runs)
    last = runs[-1]
    p_t, y_t, z_t, g2 = last["vars"][:4]
    out = {
        "tool": "cvxpy+clarabel",
        "cvxpy": cp.__version__,
        "scaled": (not args.no_scale) and bool(d["scale"]),
        "status": last["status"],
        "gamma": (float(np.sqrt(max(g2.value, 0.0))) if g2 is not None and g2.value is not None
                  else gamma),
        "iterations": last["iterations"],
        "build_s": last["build_s"],
        "compile_s": last["compile_s"],
        "solve_s": last["solve_s"],
        "wall_s": med,
        "runs": len(runs),
    }
    if last["status"] in ("optimal", "optimal_inaccurate"):
        out.update(check(d, last["vars"], gamma, margin))
    else:
        out.update({"verified": False, "failure": last["error"] or "no solution",
                    "worst_eigenvalue": None})
    if last["status"] == "optimal_inaccurate":
        out["verified_note"] = "solver says inaccurate; 'verified' is numpy's verdict"
    print(json.dumps(out))


if __name__ == "__main__":
    main()
