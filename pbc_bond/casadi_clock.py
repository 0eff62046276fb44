"""casadi's per-call processor-time stamp, made free.

casadi 3.8 times every call its integrators make to their oracle functions (the right-hand
side, its Jacobian; ``OracleFunction::calc_function``) with a ``ScopedTiming`` that reads
``std::clock()`` twice, whatever the options (``record_time`` does not gate it).  On Linux
``clock()`` is the ``clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`` system call, not a vDSO read;
on this project's 2-core machines it costs ~1 µs, and a PBC event (5 000-11 000 CVODES steps,
~1.4 right-hand sides per step) spends over 40 % of its time there (docs/benchmarks.md).

:func:`install` rebinds the one import of ``clock`` in the loaded ``libcasadi`` (its GOT slot)
to a C function that reports processor time as unavailable, ``(clock_t)-1`` (C11 7.27.2.1).
casadi's ``t_proc`` statistics then read 0 -- for every casadi Function of the process, a user's
own ``nlpsol`` included, from the first :class:`~pbc_bond.Model` on, for the rest of the process.
Its wall-time statistics, every number it computes and every other library's ``clock`` are
untouched.  A slot is written only if it lies in a mapping of the loaded library and holds exactly
libc's ``clock``; without gcc, on a platform other than 64-bit little-endian x86-64 or aarch64
Linux, or with ``PBC_BOND_CASADI_CPU_CLOCK=1`` in the environment before the first model, nothing
is changed (same results, slower).  Forked workers inherit the rebinding;
:mod:`pbc_bond.executors` installs it in spawned ones.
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
_MACHINES = {62: "x86-64", 183: "aarch64"}  # ELF e_machine values whose relocation layout this reads
#: a symbol libcasadi defines, to find its load bias with (the timer whose clock() calls this rebinds)
_ANCHOR = "_ZN6casadi6FStats3ticEv"
_GCC_TIMEOUT_S = 60
_state: dict = {"tried": False, "installed": False, "reason": "not tried", "shim": None}


def status() -> tuple[bool, str]:
    """``(installed, reason)``: whether casadi's ``clock`` import is rebound, and why (not)."""
    return _state["installed"], _state["reason"]


def install() -> bool:
    """Rebind libcasadi's ``clock`` to the shim (``(clock_t)-1``) once per process.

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
    maps = _mappings()
    lib = next((path for _, _, _, path in maps if os.path.basename(path).startswith("libcasadi.so")), None)
    if lib is None:
        return False, "libcasadi is not mapped in this process"
    if shutil.which("gcc") is None:
        return False, "no gcc to build the shim"
    found = _clock_slots(lib)
    if isinstance(found, str):
        return False, f"{os.path.basename(lib)}: {found}"
    slots_vaddr, anchor_vaddr = found
    handle = ctypes.CDLL(lib, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    bias = ctypes.cast(getattr(handle, _ANCHOR), ctypes.c_void_p).value - anchor_vaddr
    libc_clock = ctypes.cast(ctypes.CDLL(None).clock, ctypes.c_void_p).value
    slots = []
    for vaddr in slots_vaddr:
        slot = bias + vaddr
        region = next(((lo, hi, perms) for lo, hi, perms, path in maps if path == lib and lo <= slot < hi - 7), None)
        if region is None or region[2][0] != "r":  # never read an address the file's layout does not map
            return False, f"{os.path.basename(lib)}'s clock slot is not in its readable mappings (file replaced?)"
        if ctypes.c_void_p.from_address(slot).value != libc_clock:
            return False, "libcasadi's clock slot does not hold libc's clock (lazy binding or already rebound)"
        slots.append((slot, region[2]))
    shim = _build_shim()
    _state["shim"] = shim  # keep the shim loaded
    target = ctypes.cast(shim.pbc_bond_clock_unavailable, ctypes.c_void_p).value
    for k, (slot, perms) in enumerate(slots):
        try:
            restored = _write_pointer(slot, target, perms)
        except OSError as exc:
            if k == 0:
                raise
            return True, f"{os.path.basename(lib)}: {k} of {len(slots)} clock slots rebound ({exc})"
        if not restored:
            return True, f"{os.path.basename(lib)}: clock -> (clock_t)-1, but its page stayed writable"
    return True, f"{os.path.basename(lib)}: clock -> (clock_t)-1 ({len(slots)} slot{'s' if len(slots) > 1 else ''})"


def _mappings() -> list[tuple[int, int, str, str]]:
    """``(start, end, rwxp, path)`` of this process's file mappings (deleted files left out)."""
    out = []
    with open("/proc/self/maps") as f:
        for line in f:
            parts = line.rstrip("\n").split(maxsplit=5)
            if len(parts) < 6 or parts[5].endswith(" (deleted)"):
                continue
            lo, hi = (int(v, 16) for v in parts[0].split("-"))
            out.append((lo, hi, parts[1], parts[5]))
    return out


def _clock_slots(path: str) -> tuple[list[int], int] | str:
    """The link-time addresses of ``path``'s relocation slots for ``clock`` and of :data:`_ANCHOR`
    (to find the load bias with), or why not."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        return "not a 64-bit little-endian ELF file"
    machine, = struct.unpack_from("<H", data, 0x12)
    if machine not in _MACHINES:
        return f"ELF machine {machine} is not {' or '.join(_MACHINES.values())}"
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    dynsym_index = next((i for i, s in enumerate(sections) if s[1] == _SHT_DYNSYM), None)
    if dynsym_index is None:
        return "no dynamic symbol table in its section headers"
    dynsym, dynstr = sections[dynsym_index], sections[sections[dynsym_index][6]]

    def symbol(k: int) -> tuple[str, int, int]:
        name_off, _info, _other, shndx, value, _size = struct.unpack_from("<IBBHQQ", data, dynsym[4] + 24 * k)
        start = dynstr[4] + name_off
        return data[start:data.index(b"\0", start)].decode(), shndx, value

    anchor = next((value for name, shndx, value in (symbol(k) for k in range(dynsym[5] // 24))
                   if shndx != 0 and value and name == _ANCHOR), None)
    if anchor is None:
        return f"defines no {_ANCHOR} (another casadi version?)"
    slots = []
    for s in sections:
        if s[1] != _SHT_RELA or s[6] != dynsym_index:
            continue
        for off in range(s[4], s[4] + s[5], 24):
            r_offset, r_info = struct.unpack_from("<QQ", data, off)
            if r_info >> 32 and symbol(r_info >> 32)[0] == "clock":
                slots.append(r_offset)
    return (slots, anchor) if slots else "imports no clock"


def _build_shim() -> ctypes.CDLL:
    """Compile and load the shim (the file is removed once it is mapped)."""
    with tempfile.TemporaryDirectory(prefix="pbc_bond_clock_") as d:
        src, out = os.path.join(d, "clock.c"), os.path.join(d, "clock.so")
        with open(src, "w") as f:
            f.write(_SHIM_SOURCE)
        subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", out, src], check=True, capture_output=True,
                       timeout=_GCC_TIMEOUT_S)
        return ctypes.CDLL(out)


def _write_pointer(addr: int, value: int, perms: str) -> bool:
    """Write one pointer at ``addr`` (8-byte aligned: one store), lifting a read-only (RELRO) page's
    protection around it.  Returns whether the page's protection is as it was."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    page = os.sysconf("SC_PAGE_SIZE")
    start = addr & ~(page - 1)
    length = (addr + 8 - start + page - 1) // page * page
    prot = (1 if perms[0] == "r" else 0) | (2 if perms[1] == "w" else 0) | (4 if perms[2] == "x" else 0)
    if not prot & 2 and libc.mprotect(start, length, prot | 2):
        raise OSError(ctypes.get_errno(), "mprotect")
    ctypes.c_void_p.from_address(addr).value = value
    return bool(prot & 2) or libc.mprotect(start, length, prot) == 0
