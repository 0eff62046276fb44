"""Fitting the prototype's uncertain parameters to the thesis's measurements.

Data: Table 3-3's experimental mean tank pressure rise per event (``data/table_3_3.csv``),
one experiment per row with its own supply pressure and L2.  Residuals are relative,
``(Sim - Exp) / Exp``, matching the thesis's error measure up to the reference; the sigmas are
weights (the scale is estimated from the residuals, ``sigma_known=False``).

Parameters the thesis itself calls uncertain, each with physical bounds:

* ``b`` — the effective ball damping, "tuned" to 0.26 N s/m (III.C): [0, 2] N s/m;
* ``A_leak`` — the leak's effective area around the ball (eq 24 with a gap "estimated"):
  [0.1, 20] mm^2 (20 mm^2 ~ a 0.33 mm radial gap);
* ``e_ceiling`` — the ball/ceiling restitution, never measured: [0.05, 1];
* ``A_inlet`` — the effective area of the inlet valve, "approximated using given manufacturer
  data (... flow coefficients)" (III, parameter sources): App. B takes 0.88 of the Bimba valve's
  7 mm^2 orifice; bounded by [1, 7] mm^2, the orifice itself being the most it can pass;
* ``A_cv_max`` — the check valve's maximum effective area, 6.5 mm^2 from its C_v (App. B), on a
  valve "modified to minimize dead volume" (III.A): [0.5, 11.82] mm^2, the upper bound the
  seat's own cross-section pi r_cv^2 (Table 3-2's A_cscv).
"""
from __future__ import annotations

import time

import numpy as np

from pbc_bond import Model
from pbc_bond.cache import compiled
from pbc_bond.errors import SolverError
from pbc_bond.fit import Experiment, FitResult, Measurement, fit, residual_function
from pbc_bond.units import psig_to_pa

from . import pbc_prototype as pp
from .thesis_data import table_3_3

BOUNDS = {"b": (0.0, 2.0), "A_leak": (0.1e-6, 20e-6), "e_ceiling": (0.05, 1.0), "A_inlet": (1e-6, 7e-6),
          "A_cv_max": (0.5e-6, 11.82e-6)}
START = {"b": 0.26, "A_leak": None, "e_ceiling": None, "A_inlet": None, "A_cv_max": None}  # None: the model's default
ROWS = ("recommended", "all80", "all")
T_EVENT = 0.4  # s, one reclamation event from rest (as pbc_prototype.run_event)
#: integrator step bound for fits and scans.  Without it, one 0.4 s integration at b = 0.23,
#: L2 = 104.1 mm ran out of steps (CV_TOO_MUCH_WORK between 0.3 and 0.4 s: the step grown in the
#: quiet settling phase).  With it, 135 of 135 scan runs pass, and 26 % faster.
MAX_STEP = 1e-3
#: scans integrate each event in 8 restarted segments of 50 ms (``residual_function(...,
#: segment=)``): one unbroken 0.4 s integration now and then runs into ~10^5 tiny steps late in
#: the settling phase and fails (CV_TOO_MUCH_WORK), e.g. at b = 0.25, A_inlet = 7 mm^2,
#: A_cv_max = 3.75 mm^2 on the 70 psig 91.6 mm row.  Measured on random grids: 3 failures in
#: ~4 200 integrations unbroken, none in ~6 000 in 50 ms segments, 2 in 3 600 in 100 ms ones.
#: Fits integrate unbroken (segments cost the b fit 10-15 %) and repeat the rare failed
#: evaluation in 50 ms segments (``fit(..., retry_segment=)``).
SEGMENT = 0.05


def fit_model(jit: bool = True) -> Model:
    """The prototype compiled once for fitting (JIT: forward sensitivities ~2.5x faster).

    Without a C compiler on the PATH the JIT is skipped (slower, same results)."""
    import shutil
    if not jit or shutil.which("gcc") is None:
        return pp.model()
    return compiled(("pbc_prototype", pp.PrototypeOptions(), "jit"), lambda: Model(pp.build(), jit=True))


def select_rows(rows: str):
    """The Table 3-3 rows a fit uses: ``recommended``, ``all80`` or ``all`` (:data:`ROWS`)."""
    if rows not in ROWS:
        raise ValueError(f"rows must be one of {ROWS}, not {rows!r}")
    out = []
    for r in table_3_3():
        if rows == "all" or (rows == "all80" and r.supply_psig == 80) or (rows == "recommended" and r.recommended):
            out.append(r)
    return out


def experiments(rows: str = "all80", rel_sigma: float = 0.05) -> list[Experiment]:
    """One experiment per Table 3-3 row: tank pressure rise (delta of ``tank.p``) over one event."""
    out = []
    for r in select_rows(rows):
        out.append(Experiment(f"{r.supply_psig:.0f}psig_L2_{r.L2_mm:.2f}mm",
                              pp.event_conditions(psig_to_pa(r.supply_psig), r.L2_mm * 1e-3), T_EVENT,
                              [Measurement("tank.p", r.dP_exp_kPa * 1e3, rel_sigma, "delta", relative=True)]))
    return out


def estimate_spec(model: Model, params=("b",)) -> dict:
    """``{parameter: (start, lower, upper)}`` for :func:`pbc_bond.fit.fit`: the model's values and :data:`BOUNDS`."""
    spec = {}
    defaults = dict(zip(model.dae.p_names, model.dae.p_default))
    for n in params:
        if n not in BOUNDS:
            raise ValueError(f"cannot fit '{n}': choose from {sorted(BOUNDS)} (the thesis's uncertain parameters)")
        s = START[n] if START[n] is not None else defaults[n]
        spec[n] = (s, *BOUNDS[n])
    return spec


def fit_prototype(params=("b",), rows: str = "all80", jit: bool = True, verbose: bool = False,
                  progress=None, max_wall_s: float | None = None) -> FitResult:
    """Fit ``params`` to the Table 3-3 experimental means of ``rows``.

    ``progress(iteration, values, objective, step_over_se)`` is called after each iteration;
    ``max_wall_s`` bounds IPOPT's wall time (the fit is then reported as not converged).
    """
    m = fit_model(jit)
    return fit(m, estimate_spec(m, params), experiments(rows), rtol=1e-7, atol=1e-7, verbose=verbose,
               progress=progress, max_step=MAX_STEP, retry_segment=SEGMENT, max_wall_s=max_wall_s)


def brute_force_scan(b_values: np.ndarray, rows: str = "all80", fixed: dict | None = None,
                     jit: bool = True) -> np.ndarray:
    """The fit's objective ``sum(r^2)/2`` at each ``b`` (other parameters at ``fixed``/defaults).

    The same residual function :func:`fit` minimises, mapped over the grid on 2 threads.
    """
    m = fit_model(jit)
    names = ["b", *sorted(fixed or {})]
    R, _, _ = residual_function(m, names, experiments(rows), max_step=MAX_STEP, segment=SEGMENT)
    grid = np.vstack([np.asarray(b_values, float)] + [np.full(len(b_values), fixed[k]) for k in sorted(fixed or {})])
    try:
        res = np.array(R.map(grid.shape[1], "thread", 2)(grid))
    except RuntimeError:
        for j in range(grid.shape[1]):  # name the grid point whose integration failed
            try:
                R(grid[:, j])
            except RuntimeError as exc:
                raise SolverError(f"brute_force_scan: the event simulations failed at "
                                  f"{dict(zip(names, grid[:, j].tolist()))} (rows {rows!r}; casadi "
                                  "printed the integrator's reason above); a smaller MAX_STEP or SEGMENT "
                                  "or a narrower grid may help") from exc
        raise
    return 0.5 * np.sum(res**2, axis=0)


def errors_after_fit(estimate: dict) -> dict:
    """Mean ``|(Exp - Sim)/Sim|`` (thesis definition), recommended and all rows, at the estimate."""
    from .table33 import run_table, summary
    b = estimate.get("b", 0.26)
    extra = {k: v for k, v in estimate.items() if k != "b"}
    results = run_table(b, extra=extra or None)
    return summary(results, b)["mean_abs_err_vs_exp_pct"]


def fit_report(params=("b",), rows: str = "all80", jit: bool = True, progress=None,
               plot: str | None = None, max_wall_s: float | None = None) -> dict:
    """What ``pbc-bond fit --json`` prints (and, with ``plot``, :func:`fit_figure` to that file)."""
    t0 = time.perf_counter()
    res = fit_prototype(params, rows, jit, progress=progress, max_wall_s=max_wall_s)
    wall = time.perf_counter() - t0
    if plot and len(res.model_values):
        fit_figure(res, rows, path=plot)
    est = dict(zip(res.names, res.estimate.tolist()))
    # a fit that failed before its statistics (an integrator failure inside IPOPT) has none:
    # report null intervals and errors, and the reason in "status", not a crash
    have_stats = res.ci95 is not None and len(res.ci95) == len(res.names)
    out = {"params": res.names, "estimate": est, "status": res.status, "success": res.success,
           "iterations": res.iterations, "wall_s": wall, "rows": rows,
           "std_error": {n: (float(res.std_error[i]) if have_stats else None) for i, n in enumerate(res.names)},
           "ci95_all": {n: (res.ci95[i].tolist() if have_stats else None) for i, n in enumerate(res.names)},
           "correlation": res.correlation.tolist() if have_stats else None}
    if "b" in est:
        out["b"] = est["b"]
        out["ci95"] = out["ci95_all"]["b"]
    # (null errors for a failed fit: the keys stay, the numbers would describe no fit)
    out["mean_abs_err_vs_exp_pct"] = errors_after_fit(est) if res.success else {"recommended": None, "all": None}
    return out


def fit_figure(res: FitResult, rows: str = "all80", scan: tuple[np.ndarray, np.ndarray] | None = None,
               path: str | None = None):
    """Data vs fitted model per Table 3-3 row, the residuals, and (optionally) the objective scan.

    ``res.model_values`` are the model's tank pressure rises at the estimate (Pa), ``res.data``
    the measured means; the 80 psig rows also show the min-max of the six trials.
    """
    from pbc_bond.plotting import panels, save
    from .thesis_data import exp_trials_80psig
    sel = select_rows(rows)
    L2 = np.array([r.L2_mm for r in sel])
    psig = np.array([r.supply_psig for r in sel])
    n = 3 if scan is not None else 2
    est = ", ".join(f"{k} = {v:.4g}" for k, v in zip(res.names, res.estimate))
    fig, ax = panels(n, f"Fit to Table 3-3 ({rows}): {est}", sharex=False, height=2.8)
    trials = exp_trials_80psig()
    for p, marker in ((80, "o"), (70, "s")):
        w = psig == p
        if not np.any(w):
            continue
        ax[0].plot(L2[w], res.data[w] / 1e3, marker, color="k", mfc="none", label=f"measured mean, {p} psig")
        ax[0].plot(L2[w], res.model_values[w] / 1e3, marker, color="tab:blue", label=f"fitted model, {p} psig")
        ax[1].plot(L2[w], res.residuals[w], marker, color="tab:blue", label=f"{p} psig")
    for L, vals in trials.items():
        ax[0].vlines(L, min(vals), max(vals), color="0.6", lw=3, alpha=0.5)
    ax[0].set_ylabel("tank pressure rise (kPa)")
    ax[1].axhline(0, color="k", lw=0.8)
    ax[1].set_ylabel("residual (weighted)")
    for a in ax[:2]:
        a.set_xlabel("L2 (mm)")
        a.grid(True, alpha=0.4)
        a.legend(fontsize=7)
    if scan is not None:
        b, obj = scan
        ax[2].plot(b, obj, ".-", label="objective, brute-force scan")
        if "b" in res.names:
            i = res.names.index("b")
            ax[2].axvline(res.estimate[i], color="tab:red", label="IPOPT optimum")
            ax[2].axvspan(*res.ci95[i], color="tab:red", alpha=0.15, label="95 % interval")
        ax[2].set_xlabel("b (N s/m)")
        ax[2].set_ylabel("sum of squares / 2")
        ax[2].grid(True, alpha=0.4)
        ax[2].legend(fontsize=7)
    return fig if path is None else save(fig, path)


def recovery_trials(trials: int = 50, true: dict | None = None, noise: float = 0.02,
                    options: pp.PrototypeOptions = pp.PrototypeOptions(), min_rise_pa: float = 200.0,
                    progress=None, rtol: float = 1e-7) -> dict:
    """Fit synthetic data back: tank pressure rises from the model at ``true`` (b and A_leak),
    ``noise`` relative Gaussian noise, the 80 psig rows with a rise above ``min_rise_pa``.

    Returns the fraction of trials whose 95 % interval holds the truth, per parameter (a fit
    that does not converge counts as a miss), the failed fits and the fit times.  ``rtol``: the
    fits' integrator tolerance (1e-7; at 1e-6 the fits took no less time).
    """
    import shutil
    true = dict(true or {"b": 0.30, "A_leak": 2.0e-6})
    rows = select_rows("all80")
    clean = [pp.run_event(psig_to_pa(r.supply_psig), r.L2_mm * 1e-3, true["b"], options=options,
                          extra={k: v for k, v in true.items() if k != "b"}).dP_tank for r in rows]
    keep = [(r, c) for r, c in zip(rows, clean) if c > min_rise_pa]
    m = Model(pp.build(options), jit=shutil.which("gcc") is not None)
    start = {"b": 0.26, "A_leak": 1.584e-6}
    spec = {n: (start[n], *BOUNDS[n]) for n in true}
    hits = {n: 0 for n in true}
    walls, failed = [], []
    for seed in range(trials):
        rng = np.random.default_rng(seed)
        exps = []
        for r, dp in keep:
            y = dp * (1 + noise * rng.standard_normal())
            exps.append(Experiment(f"L2_{r.L2_mm:.2f}", pp.event_conditions(psig_to_pa(r.supply_psig), r.L2_mm * 1e-3),
                                   T_EVENT, [Measurement("tank.p", y, noise * dp, "delta")]))
        t0 = time.perf_counter()
        res = fit(m, spec, exps, rtol=rtol, atol=rtol, sigma_known=True, max_step=MAX_STEP,
                  retry_segment=SEGMENT)
        walls.append(time.perf_counter() - t0)
        if not res.success:
            failed.append((seed, res.status))
        else:
            for i, n in enumerate(res.names):
                hits[n] += int(res.ci95[i, 0] <= true[n] <= res.ci95[i, 1])
        if progress is not None:
            progress(seed, res)
    return {"trials": trials, "coverage": {n: h / trials for n, h in hits.items()}, "failed": failed,
            "median_fit_s": float(np.median(walls)), "rows": len(keep), "true": true, "noise_rel": noise}
