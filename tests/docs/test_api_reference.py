"""The API reference covers every public name, element pages carry the declared contract, and
the examples in the docstrings of what a user calls run as printed (doctest)."""
import doctest
import importlib
import inspect
import re
import sys
from pathlib import Path

import pytest

EXT = Path(__file__).resolve().parents[2] / "docs" / "site" / "_ext"
sys.path.insert(0, str(EXT))
import pbc_api  # noqa: E402  (the site's generator: docs/site/_ext/pbc_api.py)

NAMES = pbc_api.public_names()


def _object(qualified: str):
    module, _, name = qualified.rpartition(".")
    return getattr(importlib.import_module(module), name)


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    out = tmp_path_factory.mktemp("api")
    pbc_api.write_pages(out)
    return out


def test_every_public_name_has_a_page_with_its_docstring(pages):
    assert len(NAMES) > 150
    missing = [n.qualified for n in NAMES if not (pages / f"{n.qualified}.rst").is_file()]
    assert not missing, missing
    for _, modules in pbc_api.MODULES:
        for m in modules:
            text = (pages / "modules" / f"{m}.rst").read_text()
            listed = {n.qualified for n in NAMES if n.module == m}
            assert all(f"/api/{q}" in text for q in listed), m
    undocumented = [n.qualified for n in NAMES if n.kind in ("class", "function") and not inspect.getdoc(n.obj)]
    assert not undocumented, undocumented


def test_the_names_a_user_calls_are_public_and_have_examples():
    public = {n.qualified for n in NAMES}
    assert set(pbc_api.EXAMPLES_REQUIRED) <= public, set(pbc_api.EXAMPLES_REQUIRED) - public
    for must in ("pbc_bond.BondGraph", "pbc_bond.simulate", "pbc_bond.components.pneumatic.GasVolume",
                 "pbc_bond.components.pneumatic.Orifice", "pbc_bond.components.electrical.Circuit",
                 "pbc_bond.components.compounds.ball_tube_cell", "pbc_bond.export_fmu", "pbc_bond.fit.fit"):
        assert must in pbc_api.EXAMPLES_REQUIRED, must
    without = [q for q in pbc_api.EXAMPLES_REQUIRED
               if not re.search(r"^\s*Examples\n\s*-{8}", inspect.getdoc(_object(q)) or "", re.M)]
    assert not without, without


def test_element_pages_list_ports_and_parameters(pages):
    gas = (pages / "pbc_bond.components.pneumatic.GasVolume.rst").read_text()
    assert "Contract" in gas and "thermofluid" in gas and "preferred (integral): imposes the effort" in gas
    assert "Thesis equations the law implements" in gas and "eq 7" in gas
    assert re.search(r"- V0\n\s+- m\^3\n\s+- \[1e-15, inf\)\n\s+- required", gas)
    orifice = (pages / "pbc_bond.components.pneumatic.Orifice.rst").read_text()
    assert re.search(r"- a\n\s+- thermofluid\n\s+- fixed: imposes the flow", orifice) and "- cd" in orifice
    cell = (pages / "pbc_bond.components.compounds.ball_tube_cell.rst").read_text()
    assert all(f"- {p}\n" in cell for p in ("inlet", "outlet", "face")) and "Parameters of the built graph" in cell
    junction = (pages / "pbc_bond.components.generic.One.rst").read_text()
    assert "one per bond" in junction
    assert ".. autoclass:: BondGraph" in (pages / "pbc_bond.BondGraph.rst").read_text()


def _examples(qualified: str) -> list[doctest.DocTest]:
    obj = _object(qualified)
    finder = doctest.DocTestFinder(recurse=inspect.isclass(obj))
    module = importlib.import_module(obj.__module__)
    return [t for t in finder.find(obj, qualified, module=module, globs={}) if t.examples]


@pytest.mark.parametrize("qualified", pbc_api.EXAMPLES_REQUIRED)
def test_docstring_examples_run(qualified, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # examples that write files (rc.png, rc.cir, rc.fmu) write them here
    tests = _examples(qualified)
    assert tests, f"{qualified}: no example"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{qualified}: {result.failed} of {result.attempted} examples failed (see above)"


@pytest.mark.parametrize("module", ["pbc_bond.result", "pbc_bond.grids", "pbc_bond.native_log",
                                    "pbc_bond.user_models", "pbc_bond.graph"])
def test_module_examples_run(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted and result.failed == 0


def test_ci_builds_the_site_with_warnings_as_errors():
    root = EXT.parents[2]
    script = (root / ".ci" / "docs").read_text()
    assert "sphinx -W" in script and '".[docs]"' in script and "bash .ci/docs" in (root / ".ci" / "run").read_text()
    conf = (EXT.parent / "conf.py").read_text()
    assert 'nb_execution_mode = "off"' in conf and "numpydoc" in conf and "pydata_sphinx_theme" in conf
