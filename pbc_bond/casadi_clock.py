"""casadi's per-call processor-time stamp, made free.

casadi 3.8 times every call its integrators make to their oracle functions (the right-hand
side, its Jacobian; ``OracleFunction::calc_function``) with a ``ScopedTiming`` that reads
``std::clock()`` twice, whatever the options (``record_time`` does not gate it).  On Linux
``clock()`` is the ``clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`` system call, not a vDSO read;
on this project's 2-core machines it costs ~1 µs, and a PBC event (5 000-11 000 CVODES steps,
~1.4 right-hand sides per step) spends about a third of its time there (docs/benchmarks.md).

:func:`install` rebinds the one import of ``clock`` in the loaded ``libcasadi`` (its GOT slot)
to a C function that reports processor time as unavailable, ``(clock_t)-1`` (C11 7.27.2.1).
casadi's ``t_proc`` statistics then read 0; its wall-time statistics, every number it computes
and every other library's ``clock`` are untouched.  The slot is written only if it holds exactly
libc's ``clock``; without gcc, on a platform other than 64-bit little-endian ELF, or with
``PBC_BOND_CASADI_CPU_CLOCK=1`` in the environment nothing is changed (same results, slower).
Forked workers inherit the rebinding; :mod:`pbc_bond.executors` installs it in spawned ones.
"""
from __future__ import annotations

import ctypes
import os
import shutil
import struct
import subprocess
import sys
import tempfile

#: the environment variable that keeps casadi's processor-time stamps (``1``)
KEEP_ENV = "PBC_BOND_CASADI_CPU_CLOCK"

_SHIM_SOURCE = "#include <time.h>\nclock_t pbc_bond_clock_unavailable(void) { return (clock_t)-1; }\n"
_SHT_RELA, _SHT_DYNSYM = 4, 11
_state: dict = {"tried": False, "installed": False, "reason": "not tried", "shim": None}


def status() -> tuple[bool, str]:
    """``(installed, reason)``: whether casadi's ``clock`` import is rebound, and why (not)."""
    return _state["installed"], _state["reason"]


def install() -> bool:
    """Rebind libcasadi's ``clock`` to :data:`the shim <_SHIM_SOURCE>` once per process.

    Returns whether it is rebound.  Idempotent and cheap after the first call; never raises
    (a failure leaves casadi as it was and is kept in :func:`status`).
    """
    if _state["tried"]:
        return _state["installed"]
    _state["tried"] = True
    try:
        _state["installed"], _state["reason"] = _rebind()
    except Exception as exc:  # any surprise: leave casadi as it is
        _state["installed"], _state["reason"] = False, f"{type(exc).__name__}: {exc}"
    return _state["installed"]


def _rebind() -> tuple[bool, str]:
    if os.environ.get(KEEP_ENV) == "1":
        return False, f"{KEEP_ENV}=1"
    if not sys.platform.startswith("linux") or struct.calcsize("P") != 8 or sys.byteorder != "little":
        return False, "not 64-bit little-endian Linux"
    import casadi  # noqa: F401  (loads libcasadi)
    lib, perms = _loaded("libcasadi.so")
    if lib is None:
        return False, "libcasadi is not mapped in this process"
    if shutil.which("gcc") is None:
        return False, "no gcc to build the shim"
    slot_vaddr, anchor_name, anchor_vaddr = _clock_slot(lib)
    if slot_vaddr is None:
        return False, f"{os.path.basename(lib)} imports no clock"
    handle = ctypes.CDLL(lib, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    bias = ctypes.cast(getattr(handle, anchor_name), ctypes.c_void_p).value - anchor_vaddr
    slot = bias + slot_vaddr
    libc_clock = ctypes.cast(ctypes.CDLL(None).clock, ctypes.c_void_p).value
    current = ctypes.c_void_p.from_address(slot).value
    if current != libc_clock:
        return False, "libcasadi's clock slot does not hold libc's clock (lazy binding or already rebound)"
    shim = _build_shim()
    target = ctypes.cast(shim.pbc_bond_clock_unavailable, ctypes.c_void_p).value
    _write_pointer(slot, target, perms(slot))
    _state["shim"] = shim  # keep the shim loaded
    return True, f"{os.path.basename(lib)}: clock -> (clock_t)-1"


def _loaded(name: str):
    """The path of the mapped library whose file name starts with ``name`` and a function giving
    the ``rwxp`` permissions of the mapping that holds an address."""
    maps = []
    path = None
    with open("/proc/self/maps") as f:
        for line in f:
            parts = line.split()
            lo, hi = (int(v, 16) for v in parts[0].split("-"))
            maps.append((lo, hi, parts[1]))
            if len(parts) >= 6 and os.path.basename(parts[5]).startswith(name):
                path = path or parts[5]

    def perms(addr: int) -> str:
        for lo, hi, p in maps:
            if lo <= addr < hi:
                return p
        raise RuntimeError(f"address {addr:#x} is not mapped")
    return path, perms


def _clock_slot(path: str) -> tuple[int | None, str, int]:
    """The link-time address of ``path``'s relocation slot for ``clock`` and one defined dynamic
    symbol (name, address) to find the library's load bias with."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise RuntimeError("not a 64-bit little-endian ELF file")
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    dynsym_index = next(i for i, s in enumerate(sections) if s[1] == _SHT_DYNSYM)
    dynsym, dynstr = sections[dynsym_index], sections[sections[dynsym_index][6]]

    def symbol(k: int) -> tuple[str, int, int]:
        name_off, _info, _other, shndx, value, _size = struct.unpack_from("<IBBHQQ", data, dynsym[4] + 24 * k)
        start = dynstr[4] + name_off
        return data[start:data.index(b"\0", start)].decode(), shndx, value

    anchor = next((name, value) for name, shndx, value in (symbol(k) for k in range(dynsym[5] // 24))
                  if shndx != 0 and value and name == "_ZN6casadi6FStats3ticEv")
    for s in sections:
        if s[1] != _SHT_RELA or s[6] != dynsym_index:
            continue
        for off in range(s[4], s[4] + s[5], 24):
            r_offset, r_info = struct.unpack_from("<QQ", data, off)
            if r_info >> 32 and symbol(r_info >> 32)[0] == "clock":
                return r_offset, anchor[0], anchor[1]
    return None, anchor[0], anchor[1]


def _build_shim() -> ctypes.CDLL:
    """Compile and load the shim (the file is removed once it is mapped)."""
    with tempfile.TemporaryDirectory(prefix="pbc_bond_clock_") as d:
        src, out = os.path.join(d, "clock.c"), os.path.join(d, "clock.so")
        with open(src, "w") as f:
            f.write(_SHIM_SOURCE)
        subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", out, src], check=True, capture_output=True)
        return ctypes.CDLL(out)


def _write_pointer(addr: int, value: int, perms: str) -> None:
    """Write one pointer at ``addr``, lifting a read-only (RELRO) page's protection around it."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    page = os.sysconf("SC_PAGE_SIZE")
    start = addr & ~(page - 1)
    length = (addr + 8 - start + page - 1) // page * page
    prot = (1 if perms[0] == "r" else 0) | (2 if perms[1] == "w" else 0) | (4 if perms[2] == "x" else 0)
    if not prot & 2 and libc.mprotect(start, length, prot | 2):
        raise OSError(ctypes.get_errno(), "mprotect")
    ctypes.c_void_p.from_address(addr).value = value
    if not prot & 2 and libc.mprotect(start, length, prot):
        raise OSError(ctypes.get_errno(), "mprotect")
