"""casadi's per-call clock() rebound: the same numbers, no processor-time stamps, nothing else touched."""
import json
import os
import shutil
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux") or shutil.which("gcc") is None,
                                reason="the rebinding needs Linux and gcc (CI installs gcc)")

# a diode-clamped RC charged through a switching source: thousands of right-hand sides, a
# Jacobian now and then; prints the trajectory's bits, the rebinding's status and casadi's stats
PROBE = r"""
import ctypes, json
import numpy as np
from pbc_bond import Model, casadi_clock
from pbc_bond.simulate import SolverOptions
from pbc_bond.components.electrical import Capacitor, Circuit, Diode, Resistor, VoltageSource
c = Circuit("rdc")
c.add(VoltageSource("V", 5.0), "a", "0")
c.add(Resistor("R", 100.0), "a", "b")
c.add(Diode("D", g_on=10.0, g_off=1e-6, v_f=0.6, width=0.01), "b", "c")
c.add(Capacitor("C", 1e-4), "c", "0")
m = Model(c)
o = SolverOptions(1e-10, 1e-12, 100000, None)
g = np.linspace(0, 0.05, 11)
tr = m.trajectory(m.parameters({}), g, o, quad=False)
st = m.integrator(g, o, quad=False).stats()
print(json.dumps({"x": [float(v).hex() for v in np.ravel(tr.x)], "status": casadi_clock.status(),
                  "t_proc": sum(v for k, v in st.items() if k.startswith("t_proc")),
                  "t_wall": sum(v for k, v in st.items() if k.startswith("t_wall")),
                  "rhs": st["nfevals"], "libc_clock": ctypes.CDLL(None).clock(),
                  "again": casadi_clock._rebind()}))
"""


def _probe(tmp_path, keep: bool, path: str | None = None) -> dict:
    env = dict(os.environ)
    env.pop("PBC_BOND_CASADI_CPU_CLOCK", None)
    if keep:
        env["PBC_BOND_CASADI_CPU_CLOCK"] = "1"
    if path is not None:
        env["PATH"] = path
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_rebinding_changes_no_number_and_only_casadis_processor_time(tmp_path):
    fast, kept = _probe(tmp_path, keep=False), _probe(tmp_path, keep=True)
    assert fast["status"][0] is True, fast["status"]
    assert kept["status"] == [False, "PBC_BOND_CASADI_CPU_CLOCK=1"]
    assert fast["x"] == kept["x"]  # bit for bit
    assert fast["rhs"] == kept["rhs"] > 100
    assert fast["t_proc"] == 0.0 and fast["t_wall"] > 0.0  # casadi's wall-time statistics still count
    assert fast["libc_clock"] > 0  # a caller outside libcasadi still gets libc's clock()
    assert fast["again"][0] is False and "does not hold libc's clock" in fast["again"][1]  # never written twice


def test_without_gcc_casadi_is_left_as_it_was(tmp_path):
    no_gcc = _probe(tmp_path, keep=False, path=str(tmp_path))  # python by its full path, no gcc on PATH
    assert no_gcc["status"] == [False, "no gcc to build the shim"]
    assert no_gcc["x"] == _probe(tmp_path, keep=True)["x"]


def test_a_pointer_is_written_into_a_read_only_page_and_the_page_stays_read_only():
    import ctypes
    import mmap

    from pbc_bond import casadi_clock
    page = mmap.mmap(-1, mmap.PAGESIZE, prot=mmap.PROT_READ | mmap.PROT_WRITE)
    addr = ctypes.addressof(ctypes.c_char.from_buffer(page))
    libc = ctypes.CDLL(None)
    libc.mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    assert libc.mprotect(addr, mmap.PAGESIZE, mmap.PROT_READ) == 0
    perms = lambda: next(p for lo, hi, p, _ in _anonymous_maps() if lo <= addr < hi)
    assert perms().startswith("r--")
    assert casadi_clock._write_pointer(addr + 16, 0x1234, perms()) is True
    assert ctypes.c_void_p.from_address(addr + 16).value == 0x1234
    assert perms().startswith("r--")


def _anonymous_maps():
    with open("/proc/self/maps") as f:
        for line in f:
            parts = line.split(maxsplit=5)
            lo, hi = (int(v, 16) for v in parts[0].split("-"))
            yield lo, hi, parts[1], parts[5].strip() if len(parts) > 5 else ""
