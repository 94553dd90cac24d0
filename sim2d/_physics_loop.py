"""The physics loop's state, and its C implementation built on first use.

The simulator's 2 kHz step (leg force, leg and tail motors, chipmunk's step, stance
bookkeeping) runs either in Python (``Simulation._step_python``) or in ``_physics_loop.c``,
which computes the same operations in the same order: the same seed gives the same
trajectory, bit for bit, either way (``tests/test_physics_loop.py``). The C loop takes the
Python one's per-step interpreter work away, about a third of the closed loop's time
(``hopper bench sim``, docs/benchmarks.md).

The C file is compiled with cffi (pymunk's own dependency) the first time a simulation needs
it, into a cache directory (``$HOPPER_CACHE_DIR``, else ``$XDG_CACHE_HOME/hopper`` or
``~/.cache/hopper``), once per source version and Python. That needs a C compiler and the
Python headers; where they are missing, the simulator warns once and runs the Python loop.
``HOPPER_PHYSICS_LOOP=python`` (or ``Simulation(physics_loop="python")``) asks for the Python
loop, ``c`` for the compiled one (an error if it cannot be built), ``auto`` (the default) for
the compiled one where it builds.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import sys
import sysconfig
import tempfile
import warnings
from pathlib import Path
from types import ModuleType

import cffi
from pymunk._chipmunk import ffi as _pymunk_ffi
from pymunk._chipmunk import lib as _pymunk_lib

from ._params import SimParams

__all__ = ["PHYSICS_LOOPS", "STOP_LOG", "STOP_TICK", "new_loop", "resolve_loop"]

PHYSICS_LOOPS = ("auto", "c", "python")
STOP_TICK = 1
"""``hp_run`` returned because the next step starts with a firmware tick (state read)."""
STOP_LOG = 2
"""``hp_run`` returned after a step that ends on a log sample."""

_HERE = Path(__file__).parent
_HEADER = (_HERE / "_physics_loop.h").read_text()
_SOURCE = (_HERE / "_physics_loop.c").read_text()
# No fused multiply-adds: the C loop must round where Python rounds, operation by operation.
_CFLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math"]

_abi_ffi: cffi.FFI | None = None
_compiled: ModuleType | None = None
_compile_error: str | None = None


def _declarations() -> cffi.FFI:
    """The header's declarations, no compiler involved (the Python loop's state)."""
    global _abi_ffi
    if _abi_ffi is None:
        ffi = cffi.FFI()
        ffi.cdef(_HEADER)
        _abi_ffi = ffi
    return _abi_ffi


def _cache_dir() -> Path:
    base = os.environ.get("HOPPER_CACHE_DIR")
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        base = os.path.join(xdg, "hopper")
    return Path(base) / "physics_loop"


def _build() -> ModuleType:
    """Compile (once per source version and Python) and import the C loop."""
    key = "\0".join([_HEADER, _SOURCE, " ".join(_CFLAGS), sys.version, cffi.__version__])
    name = "_hopper_physics_" + hashlib.sha256(key.encode()).hexdigest()[:16]
    folder = _cache_dir()
    target = folder / (name + sysconfig.get_config_var("EXT_SUFFIX"))
    if not target.exists():
        folder.mkdir(parents=True, exist_ok=True)
        work = tempfile.mkdtemp(prefix="build-", dir=folder)
        try:
            ffi = cffi.FFI()
            ffi.cdef(_HEADER)
            ffi.set_source(name, _SOURCE, include_dirs=[str(_HERE)], extra_compile_args=_CFLAGS)
            built = ffi.compile(tmpdir=work, verbose=False)
            os.replace(built, target)  # atomic: another process may be building the same
        finally:
            shutil.rmtree(work, ignore_errors=True)
        for old in folder.glob("_hopper_physics_*"):  # earlier versions' builds
            if old != target:
                old.unlink(missing_ok=True)  # a process that loaded one keeps its mapping
    spec = importlib.util.spec_from_file_location(name, target)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _compiled_loop() -> ModuleType | None:
    """The compiled module, or None (with the reason kept) where it cannot be built."""
    global _compiled, _compile_error
    if _compiled is None and _compile_error is None:
        try:
            _compiled = _build()
        except Exception as e:  # no compiler, no headers, read-only cache: all mean "use Python"
            _compile_error = f"{type(e).__name__}: {e}"
    return _compiled


def resolve_loop(requested: str | None = None) -> str:
    """``"c"`` or ``"python"``: what ``requested`` (or ``$HOPPER_PHYSICS_LOOP``, default
    ``"auto"``) gets on this machine. Raises ValueError on an unknown name and RuntimeError
    when ``"c"`` is asked for and cannot be built."""
    choice = requested or os.environ.get("HOPPER_PHYSICS_LOOP") or "auto"
    if choice not in PHYSICS_LOOPS:
        raise ValueError(f"physics loop must be one of {', '.join(PHYSICS_LOOPS)}, got {choice!r}")
    if choice == "python":
        return "python"
    if _compiled_loop() is not None:
        return "c"
    if choice == "c":
        raise RuntimeError(f"the compiled physics loop cannot be built: {_compile_error}")
    warnings.warn(
        "sim2d: the compiled physics loop cannot be built, so the simulator runs its Python "
        f"loop (the same trajectory, about 1.4x slower): {_compile_error}",
        RuntimeWarning,
        stacklevel=3,
    )
    return "python"


def _address(cdata) -> int:
    return int(_pymunk_ffi.cast("uintptr_t", cdata))


def new_loop(p: SimParams, space, robot, kind: str):
    """``(state, hp_run or None)``: a zeroed loop state with ``p``'s constants for ``kind``
    (``"c"`` or ``"python"``); for ``"c"`` also the chipmunk addresses of ``space`` and
    ``robot``'s bodies, and the compiled ``hp_run``."""
    module = _compiled_loop() if kind == "c" else None
    ffi = module.ffi if module is not None else _declarations()
    L = ffi.new("hp_loop *")
    lp = p.leg
    dt = p.dt
    L.dt, L.every = dt, p.control_every
    L.lmin, L.span = lp.leg_min, lp.leg_max - lp.leg_min
    L.ma0, L.dma, L.ma_e = lp.ma_crouched, lp.ma_extended - lp.ma_crouched, lp.ma_exponent
    L.ma_e1 = lp.ma_exponent + 1.0
    L.k1, L.k2, L.kf = lp.spring_k1, lp.spring_k2, lp.friction
    L.inv_gear = 1.0 / lp.gear_ratio
    L.c_leg, L.v_fric = p.leg_damping, p.leg_friction_speed
    L.i3, L.m_stall = p.leg_motor_inertia, p.leg_motor_stall_torque
    L.m_free = p.leg_motor_free_speed
    L.kp, L.kd = p.leg_motor_kp, p.leg_motor_kd
    L.q_lo, L.q_hi = p.leg_motor_angle_min, p.leg_motor_angle_max
    L.unsat_den = L.i3 + dt * L.kd + dt * dt * L.kp
    L.sat_den = L.i3 + dt * L.m_stall / L.m_free
    L.stall, L.inv_free = p.tail_stall_torque, 1.0 / p.tail_free_speed
    L.m_c, L.m_f, L.m = p.chassis_mass + p.wheel_mass, p.foot_mass, p.total_mass
    if module is None:
        return L, None
    step = "cpHastySpaceStep" if space.threaded else "cpSpaceStep"
    fns = {
        "space_step": step,
        "get_pos": "cpBodyGetPosition",
        "get_vel": "cpBodyGetVelocity",
        "get_angle": "cpBodyGetAngle",
        "get_w": "cpBodyGetAngularVelocity",
        "set_force": "cpBodySetForce",
        "set_torque": "cpBodySetTorque",
    }
    for field, fn in fns.items():
        setattr(L, field, ffi.cast("void *", _address(_pymunk_ffi.addressof(_pymunk_lib, fn))))
    L.space = ffi.cast("void *", _address(space._space))
    L.chassis = ffi.cast("void *", _address(robot.chassis._body))
    L.foot = ffi.cast("void *", _address(robot.foot._body))
    L.wheel = ffi.cast("void *", _address(robot.wheel._body))
    return L, module.lib.hp_run
