"""pbc_bond.io: output paths checked up front, every write atomic, provenance complete."""
from __future__ import annotations

import json
import os
import platform

import casadi
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pbc_bond
from pbc_bond import io
from pbc_bond.errors import BondGraphError, OutputPathError


def _listing(d):
    return sorted(os.listdir(d))


# ----------------------------------------------------------------------------- check_output_path
def test_missing_directory_is_refused_naming_path_and_flag(tmp_path):
    target = tmp_path / "nosuch" / "m.png"
    with pytest.raises(OutputPathError, match=r"--map .*nosuch.*does not exist"):
        io.check_output_path(target, io.FIGURE_SUFFIXES, what="--map")


def test_unknown_suffix_is_refused_with_the_allowed_ones(tmp_path):
    with pytest.raises(OutputPathError, match=r"--plot .*out\.txt.*\.png"):
        io.check_output_path(tmp_path / "out.txt", (".png", ".svg"))
    assert io.check_output_path(tmp_path / "OUT.PNG", (".png",)) == tmp_path / "OUT.PNG"


def test_directory_and_device_targets_are_refused(tmp_path):
    with pytest.raises(OutputPathError, match="is a directory"):
        io.check_output_path(tmp_path)
    with pytest.raises(OutputPathError, match="not a regular file"):
        io.check_output_path("/dev/full")


def test_output_path_error_is_a_one_line_bond_graph_error(tmp_path):
    with pytest.raises(BondGraphError) as info:
        io.check_output_path(tmp_path / "a" / "b.json", what="--json")
    assert "\n" not in str(info.value)


def test_missing_directory_is_refused_before_anything_runs(tmp_path):
    """The check is what a caller runs first: nothing is computed and nothing written."""
    ran = []

    def job(out):
        io.check_output_path(out, (".json",), what="--json")
        ran.append("computed")
        io.write_json(out, {"x": 1})

    with pytest.raises(OutputPathError):
        job(tmp_path / "missing" / "r.json")
    assert ran == [] and _listing(tmp_path) == []


# ----------------------------------------------------------------------------- atomic writes
def test_write_to_dev_full_is_an_error_and_dev_full_survives():
    with pytest.raises(OutputPathError, match="/dev/full"):
        io.write_text("/dev/full", "x" * 10_000)
    assert os.path.exists("/dev/full") and not os.path.isfile("/dev/full")


def test_enospc_during_write_is_an_error_and_leaves_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "plot.png"
    target.write_bytes(b"old contents")

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OutputPathError, match="No space left"):
        io.write_bytes(target, b"new contents that do not fit")
    assert target.read_bytes() == b"old contents"
    assert _listing(tmp_path) == ["plot.png"]


def test_successful_write_replaces_and_keeps_the_mode(tmp_path):
    target = tmp_path / "n.cir"
    target.write_text("old")
    os.chmod(target, 0o640)
    io.write_text(target, "new")
    assert target.read_text() == "new"
    assert (os.stat(target).st_mode & 0o777) == 0o640
    assert _listing(tmp_path) == ["n.cir"]


def test_write_through_a_symlink_keeps_the_link(tmp_path):
    real = tmp_path / "real.txt"
    real.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    io.write_text(link, "new")
    assert link.is_symlink() and real.read_text() == "new"


def test_exception_in_the_block_propagates_and_leaves_the_old_file(tmp_path):
    target = tmp_path / "r.csv"
    target.write_text("a,b\n1,2\n")
    with pytest.raises(KeyboardInterrupt):
        with io.atomic_write(target) as fh:
            fh.write("half")
            raise KeyboardInterrupt
    assert target.read_text() == "a,b\n1,2\n" and _listing(tmp_path) == ["r.csv"]


def test_unserialisable_json_leaves_the_old_file(tmp_path):
    target = tmp_path / "s.json"
    target.write_text('{"ok": 1}')
    with pytest.raises(TypeError, match="object"):
        io.write_json(target, {"x": object()})
    assert target.read_text() == '{"ok": 1}'


_FAIL_POINTS = ("write", "flush", "fsync", "chmod", "replace")


class _FailingFile:
    """A file object whose ``write``/``flush`` raise after ``after`` successful calls."""

    def __init__(self, fh, point, after):
        self._fh, self._point, self._left = fh, point, after

    def _maybe_fail(self, name):
        if name == self._point:
            if self._left <= 0:
                raise OSError(5, f"injected failure in {name}")
            self._left -= 1

    def write(self, data):
        self._maybe_fail("write")
        return self._fh.write(data)

    def flush(self):
        self._maybe_fail("flush")
        return self._fh.flush()

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self._fh.__exit__(*exc)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(old=st.binary(max_size=2000), new=st.binary(min_size=1, max_size=20_000),
       point=st.sampled_from(_FAIL_POINTS), after=st.integers(0, 4), binary=st.booleans())
def test_a_failed_write_leaves_the_previous_file_byte_identical(tmp_path_factory, old, new, point,
                                                                after, binary):
    """An OSError at a random point of the write: old bytes intact, an error, no temp file left."""
    d = tmp_path_factory.mktemp("atomic")
    target = d / "out.bin"
    target.write_bytes(old)
    real_fdopen = os.fdopen
    mp = pytest.MonkeyPatch()
    if point in ("write", "flush"):
        mp.setattr(os, "fdopen", lambda *a, **k: _FailingFile(real_fdopen(*a, **k), point, after))
    else:
        def fail(*a, **k):
            raise OSError(5, f"injected failure in {point}")
        mp.setattr(os, point, fail)
    chunks = [new[i:i + 997] for i in range(0, len(new), 997)]
    # the caller writes (and flushes) once per chunk; atomic_write flushes once more at the end
    after %= len(chunks) if point == "write" else len(chunks) + 1
    try:
        with pytest.raises(OutputPathError, match=f"--out .*injected failure in {point}"):
            with io.atomic_write(target, "wb" if binary else "w", what="--out") as fh:
                for chunk in chunks:
                    fh.write(chunk if binary else chunk.hex())
                    if point == "flush":
                        fh.flush()
    finally:
        mp.undo()
    assert target.read_bytes() == old
    assert _listing(d) == ["out.bin"]


# ----------------------------------------------------------------------------- figures
def test_save_figure_writes_png_and_refuses_an_unknown_format(tmp_path):
    from pbc_bond.plotting import pyplot
    plt = pyplot()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    out = io.save_figure(fig, tmp_path / "f.png", close=False, dpi=50)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(OutputPathError, match=r"--plot .*f\.xyz.*\.png"):
        io.save_figure(fig, tmp_path / "f.xyz")
    assert _listing(tmp_path) == ["f.png"]


def test_plotting_save_to_dev_full_is_an_error():
    from pbc_bond.plotting import pyplot, save
    fig, ax = pyplot().subplots()
    with pytest.raises(OutputPathError, match="/dev/full"):
        save(fig, "/dev/full")


def test_netlist_write_is_atomic(tmp_path):
    from pbc_bond.spice import Netlist
    target = tmp_path / "c.cir"
    Netlist("V1 1 0 1\n.end\n").write(str(target))
    assert target.read_text() == "V1 1 0 1\n.end\n"
    with pytest.raises(OutputPathError, match="--netlist .*missing"):
        Netlist("x").write(str(tmp_path / "missing" / "c.cir"))


# ----------------------------------------------------------------------------- provenance
def test_provenance_has_versions_model_options_and_si_parameters():
    from pbc_bond.element import Parameter
    prov = io.provenance("boost", {"rtol": 1e-8, "t_grid": [0.0, 1.0]},
                         {"L": 1e-4, "duty": Parameter("duty", 0.5, ""), "n": 3})
    assert set(prov) == {"pbc_bond", "casadi", "python", "model", "options", "parameters"}
    assert prov["pbc_bond"] == pbc_bond.__version__ and prov["casadi"] == casadi.__version__
    assert prov["python"] == platform.python_version() and prov["model"] == "boost"
    assert prov["parameters"] == {"L": 1e-4, "duty": 0.5, "n": 3.0}
    assert all(isinstance(v, float) for v in prov["parameters"].values())
    json.dumps(prov)  # serialisable as is
