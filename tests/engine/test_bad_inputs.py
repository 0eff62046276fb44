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
    (["draw", "boost", "--out", "{tmp}/g.png", "--params", "-1"], ["--params", "negative"]),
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
