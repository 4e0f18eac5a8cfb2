"""The native stepping loop, Python side: ``orchestration/cosim/native/steps.c`` through ctypes.

With FMUs, a base step of the Python loop (:mod:`orchestration.cosim.coupling`) is about 15 ctypes
calls (gather, ``fmi2SetReal``, ``fmi2DoStep``, ``fmi2GetReal`` and a check per instance); the C
loop makes the same calls with the same doubles in the same order for a whole chunk of base
steps, so that they become one ctypes call per chunk. This module holds what that takes:

* :class:`BpEntry`, :class:`BpPlan`, :class:`BpFailure`: the C structures ``bp_entry``,
  ``bp_plan``, ``bp_failure`` of ``steps.c`` (their sizes are checked against the library's
  ``bp_layout``), and the failure kinds and calls it reports (:data:`STOPPED`, ...);
* :func:`library`: ``bp_run``, compiled with the system's C compiler on first use into the FMU
  loader's cache folder (:func:`compiled_library`, :mod:`orchestration.cosim.ccompile`), or None
  with one warning per process when it cannot be built or loaded (the Python loop then steps);
* :func:`bp_entry`: a due instance's C entry, read from the very calls its simulator's
  ``hot_calls`` bound (:func:`c_call`), or None when they are not plain bound C functions;
* :class:`NativeSteps`: the plan's entries and the layout's arrays as one ``bp_plan``, and
  ``run(n0, n1)``; :meth:`NativeSteps.record`: the recorded rows copied by the C loop;
* :func:`row_formatter`: ``bp_format_row`` and ``bp_format_rows``, the results file's lines
  with each double as ``repr`` writes it (Ryu; :func:`ryu_tables` are its exact tables), for
  :class:`orchestration.cosim.results_writer.ResultsWriter`.

:class:`orchestration.cosim.algorithm.Algorithm` decides whether a plan steps natively, cuts the run
into chunks (ending at every recording instant unless the C loop records), and raises for a
reported failure what the Python loop raises there; the Python loop stays for the tail, the
timed loops and whatever is not a bound C function. The design, the GIL and the
measurements: docs/performance.md, "The native stepping loop". ``BIPLANE_NO_NATIVE_STEPS=1``
(:data:`NO_NATIVE_ENV`) turns it off.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import platform
import sys
import tempfile
import warnings
from _ctypes import CFuncPtr
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .ccompile import compile_library, compiler

if TYPE_CHECKING:
    from .plan import Call
    from .simulator import StopFlag

#: The C source of the native stepping loop.
SOURCE = Path(__file__).resolve().parent / "native" / "steps.c"
#: How it is compiled. ``-ffp-contract=off``: ``t0 + n * h`` is never fused into one FMA (what
#: Python computes is a rounded product, then a rounded sum).
FLAGS = ["-std=c99", "-O2", "-shared", "-fPIC", "-ffp-contract=off", "-fvisibility=hidden",
         "-Wall", "-Wextra"]
#: ``BIPLANE_NO_NATIVE_STEPS=1`` steps in Python even where the native loop could.
NO_NATIVE_ENV = "BIPLANE_NO_NATIVE_STEPS"
#: Why ``bp_run`` returned before the end of its chunk (``bp_failure.kind``; FULL: no room for
#: the row after step ``n - 1``, which is done, its row not recorded).
STOPPED, CALL_FAILED, NON_FINITE, FULL = 1, 2, 3, 4
#: The failed call (``bp_failure.call``: 0, 1, 2).
FUNCTIONS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
_I64, _PTR, _DBL = ctypes.c_int64, ctypes.c_void_p, ctypes.c_double


class BpEntry(ctypes.Structure):
    """``bp_entry``: one instance, its bound calls, buffers, step and ratio."""

    _fields_ = [("component", _PTR), ("set_real", _PTR), ("do_step", _PTR), ("get_real", _PTR),
                ("in_vr", _PTR), ("n_in", _I64), ("take", _PTR), ("in_buf", _PTR),
                ("out_vr", _PTR), ("n_out", _I64), ("out", _PTR), ("step", _DBL),
                ("ratio", _I64)]


class BpPlan(ctypes.Structure):
    """``bp_plan``: what the C loop steps.

    The entries in stepping order, the time grid, Y, the held tables' changes, the stop flag and the
    recording (every ``rec_every`` steps, ``n_rec`` columns from ``rec_src`` into ``rows``).
    """

    _fields_ = [("entries", _PTR), ("n_entries", _I64), ("jacobi", _I64), ("t0", _DBL),
                ("h", _DBL), ("Y", _PTR), ("n_outputs", _I64), ("change_step", _PTR),
                ("change_slot", _PTR), ("change_value", _PTR), ("n_changes", _I64),
                ("stop", _PTR), ("rec_every", _I64), ("n_rec", _I64), ("rec_src", _PTR),
                ("rows", _PTR), ("rows_cap", _I64), ("rows_done", _I64)]


class BpFailure(ctypes.Structure):
    """``bp_failure``: why and where ``bp_run`` stopped early.

    Entry -1 is Jacobi's check of all outputs.
    """

    _fields_ = [("kind", _I64), ("n", _I64), ("entry", _I64), ("call", _I64), ("status", _I64)]


class Bp3Instance(ctypes.Structure):
    """``bp3_instance``: an FMI 3.0 instance and its three calls, the component of the shims."""

    _fields_ = [("instance", _PTR), ("set", _PTR), ("do_step", _PTR), ("get", _PTR),
                ("terminate", _I64)]


#: (bp_run called with the GIL held, bp_run releasing it, bp_format_row, bp_format_rows), or
#: the reason it is unavailable; None until first asked (one compile per process)
_native: tuple[Any, Any, Any, Any] | str | None = None
#: the warning that it is unavailable was given (once per process)
_warned = False
#: Ryu's tables as the library reads them (kept alive while it may)
_tables: tuple[np.ndarray, np.ndarray] | None = None


def library(warn: bool = True) -> tuple[Any, Any] | None:
    """``bp_run`` of the native loop's library, compiled into the cache on first use, or None.

    Through ctypes.PyDLL the GIL is held, through ctypes.CDLL released. None when it cannot be built
    or loaded here (with one warning per process, unless ``warn`` is False).
    """
    loaded = _load()
    if isinstance(loaded, tuple):
        return loaded[0], loaded[1]
    global _warned
    if warn and not _warned:
        _warned = True
        warnings.warn(f"the native stepping loop is not available ({loaded}); stepping in "
                      f"Python (slower, same results)", RuntimeWarning, stacklevel=3)
    return None


#: ``(bp3_set, bp3_do, bp3_get)``, or False when unavailable; None until first asked
_shims: tuple[Any, Any, Any] | bool | None = None


def fmi3_shims() -> tuple[Any, Any, Any] | None:
    """``(bp3_set, bp3_do, bp3_get)``: the FMI 3.0 shims of ``steps.c``, or None.

    Each takes a :class:`Bp3Instance` as its component and FMI 2.0's arguments
    (``bp3_set(c, vr, n, values)``, ``bp3_do(c, t, h, no_set_prior_state)``, ``bp3_get``) and
    makes the FMI 3.0 call, so that an FMI 3.0 instance's hot calls are plain bound C functions
    the native loop steps. Fresh ctypes function objects without ``argtypes`` (returning int),
    from the library loaded releasing the GIL. None (silently) when the library cannot be built
    or loaded here, or the native code is switched off (:data:`NO_NATIVE_ENV`).

    Returns
    -------
    tuple of three ctypes functions, or None
    """
    global _shims
    if os.environ.get(NO_NATIVE_ENV, "") not in ("", "0"):
        return None
    if _shims is None:
        _shims = False
        if isinstance(_load(), tuple):
            lib = ctypes.CDLL(str(compiled_library()))
            lib.bp_layout.restype = _I64
            lib.bp_layout.argtypes = [_I64]
            if lib.bp_layout(3) == ctypes.sizeof(Bp3Instance):
                fns = []
                for name in ("bp3_set", "bp3_do", "bp3_get"):
                    fn = lib[name]
                    fn.restype = ctypes.c_int
                    fns.append(fn)
                _shims = (fns[0], fns[1], fns[2])
    return _shims if isinstance(_shims, tuple) else None


def row_formatter() -> tuple[Any, Any] | None:
    """``(bp_format_row, bp_format_rows)`` of the library (the GIL held), or None.

    They write the results file's lines, each double as ``repr`` writes it (``format_row(t,
    row_address, n, out_address)`` and ``format_rows(values_address, n_rows, n_cols, out_address)``
    return the bytes written; 25 bytes a number at most). None (silently: ``repr`` then writes them)
    when the library cannot be built or loaded here.
    """
    loaded = _load()
    return (loaded[2], loaded[3]) if isinstance(loaded, tuple) else None


def _load() -> tuple[Any, Any, Any, Any] | str:
    """The library's functions (compiled and loaded on first use), or why not."""
    global _native, _tables
    if _native is None:
        try:
            path = compiled_library()
            run = []
            if _tables is None:
                _tables = ryu_tables()
            for kind in (ctypes.PyDLL, ctypes.CDLL):
                lib = kind(str(path))
                lib.bp_layout.restype = _I64
                lib.bp_layout.argtypes = [_I64]
                sizes = [lib.bp_layout(i) for i in range(3)]
                want = [ctypes.sizeof(t) for t in (BpEntry, BpPlan, BpFailure)]
                if sizes != want:
                    raise OSError(f"{path}: structure sizes {sizes}, expected {want}")
                fn = lib.bp_run
                fn.restype = _I64
                fn.argtypes = [ctypes.POINTER(BpPlan), _I64, _I64, ctypes.POINTER(BpFailure)]
                run.append(fn)
            lib.bp_tables.restype = _I64
            lib.bp_tables.argtypes = [_PTR, _PTR]
            if lib.bp_tables(*(t.ctypes.data for t in _tables)) != 326342:
                raise OSError(f"{path}: unexpected table sizes")
            held = ctypes.PyDLL(str(path))
            fmt_row, fmt_rows = held.bp_format_row, held.bp_format_rows
            fmt_row.restype = fmt_rows.restype = _I64
            fmt_row.argtypes = [_DBL, _PTR, _I64, _PTR]
            fmt_rows.argtypes = [_PTR, _I64, _I64, _PTR]
            _native = (run[0], run[1], fmt_row, fmt_rows)
        except (OSError, RuntimeError) as e:
            _native = str(e)
    return _native


def ryu_tables() -> tuple[np.ndarray, np.ndarray]:
    """Ryu's tables for ``steps.c``'s number formatting, exact (Python integers).

    ``5**i`` to 125 bits (its top 125 bits, or shifted up to 125 bits), i < 326, and
    ``2**(bits(5**q) - 1 + 125) // 5**q + 1``, q < 342; each row (low 64 bits, high 64 bits).
    """
    mask = (1 << 64) - 1
    pow5, inv = [], []
    p = 1                                   # 5**i
    for i in range(342):
        if i < 326:
            shift = p.bit_length() - 125
            v = p >> shift if shift >= 0 else p << -shift
            pow5.append((v & mask, v >> 64))
        v = (1 << (p.bit_length() - 1 + 125)) // p + 1
        inv.append((v & mask, v >> 64))
        p *= 5
    return np.array(pow5, dtype=np.uint64), np.array(inv, dtype=np.uint64)


def cache_dir() -> Path:
    """Where the compiled loop is kept: the FMU loader's cache folder, else a temporary one.

    The cache folder is ``$BIPLANE_FMU_CACHE``, ``$XDG_CACHE_HOME/biplane-cosim`` or
    ``~/.cache/biplane-cosim``; else one in the temporary folder.
    """
    env = os.environ
    if env.get("BIPLANE_FMU_CACHE"):
        candidates = [Path(env["BIPLANE_FMU_CACHE"])]
    elif env.get("XDG_CACHE_HOME"):
        candidates = [Path(env["XDG_CACHE_HOME"]) / "biplane-cosim"]
    else:
        candidates = [Path.home() / ".cache" / "biplane-cosim"]
    candidates.append(Path(tempfile.gettempdir()) / f"biplane-cosim-{os.getuid()}")
    for folder in candidates:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            if os.access(folder, os.W_OK):
                return folder
        except OSError:
            continue
    raise OSError(f"no writable cache folder for the native stepping loop ({candidates})")


def compiled_library() -> Path:
    """The library, from the cache or compiled into it.

    It is named by a digest of the source, the compiler command and the platform, so a changed
    source or compiler is a new file. Raises OSError or RuntimeError
    (:class:`orchestration.cosim.ccompile.CompileError`) with the reason (no compiler, a compile
    error).

    Compiled by :func:`orchestration.cosim.ccompile.compile_library` (the compiler killed and waited
    for on an interruption) into a temporary file beside the target, then moved into place
    atomically, so concurrent runs at worst compile it twice.
    """
    if not sys.platform.startswith("linux") and sys.platform != "darwin":
        raise RuntimeError(f"no native stepping loop on {sys.platform}")
    cc = compiler()
    source = SOURCE.read_bytes().replace(b"\r\n", b"\n")
    key = "\0".join([cc, *FLAGS, sys.platform, platform.machine()]).encode()
    digest = hashlib.sha256(source + b"\0" + key).hexdigest()[:16]
    target = cache_dir() / f"native-steps-{digest}.so"
    if target.is_file():
        return target
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    os.close(fd)
    try:
        compile_library(SOURCE, Path(tmp), FLAGS, ["-lm"], cc=cc)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def c_call(call: Any, n_args: int) -> tuple[int, tuple[Any, ...]] | None:
    """``(address, arguments)`` of a hot call that is a C function bound to its arguments, or None.

    The call must be bound to ``n_args`` ctypes arguments (``functools.partial`` of a ctypes
    function object, as :meth:`~orchestration.cosim.fmu_instance.FmuInstance.hot_calls` makes them).
    """
    if (not isinstance(call, functools.partial) or call.keywords or len(call.args) != n_args
            or not isinstance(call.func, CFuncPtr)):
        return None
    return int(ctypes.cast(call.func, ctypes.c_void_p).value or 0), call.args


def bp_entry(c: Call, clock: ctypes.c_double) -> BpEntry | None:
    """The C loop's entry for one due instance, or None.

    Exactly the calls its hot calls bound (the same functions, component, value references, buffers
    and step); None if they are not plain bound C functions over the layout's buffers (the Python
    loop then steps).
    """
    set_in, do, get, step, e = c.set_in, c.do, c.get, c.step, c.entry
    d = c_call(do, 4)
    if d is None or d[1][1] is not clock or d[1][2].value != step or d[1][3].value != 1:
        return None
    component = d[1][0].value
    be = BpEntry(component=component, do_step=d[0], step=step, ratio=e.ratio)
    for call, buf, count in ((set_in, e.in_buf, len(e.take) if e.take is not None else 0),
                             (get, e.out, len(e.out))):
        if call is None:
            continue
        f = c_call(call, 4)
        if f is None or f[1][0].value != component or f[1][2].value != count or \
                f[1][3].value != buf.ctypes.data or count == 0:
            return None
        if buf is e.in_buf:
            be.set_real, be.in_vr, be.n_in, be.in_buf = f[0], f[1][1].value, count, f[1][3]
        else:
            be.get_real, be.out_vr, be.n_out, be.out = f[0], f[1][1].value, count, f[1][3]
    if (set_in is None) != (e.take is None) or (get is None) != (len(e.out) == 0):
        return None
    return be


class NativeSteps:
    """The plan's steps as the C loop's structures, with the arrays made for them.

    ``bp_plan``, one ``bp_entry`` per instance in stepping order, ``calls[i]`` the plan's call of
    ``entries[i]``; the arrays made for them are kept alive here (Y and the instances' buffers are
    the layout's). ``run(n0, n1)`` steps (returns the step reached), :attr:`failure` says why a
    chunk stopped early.

    Parameters
    ----------
    run : the ``bp_run`` of :func:`library` to call (the GIL held or released)
    calls, entries : the plan's calls in stepping order and their :func:`bp_entry`
    changes : the held time tables' changes, (base step, slot of Y, value), by step
    jacobi : Jacobi (else Gauss-Seidel)
    t0, h : the start time and the base step, s
    Y : the layout's outputs array (the time tables' slots after the first ``n_outputs``)
    """

    def __init__(self, run: Any, calls: list[Call], entries: list[BpEntry],
                 changes: list[tuple[int, int, float]], *, jacobi: bool, t0: float, h: float,
                 Y: np.ndarray, n_outputs: int):
        self.calls = calls
        self.entries = (BpEntry * len(calls))(*entries)
        self._keep: list[Any] = []
        for c, be in zip(calls, self.entries):
            if c.entry.take is not None:
                take = np.ascontiguousarray(c.entry.take, dtype=np.int64)
                self._keep.append(take)
                be.take = take.ctypes.data
        steps = np.array([c[0] for c in changes], dtype=np.int64)
        slots = np.array([c[1] for c in changes], dtype=np.int64)
        values = np.array([c[2] for c in changes], dtype=np.float64)
        self._keep += [steps, slots, values]
        self.plan = BpPlan(ctypes.addressof(self.entries), len(calls), 1 if jacobi else 0, t0,
                           h, Y.ctypes.data, n_outputs, steps.ctypes.data, slots.ctypes.data,
                           values.ctypes.data, len(changes), None)
        self.failure = BpFailure()
        plan_ref, failure_ref = ctypes.byref(self.plan), ctypes.byref(self.failure)

        def steps_(n0: int, n1: int) -> int:
            return run(plan_ref, n0, n1, failure_ref)
        self.run = steps_
        self._stop: Any = None
        #: the rows ``run`` recorded (:meth:`record`): ``rows[:plan.rows_done]``
        self.rows = np.empty((0, 1))

    def record(self, every: int, sources: list[int], capacity: int) -> None:
        """Let ``run`` record a row after every step ``n`` with ``(n + 1) % every == 0`` (0: none).

        The rows go into :attr:`rows`, room for ``capacity`` rows per call: the time, then the
        values at ``sources`` (the addresses of the recorded columns' slots of Y and U).
        """
        if every and len(self.rows) < capacity:
            self.rows = np.zeros((capacity, 1 + len(sources)))
            src = np.array(sources, dtype=np.uintp)
            self._keep.append(src)
            self.plan.rec_src, self.plan.n_rec = src.ctypes.data, len(sources)
            self.plan.rows, self.plan.rows_cap = self.rows.ctypes.data, capacity
        self.plan.rec_every = every

    def watch(self, stop: StopFlag) -> None:
        """Let the C loop read the stop flag before every base step when it is C memory.

        C memory is a ctypes array of ints, as the master's; else the flag is read between chunks
        only.
        """
        if stop is not self._stop:
            self._stop = stop
            self.plan.stop = (ctypes.addressof(stop)
                              if isinstance(stop, ctypes.Array) and stop._type_ is ctypes.c_int
                              else None)
