"""The one compilation policy for per-tick kernels.

A 1 kHz lockstep leaves tens of microseconds per tick for all the maths; numpy's per-call overhead on
3- to 50-element arrays alone costs more than that, so every per-tick equation is a numba kernel.
``cache=True`` keeps the compiled code on disk (:func:`cache_dir`), so only the first process compiles.
No kernel compiles when its module is imported (each compiles on first use), so importing every
implementation of a role to know its modes (quad_msgs_py.registry) compiles nothing, and a bad
parameter is refused before any compilation.
Strict IEEE semantics (no fastmath) keep the offline runner and the node graph bit-identical.
"""
import hashlib
import importlib.util
import os
import sys
from pathlib import Path
from typing import Mapping

import numpy as np
import numba
from numba import njit, types
from numba.core.caching import UserProvidedCacheLocator


def sources_digest() -> str:
    """A hash of the sources of the three packages whose kernels others inline."""
    digest = hashlib.sha256()
    for package in ("quad_msgs_py", "quad_sim", "quad_mrac"):
        spec = importlib.util.find_spec(package)  # locates the package without importing it
        for location in spec.submodule_search_locations if spec else ():
            for path in sorted(Path(location).rglob("*.py")):
                digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _writable(path: Path) -> bool:
    """Whether ``path`` is, or can be created as, a directory this process writes in."""
    for parent in (path, *path.parents):
        if parent.exists():
            return parent.is_dir() and os.access(parent, os.W_OK | os.X_OK)
    return False


def cache_dir(prefix: Path, user_cache: Path, digest: str) -> Path:
    """numba keys a cached kernel on its own file only: a kernel that inlines one from another
    module keeps stale machine code when that module changes (memory layouts included). So the
    cache lives in a directory named after ``digest`` (:func:`sources_digest`); any edit starts a
    fresh one. In the Python environment (``prefix``/var, out of the source tree and of a colcon
    install's read-only copies) if it is writable, else in the user's cache (``user_cache``,
    ~/.cache): never a place numba cannot write, where every process would compile again."""
    name = Path("quad_mrac_numba") / digest
    return prefix / "var" / name if _writable(prefix / "var" / name) else user_cache / name


class PackageCacheLocator(UserProvidedCacheLocator):
    """numba's locator for ``NUMBA_CACHE_DIR``, with a kernel's place in it named by its module's
    path inside its package (``quad_offline/``) instead of a hash of the absolute directory. So the
    same sources anywhere (a Ray worker's unpacked copy, a colcon install, a worktree) find the
    kernels another process compiled; numba's content hash of the file still tells a changed one."""

    @classmethod
    def get_suitable_cache_subpath(cls, py_file: str) -> str:
        directory = Path(py_file).resolve().parent
        top = directory
        while (top.parent / "__init__.py").exists():
            top = top.parent
        if not (top / "__init__.py").exists():  # a module outside any package: numba's own rule
            return super().get_suitable_cache_subpath(py_file)
        return str(directory.relative_to(top.parent))


if not os.environ.get("NUMBA_CACHE_DIR"):
    _user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"] = str(cache_dir(Path(sys.prefix), _user_cache,
                                                                           sources_digest()))
if not os.environ.get("NUMBA_CACHE_LOCATOR_CLASSES"):
    # ours first, then numba's own after its user-provided one (for a kernel we cannot place)
    numba.config.CACHE_LOCATOR_CLASSES = os.environ["NUMBA_CACHE_LOCATOR_CLASSES"] = \
        f"{__name__}.PackageCacheLocator,InTreeCacheLocator,UserWideCacheLocator,IPythonCacheLocator,ZipCacheLocator"

kernel = njit(cache=True, nogil=True)


def compiled(function: object) -> bool:
    """Whether ``function`` is a numba kernel (a plain Python or numpy step is not)."""
    return isinstance(function, numba.core.registry.CPUDispatcher)

# Role step kernels have one fixed signature per role, so the offline lockstep can take any of them
# as a first-class function (a typed function pointer): one compiled (and cached) lockstep serves
# every controller mode, and a new mode needs no change there. They are compiled on first use, not
# at import (an explicit signature would compile every mode the registries import): numba compiles a
# lazy kernel for the lockstep's signature when it is passed there, and a call from Python with the
# signature's arrays (C-contiguous float64, int64 layout) compiles that same one.
F64 = types.float64[::1]
F64_2D = types.float64[:, ::1]
LAYOUT = types.int64[:, ::1]
CONTROLLER_SIGNATURE = types.void(F64, F64, F64, LAYOUT)  # (state, input, buf, layout)
TRAJECTORY_SIGNATURE = types.void(types.float64, F64, F64)  # (t, coefficients, out)
EFFECT_SIGNATURE = types.void(types.float64, F64, F64, F64)  # (t, true state, coefficients, wrench out)
controller_kernel = trajectory_kernel = effect_kernel = kernel


class Workspace:
    """Named float64 arrays packed into one buffer, so a kernel takes (buf, layout) instead of
    twenty array arguments (numba's dispatch costs ~0.1-0.2 us per argument, per call).

    ``add`` returns a view to use from Python; kernels get the same memory with :func:`view1` /
    :func:`view2` and the field's index (the order of ``add`` calls).
    """

    def __init__(self) -> None:
        self._specs: list[tuple[str, tuple[int, int], np.ndarray | None]] = []
        self._one_d: list[bool] = []
        self.buf = np.zeros(0)
        self.layout = np.zeros((0, 3), dtype=np.int64)
        self.views: dict[str, np.ndarray] = {}

    def add(self, name: str, shape: tuple[int, ...], value: np.ndarray | None = None) -> int:
        """Declare a 1-D (n,) or 2-D (m, n) field with an optional initial value; returns its index."""
        rows, cols = (1, shape[0]) if len(shape) == 1 else shape
        self._specs.append((name, (rows, cols), value))
        self._one_d.append(len(shape) == 1)
        return len(self._specs) - 1

    def build(self) -> "Workspace":
        """Allocate the buffer and the views (call once, after all ``add`` calls)."""
        sizes = [r * c for _, (r, c), _ in self._specs]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.buf = np.zeros(int(offsets[-1]))
        self.layout = np.array([[offsets[i], r, c] for i, (_, (r, c), _) in enumerate(self._specs)],
                               dtype=np.int64).reshape(-1, 3)
        for i, (name, (r, c), value) in enumerate(self._specs):
            flat = self.buf[offsets[i]:offsets[i + 1]]
            view = flat if self._one_d[i] else flat.reshape(r, c)
            if value is not None:
                view[...] = value
            self.views[name] = view
        return self

    def __getitem__(self, name: str) -> np.ndarray:
        return self.views[name]


class Packed:
    """The named parts of one flat float64 array of fixed layout, declared once, in order.

    ``part(name, n)`` returns the slice of an n-value part, ``index(name)`` the index of a one-value
    part. Numba compiles a module-level slice or index in as a constant, so kernels and Python index
    the array by the same names (``out[OUT_WIND]``, ``model[DT]``) and no offset is written twice.
    ``size`` is the array's length; a part of a size known only per run goes last, from ``size``
    on (``tail``).
    """

    def __init__(self) -> None:
        self.parts: dict[str, slice] = {}
        self.size = 0

    def part(self, name: str, n: int) -> slice:
        if name in self.parts:
            raise ValueError(f"packed part {name!r} declared twice")
        if any(p.stop is None for p in self.parts.values()):
            raise ValueError(f"packed part {name!r} declared after the part of per-run size")
        self.parts[name] = part = slice(self.size, self.size + n)
        self.size += n
        return part

    def index(self, name: str) -> int:
        return self.part(name, 1).start

    def tail(self, name: str) -> int:
        """Where the part of per-run size starts: after every fixed part (declare it last)."""
        self.parts[name] = slice(self.size, None)
        return self.size


class Fields:
    """The named fields of a kind of workspace, in order. ``field(name)`` returns the field's index,
    which kernels use as a module constant (numba compiles it in); :meth:`workspace` lays the fields
    out in exactly this order, so an index always points at the field it was named for. A law that
    extends another starts from its fields: ``Fields(base)``."""

    def __init__(self, base: "Fields | None" = None) -> None:
        self.names: list[str] = list(base.names) if base is not None else []

    def field(self, name: str) -> int:
        """Declare the next field; its index."""
        if name in self.names:
            raise ValueError(f"workspace field {name!r} declared twice")
        self.names.append(name)
        return len(self.names) - 1

    def workspace(self, specs: Mapping[str, tuple[tuple[int, ...], np.ndarray | None]]) -> Workspace:
        """A built Workspace of these fields; ``specs`` gives every field's (shape, initial value or
        None), and nothing else."""
        if set(specs) != set(self.names):
            raise ValueError(f"workspace specs {sorted(specs)} do not match the fields {self.names}")
        ws = Workspace()
        for name in self.names:
            ws.add(name, *specs[name])
        return ws.build()


@kernel
def view1(buf: np.ndarray, layout: np.ndarray, i: int) -> np.ndarray:
    """Field i of a Workspace as a 1-D view."""
    o = layout[i, 0]
    return buf[o:o + layout[i, 1] * layout[i, 2]]


@kernel
def view2(buf: np.ndarray, layout: np.ndarray, i: int) -> np.ndarray:
    """Field i of a Workspace as a 2-D (rows, cols) view."""
    o = layout[i, 0]
    return buf[o:o + layout[i, 1] * layout[i, 2]].reshape((layout[i, 1], layout[i, 2]))
