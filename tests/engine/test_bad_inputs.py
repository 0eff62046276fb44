"""The catalogue of user slips: every one ends in a one-line error that names the culprit.

Three tables -- the command line, parameter files, the Python API -- each case with what must be
named in the message.  For the command line: exit status 2, one line on stderr starting with
``pbc-bond: error:`` (or argparse's usage error), no traceback, and nothing written.
"""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from pbc_bond.cli import main

# ---------------------------------------------------------------------------------------------- CLI
#: (argv, substrings the message must contain); ``{tmp}`` is a writable directory, ``{file:NAME}``
#: one of the parameter files below
CLI_CASES = [
    (["run", "nosuch"], ["unknown model 'nosuch'", "pbc_prototype"]),
    (["run", "protoype"], ["did you mean 'pbc_prototype'"]),
    (["params", "nosuch"], ["unknown model 'nosuch'"]),
    (["draw", "nosuch", "--out", "{tmp}/g.png"], ["unknown model 'nosuch'"]),
    (["analogue", "nosuch"], ["unknown model 'nosuch'"]),
    (["run", "boost", "--param", "duty=1.5"], ["'duty'", "1.5", "(0, 1)"]),
    (["run", "buck_boost", "--param", "duty=1.5"], ["'duty'", "allowed range"]),
    (["run", "boost", "--param", "duty=abc"], ["'duty'", "'abc' is not a number"]),
    (["run", "boost", "--param", "set=nosuch"], ["'set'", "thesis", "steady"]),
    (["run", "boost", "--param", "bogus=1"], ["no parameter 'bogus'", "boost"]),
    (["run", "cuk", "--param", "dutyy=0.3"], ["'dutyy'", "did you mean 'duty'"]),
    (["run", "pbc_prototype", "--param", "L2"], ["--param needs NAME=VALUE", "'L2'"]),
    (["run", "pbc_prototype", "--param", "=3"], ["--param needs NAME=VALUE"]),
    (["run", "pbc_prototype", "--param", "L2=80psig"], ["'L2'", "psig", "m"]),
    (["run", "pbc_prototype", "--param", "L2=3blorbs"], ["'L2'", "unknown unit"]),
    (["run", "pbc_prototype", "--param", "b=-1"], ["'b'", "-1", "allowed range"]),
    (["run", "pbc_prototype", "--param", "c_d=0"], ["'c_d'", "allowed range"]),
    (["run", "pbc_prototype", "--param", "body=cube"], ["'body'", "ball", "slug"]),
    (["run", "pbc_prototype", "--param", "b=nan"], ["'b'", "not a number"]),
    (["run", "pbc_lossless", "--param", "L1=1km"], ["'L1'", "allowed range"]),
    (["run", "pbc_lossless", "--param", "geometry=cube"], ["'geometry'", "eq10"]),
    (["run", "boost", "--plot", "/nonexistent/dir/p.png"], ["--plot", "/nonexistent/dir", "does not exist"]),
    (["run", "boost", "--plot", "{tmp}/p.xyz"], ["--plot", "unsupported file type"]),
    (["run", "boost", "--plot", "/dev/full"], ["--plot", "/dev/full"]),
    (["run", "boost", "--plot", "{tmp}"], ["--plot"]),
    (["run", "boost", "--vars", ",", "--plot", "{tmp}/v.png"], ["--vars"]),
    (["run", "pbc_prototype", "--params-file", "{file:nofile}"], ["nofile.toml", "does not exist"]),
    (["run", "pbc_prototype", "--params-file", "{file:broken}"], ["broken.toml", "not valid TOML", "line 1"]),
    (["run", "pbc_prototype", "--params-file", "{file:bogus}"], ["bogus.toml", "'bogus'"]),
    (["run", "pbc_prototype", "--params-file", "{file:typo}"], ["typo.toml", "'L22'", "did you mean 'L2'"]),
    (["run", "pbc_prototype", "--params-file", "{file:nan}"], ["nan.toml", "'b'", "not finite"]),
    (["run", "pbc_prototype", "--params-file", "{file:abc}"], ["abc.toml", "'b'", "'abc' is not a number"]),
    (["run", "pbc_prototype", "--params-file", "{file:l2psig}"], ["l2psig.toml", "'L2'", "psig"]),
    (["run", "pbc_prototype", "--params-file", "{file:nounit}"], ["nounit.toml", "'L2'", "'unit'"]),
    (["run", "pbc_prototype", "--params-file", "{file:extra}"], ["extra.toml", "'L2'", "unknown keys"]),
    (["run", "pbc_prototype", "--params-file", "{file:outofrange}"], ["outofrange.toml", "'L2'", "allowed range"]),
    (["run", "pbc_prototype", "--params-file", "{file:word}"], ["word.toml", "'body'", "ball"]),
    (["run", "pbc_prototype", "--params-file", "{file:string}"], ["string.toml", "'b'", "must be a number"]),
    (["run", "pbc_prototype", "--params-file", "{tmp}"], ["cannot be read"]),
    (["draw", "boost", "--out", "{tmp}/g.xyz"], ["--out", "unsupported file type"]),
    (["draw", "boost", "--out", "/nonexistent/g.png"], ["--out", "does not exist"]),
    (["draw", "boost", "--out", "{tmp}/g.png", "--params", "-1"], ["--params", "0 or more"]),
    (["draw", "boost"], ["--out"]),
    (["analogue", "boost", "--to", "nowhere"], ["--to", "nowhere"]),
    (["analogue", "boost", "--to", "electrical", "--netlist", "/nonexistent/x.cir"], ["--netlist", "does not exist"]),
    (["analogue", "boost", "--to", "volume_flow", "--netlist", "{tmp}/x.cir"], ["--netlist needs --to electrical"]),
    (["analogue", "boost", "--spice"], ["--spice/--plot", "pbc_lossless"]),
    (["lossless", "--map", "/nonexistent/m.png"], ["--map", "does not exist"]),
    (["lossless", "--plot", "{tmp}/m.txt"], ["--plot", "unsupported file type"]),
    (["boost", "--plot", "/nonexistent/b.png"], ["--plot", "does not exist"]),
    (["boost", "--set", "nosuch"], ["--set", "nosuch"]),
    (["nosuchcommand"], ["nosuchcommand"]),
    (["fit", "--params", "bogus"], ["--params", "bogus", "A_leak"]),
    (["fit", "--params", ""], ["--params"]),
    (["fit", "--params", "b,A_leak,A_inlet,A_cv_max"], ["at most three"]),
    (["fit", "--max-wall-s", "-1"], ["--max-wall-s", "positive"]),
    (["fit", "--rows", "some"], ["--rows", "some"]),
    (["fit", "--plot", "/nonexistent/f.png"], ["--plot", "does not exist"]),
    (["calibrate", "--starts", "0"], ["--starts"]),
    (["calibrate", "--max-wall-s", "0"], ["--max-wall-s"]),
    (["calibrate", "--compass-evals", "-1"], ["--compass-evals"]),
    (["calibrate", "--plot", "/nonexistent/c.png"], ["--plot", "does not exist"]),
    (["simulate", "--actuations", "0"], ["--actuations", "1 to 100"]),
    (["simulate", "--actuations", "-1"], ["--actuations"]),
    (["simulate", "--L2", "5"], ["L2", "too short"]),
    (["simulate", "--b", "-1"], ["b", "negative"]),
    (["simulate", "--supply-psig", "-20"], ["supply pressure", "atmosphere"]),
    (["simulate", "--csv", "/nonexistent/s.csv"], ["--csv", "does not exist"]),
    (["simulate", "--plot", "{tmp}/s.doc"], ["--plot", "unsupported file type"]),
    (["table33", "--plot", "/nonexistent/t.png"], ["--plot", "does not exist"]),
    (["table33", "--supply", "sometimes"], ["--supply", "sometimes"]),
    (["table33", "--b", "-1", "--plot", "{tmp}/t.png"], ["b", "negative"]),
    (["run", "boost", "--csv", "{tmp}/b.txt"], ["--csv", "unsupported file type"]),
    (["export", "boost", "--fmu", "{tmp}/b.zip"], ["--fmu", "unsupported file type"]),
    (["export", "boost", "--fmu", "{tmp}/b.fmu", "--tolerance", "-1"], ["--tolerance"]),
    (["export", "boost"], ["--fmu"]),
    (["optimise", "pbc_lossless", "--design", "L1,geometry"], ["geometry"]),
    (["optimise", "pbc_lossless", "--design", "L1", "--objective", "speed"], ["--objective", "speed"]),
    (["optimise", "pbc_lossless", "--design", "p_exhaust"], ["p_exhaust", "cannot be designed"]),
    (["optimise", "boost", "--design", "duty"], ["boost"]),
    (["optimise", "pbc_lossless", "--design", "L1=0.3"], ["LO:HI"]),
    (["fit", "--params", "b,A_leak,b"], ["--params", "b given twice"]),
    (["run", "boost", "--param", "edge=1us", "--param", "period=10us", "--param", "duty=0.25"],
     ["pwm", "edge 1e-06 s", "period 1e-05 s", "duty 0.25"]),
    (["run", "pbc_prototype", "--param", "L2=91.4MM"], ["'L2'", "'MM'", "case-sensitive", "did you mean 'mm'"]),
    (["run", "pbc_prototype", "--param", "p_supply=80PSIG"], ["'p_supply'", "did you mean 'psig'"]),
    (["run", "pbc_prototype", "--params-file", "{file:wrongcase}"], ["wrongcase.toml", "'L2'", "did you mean 'mm'"]),
]

FILES = {
    "broken": 'b = { value = 0.3 \n',
    "bogus": "bogus = 1.0\n",
    "typo": 'L22 = { value = 120, unit = "mm" }\n',
    "nan": 'b = { value = nan, unit = "N s/m" }\n',
    "abc": 'b = { value = "abc", unit = "N s/m" }\n',
    "l2psig": 'L2 = { value = 80, unit = "psig" }\n',
    "nounit": "[geometry]\nL2 = { value = 120 }\n",
    "extra": 'L2 = { value = 120, unit = "mm", colour = "red" }\n',
    "outofrange": 'L2 = { value = 5, unit = "mm" }\n',
    "word": 'body = "cube"\n',
    "string": 'b = "0.3"\n',
    "wrongcase": 'L2 = { value = 120, unit = "MM" }\n',
}


def _argv(argv: list[str], tmp: Path) -> list[str]:
    out = []
    for a in argv:
        if a.startswith("{file:"):
            name = a[len("{file:"):-1]
            path = tmp / f"{name}.toml"
            if name in FILES:
                path.write_text(FILES[name])
            a = str(path)
        out.append(a.replace("{tmp}", str(tmp)))
    return out


@pytest.mark.parametrize("argv,named", CLI_CASES, ids=lambda x: " ".join(x)[:60] if isinstance(x, list) and x and isinstance(x[0], str) and not x[0].startswith("'") else None)
def test_cli_slip_is_one_named_line_exit_2(argv, named, tmp_path, capsys):
    before = set(tmp_path.iterdir())
    try:
        rc = main(_argv(argv, tmp_path))
    except SystemExit as exc:  # argparse's own usage errors
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith(("pbc-bond: error:", "pbc-bond ")), err
    for text in named:
        assert text in err, f"{text!r} not in {err!r}"
    written = set(tmp_path.iterdir()) - before - {tmp_path / f"{n}.toml" for n in FILES}
    assert not written, f"files written by a failed command: {written}"


def test_debug_shows_the_traceback():
    with pytest.raises(Exception, match="duty"):
        main(["--debug", "run", "boost", "--param", "duty=1.5"])


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and "pbc-bond" in capsys.readouterr().out


def test_help_shows_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["draw", "--help"])
    assert "default: auto" in capsys.readouterr().out


# ------------------------------------------------------------------------------------ units layer
@pytest.mark.parametrize("text,unit,named", [
    ("abc", "m", "'abc' is not a number"), ("80psig", "m", "psig"), ("3 blorbs", "m", "unknown unit"),
    ("1e400", "m", "not a finite number"), ("7 mm^2", "m", "m^2"),
])
def test_units_refuse_with_the_reason(text, unit, named):
    from pbc_bond.units import UnitError, parse_quantity
    with pytest.raises(UnitError, match=named.replace("^", r"\^")):
        parse_quantity(text, unit)


@pytest.mark.parametrize("text,unit,si", [
    ("91.4mm", "m", 0.0914), ("0.0914", "m", 0.0914), ("80psig", "Pa", (80 + 14.7) * 6894.75729),
    ("7 mm^2", "m^2", 7e-6), ("10 uF", "F", 1e-5), ("5.5bar", "Pa", 5.5e5), ("2 in", "m", 0.0508),
])
def test_units_convert_suffixes_to_si(text, unit, si):
    from pbc_bond.units import parse_quantity
    assert math.isclose(parse_quantity(text, unit), si, rel_tol=1e-12)


def test_every_prototype_option_is_declared_with_its_choices():
    """A new PrototypeOptions field must be declared in the catalogue (or the CLI cannot set it)."""
    from dataclasses import fields

    from pbc_bond.models import pbc_prototype as pp
    from pbc_bond.registry import catalog
    params = catalog().get("pbc_prototype").parameters
    for f in fields(pp.PrototypeOptions):
        assert params[f.name].choices and getattr(pp.PrototypeOptions(), f.name) in params[f.name].choices


# ------------------------------------------------------------------------------------- Python API
def _rc(c: float = 1e-6, r: float = 1e3):
    from pbc_bond import BondGraph
    from pbc_bond.components.generic import C, One, R, Se
    g = BondGraph("rc")
    g.add(Se("V", e=5.0), R("R", r=r), C("C", c=c), One("j"))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "C")
    return g


def _graph(*elements):
    from pbc_bond import BondGraph
    return BondGraph("g").add(*elements)


def _api_cases():
    from pbc_bond import BondGraph, ParameterError, simulate
    from pbc_bond.components.generic import R, Se, One
    from pbc_bond.errors import BondConnectionError
    return [
        ("t_end=0", lambda: simulate(_rc(), 0.0), ValueError, "t_end"),
        ("t_end<0", lambda: simulate(_rc(), -1.0), ValueError, "t_end"),
        ("t_end nan", lambda: simulate(_rc(), float("nan")), ValueError, "t_end"),
        ("n_out=1", lambda: simulate(_rc(), 1e-3, n_out=1), ValueError, "n_out"),
        ("n_out=0", lambda: simulate(_rc(), 1e-3, n_out=0), ValueError, "n_out"),
        ("t_grid not increasing", lambda: simulate(_rc(), 1e-3, t_grid=[0, 2e-3, 1e-3]), ValueError, "t_grid"),
        ("rtol<0", lambda: simulate(_rc(), 1e-3, rtol=-1), ValueError, "rtol"),
        ("atol=0", lambda: simulate(_rc(), 1e-3, atol=0), ValueError, "atol"),
        ("C.c=0", lambda: simulate(_rc(c=0.0), 1e-3), ParameterError, "'C.c'"),
        ("R.r<0", lambda: simulate(_rc(r=-1.0), 1e-3), ParameterError, "'R.r'"),
        ("unknown params key", lambda: simulate(_rc(), 1e-3, params={"C.cc": 1.0}), ParameterError, "'C.cc'"),
        ("nan parameter", lambda: simulate(_rc(), 1e-3, params={"C.c": float("nan")}), ParameterError, "'C.c'"),
        ("empty graph", lambda: simulate(BondGraph("e"), 1e-3), ParameterError, "graph 'e'"),
        ("junction without bonds", lambda: simulate(_graph(One("j")), 1e-3), BondConnectionError, "'j'"),
        ("unconnected ports", lambda: simulate(_graph(Se("V", e=1.0), R("R", r=1.0)), 1e-3), BondConnectionError,
         "V.p"),
        ("unknown element parameter", lambda: R("R", rr=1.0), ParameterError, "'rr'"),
        ("registry unknown model", lambda: __import__("pbc_bond.registry", fromlist=["catalog"]).catalog().get("x"),
         ParameterError, "unknown model 'x'"),
        ("parameter file missing", lambda: __import__("pbc_bond.params", fromlist=["load_parameters"])
         .load_parameters("/nonexistent/p.toml"), ParameterError, "/nonexistent/p.toml"),
        ("output path missing dir", lambda: __import__("pbc_bond.io", fromlist=["write_text"])
         .write_text("/nonexistent/x.txt", "x"), ParameterError.__mro__[1], "/nonexistent"),
        ("builder: unknown keyword override", lambda: _models("converters").buck_boost(dutyy=0.3), ParameterError,
         "no parameter 'dutyy' (did you mean 'duty'?)"),
        ("builder: unknown keyword, boost", lambda: _models("boost_converter").build("thesis", Lx=1e-6),
         ParameterError, "'Lx'"),
        ("builder: unknown keyword, pneumatic", lambda: _models("pneumatic_converters").buck_boost(bogus=1.0),
         ParameterError, "'bogus'"),
        ("parameter file lacks a required entry", lambda: _models("pbc_prototype").parameters(
            _user_file("short", 'D = { value = 12.7, unit = "mm" }\n')), ParameterError, "lacks"),
        ("parameter file entry of another dimension", lambda: _models("pbc_prototype").parameters(
            _user_file("dim", _shipped_prototype_file().replace('unit = "mm"', 'unit = "psig"', 1))),
         ParameterError, "psig"),
        ("reading an entry a file lacks", lambda: __import__("pbc_bond.params", fromlist=["ParameterFile"])
         .ParameterFile("p.toml", {"D": 1.0})["L2"], ParameterError, "p.toml has no entry 'L2'"),
        ("unit in the wrong case", lambda: __import__("pbc_bond.units", fromlist=["parse_quantity"])
         .parse_quantity("3 KPA", "Pa"), ValueError, "did you mean 'kPa'"),
        ("pwm edge too long", lambda: _signals().pwm(10e-6, 0.25, 1e-6), ParameterError, "edge 1e-06 s"),
        ("x0 by an unknown name", lambda: simulate(_rc(), 1e-3, x0={"C.w": 1.0}), ParameterError, "'C.w'"),
    ]


def _models(name: str):
    import importlib
    return importlib.import_module(f"pbc_bond.models.{name}")


def _signals():
    from pbc_bond.components import signals
    return signals


def _user_file(name: str, text: str) -> Path:
    import tempfile
    path = Path(tempfile.mkdtemp()) / f"{name}.toml"
    path.write_text(text)
    return path


def _shipped_prototype_file() -> str:
    return _models("pbc_prototype").PARAMETER_FILE.read_text()


@pytest.mark.parametrize("case", range(len(_api_cases())))
def test_api_slip_raises_a_named_error(case):
    name, call, kind, named = _api_cases()[case]
    with pytest.raises(kind) as exc:
        call()
    assert named in str(exc.value), (name, str(exc.value))
    assert "\n" not in str(exc.value).strip(), name


def test_draw_with_graphviz_missing_is_a_named_error(tmp_path, capsys, monkeypatch):
    import shutil
    real = shutil.which
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None if name == "dot" else real(name, *a, **k))
    rc = main(["draw", "boost", "--out", str(tmp_path / "g.png"), "--layout", "graphviz"])
    err = capsys.readouterr().err
    assert rc == 2 and "graphviz" in err and "apt-get install graphviz" in err and "Traceback" not in err
    assert not (tmp_path / "g.png").exists()


def test_initial_conditions_by_the_aliases_results_use():
    """x0 takes C.v, L.i and v(node) (each sets the one state it is read from), also for a
    capacitor in derivative causality (in parallel with another), which has a .v alias too."""
    from pbc_bond import simulate
    from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource
    c = Circuit("rlcc")
    c.add(VoltageSource("V", 1.0), "a", "0")
    c.add(Resistor("R", 1.0), "a", "b")
    c.add(Inductor("L", 1e-3), "b", "out")
    c.add(Capacitor("C1", 1e-3), "out", "0")
    c.add(Capacitor("C2", 2e-3), "out", "0")  # derivative causality: no state of its own
    for x0 in ({"C2.v": 2.0}, {"C1.v": 2.0}, {"v(out)": 2.0}):
        r = simulate(c, 1e-6, x0=x0, n_out=2)
        assert "C2.q" not in r.names and r["C1.q"][0] == pytest.approx(2e-3, rel=1e-12), x0
        assert r["C2.v"][0] == pytest.approx(2.0, rel=1e-12)
    r = simulate(c, 1e-6, x0={"L.i": 0.5}, n_out=2)
    assert r["L.p"][0] == pytest.approx(0.5e-3, rel=1e-12)
    held = Circuit("held")  # a capacitor across a source: derivative causality, its voltage is the source's
    held.add(VoltageSource("V", 1.0), "a", "0")
    held.add(Capacitor("C", 1e-3), "a", "0")
    held.add(Resistor("R", 1.0), "a", "0")
    assert "C.v" in simulate(held, 1e-6, n_out=2).names
    from pbc_bond import ParameterError
    with pytest.raises(ParameterError, match="'C.v' depends on no state"):
        simulate(held, 1e-6, x0={"C.v": 2.0})


def test_boost_title_names_changed_parameters():
    from pbc_bond.registry import catalog
    entry = catalog().get("boost")
    assert entry.run({}).conditions.startswith("thesis set: ")
    assert entry.run({"L": "8.2uH"}).conditions.startswith("thesis set with L changed: ")
