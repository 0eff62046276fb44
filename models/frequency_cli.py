"""Commands of the frequency domain: ``pss`` (periodic steady state by shooting) and ``bode``
(small-signal transfer functions, averaged or switched).

Both read a model's :class:`~pbc_bond.registry.FrequencySpec` on the registry (its inputs,
outputs, clock period and where a shooting period starts); neither names a model.
"""
from __future__ import annotations

import json
import time

import numpy as np

from pbc_bond.cli import UsageError, add_model_params, model_values, output_option, positive_float, positive_int
from pbc_bond.io import FIGURE_SUFFIXES, provenance
from pbc_bond.registry import catalog


def _frequency_models() -> list[str]:
    return [e.name for e in catalog() if e.frequency is not None]


def register_cli(sub) -> None:
    names = ", ".join(_frequency_models())
    ps = sub.add_parser("pss", help="a switched model's periodic steady state by Newton shooting: "
                                    "pbc-bond pss MODEL [--param NAME=VALUE ...]")
    ps.add_argument("model", metavar="MODEL", help="one of: " + names)
    add_model_params(ps)
    ps.add_argument("--tol", type=positive_float, default=1e-7,
                    help="relative cycle-to-cycle tolerance every state must meet")
    ps.add_argument("--max-iter", type=positive_int, default=20, help="Newton iterations at most")
    ps.add_argument("--json", action="store_true", help="print one JSON object")
    ps.set_defaults(func=pss_main)

    bo = sub.add_parser("bode", help="a small-signal transfer function of a switched model: "
                                     "pbc-bond bode MODEL --input NAME --output NAME")
    bo.add_argument("model", metavar="MODEL", help="one of: " + names)
    add_model_params(bo)
    bo.add_argument("--input", required=True,
                    help="the model's declared input (duty, V_in, i_load: the output impedance's, ...)")
    bo.add_argument("--output", required=True, help="the model's declared output (v_out, i_L, ...)")
    bo.add_argument("--fmin", type=positive_float, default=None, metavar="HZ",
                    help="lowest frequency (default: a thousandth of the switching frequency)")
    bo.add_argument("--fmax", type=positive_float, default=None, metavar="HZ",
                    help="highest frequency (default: a tenth of the switching frequency)")
    bo.add_argument("--points", type=positive_int, default=40, help="frequencies, log-spaced")
    bo.add_argument("--method", default="averaged", choices=("averaged", "switched"),
                    help="averaged: the state-space averaged model linearised at its equilibrium; switched: the "
                         "switched model's response about its periodic steady state (valid to half the switching "
                         "frequency)")
    output_option(bo, "--plot", FIGURE_SUFFIXES, "plot magnitude and phase to this file")
    output_option(bo, "--csv", (".csv",), "write f [Hz], mag [dB], phase [deg] here (a provenance comment line on top)")
    bo.add_argument("--json", action="store_true", help="print one JSON object")
    bo.set_defaults(func=bode_main)


def _entry(name: str):
    entry = catalog().get(name)
    if entry.frequency is None:
        raise UsageError(f"model '{name}' declares no small-signal inputs and outputs (ModelEntry.frequency); "
                         f"models that do: {', '.join(_frequency_models())}")
    return entry


def _declared(spec_map, name: str, what: str, model: str) -> str:
    if name not in spec_map:
        raise UsageError(f"--{what} {name!r}: model '{model}' declares the {what}s {', '.join(spec_map)}")
    return spec_map[name]


def pss_main(args) -> int:
    from pbc_bond import periodic_steady_state
    entry = _entry(args.model)
    spec = entry.frequency
    values = model_values(entry, args)
    t_wall = time.perf_counter()
    graph = entry.build(values)
    period, t0 = spec.period(values), spec.t0(values)
    r = periodic_steady_state(graph, period, t0=t0, tol=args.tol, max_iter=args.max_iter, monodromy=spec.monodromy)
    wall = time.perf_counter() - t_wall
    out = {"period_s": period, "converged": r.converged, "newton_iterations": r.newton_iterations,
           "residual": r.max_residual, "tolerance": r.tolerance, "periods_simulated": r.periods_simulated,
           "wall_s": wall, "mean": {k: r.mean(s) for k, s in spec.outputs.items()},
           "ripple": {k: r.ripple(s) for k, s in spec.outputs.items()}, "x0": r.x0, "t0_s": t0,
           "residual_by_state": r.residual,
           "floquet_multipliers_abs": [float(abs(m)) for m in r.floquet_multipliers()],
           "monodromy": r.monodromy_method,
           "provenance": provenance(entry.name, {"tol": args.tol, "max_iter": args.max_iter}, values)}
    if not r.converged:
        worst = max(r.residual, key=r.residual.get)
        print(f"not converged: cycle-to-cycle residual {r.max_residual:.3g} (in {worst}) > tolerance {r.tolerance:g} "
              f"after {r.newton_iterations} Newton iterations")
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{entry.name}: periodic steady state, period {period:g} s, "
              f"{'converged' if r.converged else 'NOT converged'} in {r.newton_iterations} Newton iterations "
              f"({r.periods_simulated} periods simulated, {wall:.2f} s); residual {r.max_residual:.2g} "
              f"(tolerance {r.tolerance:g} in every state)")
        for k, s in spec.outputs.items():
            unit = r.result.unit(s)
            print(f"  {k:10s} mean {out['mean'][k]:12.6g} {unit:4s} ripple {out['ripple'][k]:10.4g} {unit}")
    return 0 if r.converged else 1


def bode_main(args) -> int:
    from pbc_bond import transfer_function
    entry = _entry(args.model)
    spec = entry.frequency
    values = model_values(entry, args)
    inp = _declared(spec.inputs, args.input, "input", entry.name)
    outp = _declared(spec.outputs, args.output, "output", entry.name)
    period = spec.period(values)
    fs = 1.0 / period
    fmin = args.fmin if args.fmin is not None else fs / 1000
    fmax = args.fmax if args.fmax is not None else fs / 10
    if not fmax > fmin:
        raise UsageError(f"--fmax ({fmax:g} Hz) must be above --fmin ({fmin:g} Hz)")
    if args.method == "switched" and fmax >= fs / 2:
        raise UsageError(f"--method switched is valid below half the switching frequency ({fs / 2:g} Hz); "
                         f"give --fmax below it")
    if args.method == "averaged" and spec.averaged_refusal:
        raise UsageError(f"--method averaged: {entry.name}: {spec.averaged_refusal}")
    f = np.logspace(np.log10(fmin), np.log10(fmax), args.points)
    t_wall = time.perf_counter()
    graph = entry.build(values)
    b = transfer_function(graph, inp, [outp], f, method=args.method, period=period, t0=spec.t0(values),
                          quasi_static=spec.quasi_static, monodromy=spec.monodromy, tol=spec.switched_tol)
    wall = time.perf_counter() - t_wall
    fr = b.response
    mag, ph = fr.mag_dB(outp), fr.phase_deg(outp)
    op = {args.input: b.operating_point[inp], args.output: b.operating_point[outp]}
    op.update({k: v for k, v in b.operating_point.items() if k in ("states", "x0")})
    prov = provenance(entry.name, {"method": args.method, "input": args.input, "output": args.output,
                                   "fmin": fmin, "fmax": fmax, "points": args.points}, values)
    if args.csv:
        _write_csv(args.csv, f, mag, ph, fr.of(outp), prov)
    if args.plot:
        _plot(args.plot, f, mag, ph, f"{entry.name}: {args.output}/{args.input} ({args.method}), fs = {fs:g} Hz")
    if args.json:
        print(json.dumps({"f_Hz": f.tolist(), "mag_dB": mag.tolist(), "phase_deg": ph.tolist(),
                          "method": args.method, "input": args.input, "output": args.output, "operating_point": op,
                          "switching_frequency_Hz": fs, "wall_s": wall, "provenance": prov}, indent=2))
        return 0
    print(f"{entry.name}: {args.output}/{args.input} ({args.method}), {len(f)} points from {fmin:g} to {fmax:g} Hz "
          f"in {wall:.2f} s; operating point {args.input} = {op[args.input]:.6g}, "
          f"{args.output} = {op[args.output]:.6g}")
    for k in np.unique(np.linspace(0, len(f) - 1, min(len(f), 9)).astype(int)):
        print(f"  {f[k]:12.5g} Hz  {mag[k]:8.3f} dB  {ph[k]:8.2f} deg")
    for flag, path in (("plot", args.plot), ("csv", args.csv)):
        if path:
            print(f"{flag} written to {path}")
    return 0


def _write_csv(path: str, f, mag, ph, H, prov: dict) -> None:
    from pbc_bond.io import write_text
    lines = ["# provenance: " + json.dumps(prov, separators=(",", ":")),
             "f [Hz],mag [dB],phase [deg],re,im"]
    lines += [f"{a!r},{b!r},{c!r},{h.real!r},{h.imag!r}" for a, b, c, h in
              zip(map(float, f), map(float, mag), map(float, ph), H)]
    write_text(path, "\n".join(lines) + "\n", what="--csv")


def _plot(path: str, f, mag, ph, title: str) -> None:
    from pbc_bond.plotting import pyplot, save
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    a1.semilogx(f, mag)
    a1.set_ylabel("magnitude (dB)")
    a1.set_title(title, fontsize=9)
    a2.semilogx(f, ph)
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("frequency (Hz)")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    save(fig, path, what="--plot")
