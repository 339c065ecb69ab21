"""Compiling the core: ``kernel`` (numba ``njit(cache=True)``), honest caches, scipy specials.

The compiled kernels *are* the core algorithm (docs/algorithm.md): the numpy-level functions
(``walk_step``, ``brain.observe``, ``drive``, ``read_tof``, ...) call them for their rows, and
the batch engine calls the same per-row functions from its trial loop.

- ``kernel``: ``numba.njit(cache=True)`` without reference counting (kernels never allocate);
  ``kernel(inline=True)`` for per-row functions. Compiled code is cached on disk
  (``__pycache__`` next to the source, or numba's user-wide cache dir, or ``NUMBA_CACHE_DIR``
  if set), so a fresh process loads it instead of compiling.
- Honest caches: numba invalidates a cached kernel only when *its own* source file changes, not
  when a kernel it calls (in another file) does, so the batch engine's trial loop could keep
  running an old copy of the robot's walk after the walk was edited. Every kernel module
  registers itself with ``register(__file__, *dependencies)``; its cache stamp is the hash of
  all those files, so editing any of them recompiles every kernel that could inline it.
- ``betainc(a, b, x)``, ``ndtri(p)``, ``gammaincinv(a, y)``: scipy.special's own compiled
  functions (``scipy.special.cython_special``) called from kernels, so a kernel gives exactly
  the numbers scipy gives. The symbols are registered with LLVM at import, by name, so cached
  kernels that call them load in a new process.
"""

from __future__ import annotations

import hashlib
import os

from llvmlite import ir
import llvmlite.binding as llvm_binding
from numba import njit, types
from numba.core import caching, cgutils
from numba.extending import get_cython_function_address, intrinsic
import numpy as np

__all__ = ['arg', 'kernel', 'register', 'betainc', 'ndtri', 'gammaincinv']

# kernel module (absolute path) -> the files its compiled code depends on (itself included)
_DEPS: dict[str, tuple[str, ...]] = {}
_JIT_FILE = os.path.realpath(__file__)


def register(module_file: str, *depends_on: str) -> None:
    """Declare a kernel module and the kernel modules it calls (their ``__file__``)."""
    path = os.path.realpath(module_file)
    deps = [path, _JIT_FILE] + [os.path.realpath(p) for p in depends_on]
    for p in list(deps):                 # dependencies of dependencies
        deps.extend(_DEPS.get(p, ()))
    _DEPS[path] = tuple(sorted(set(deps)))


def _stamp(paths: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    # code compiled with bounds checks is other code: never load one for the other
    h.update(os.environ.get('NUMBA_BOUNDSCHECK', '').encode())
    for p in paths:
        with open(p, 'rb') as fh:
            h.update(fh.read())
    return h.hexdigest()


class _DependencyStamp:
    """Locator mixin: the source stamp covers every file the kernel module depends on."""

    def get_source_stamp(self):
        return _stamp(_DEPS[os.path.realpath(self._py_file)])

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.path.realpath(py_file) not in _DEPS:
            return None
        return super().from_function(py_func, py_file)


def _locator(name: str):
    base = getattr(caching, name, None) or getattr(caching, '_' + name)
    return type('Swarm' + name, (_DependencyStamp, base), {})


_LOCATORS = [_locator('UserProvidedCacheLocator'), _locator('InTreeCacheLocator'),
             _locator('UserWideCacheLocator')]
_IMPL = getattr(caching, 'CacheImpl', None) or getattr(caching, '_CacheImpl')
if not any(getattr(c, '__name__', '').startswith('Swarm') for c in _IMPL._locator_classes):
    _IMPL._locator_classes[:0] = _LOCATORS


def kernel(fn=None, *, inline: bool = False, **options):
    """``numba.njit(cache=True)`` without reference counting; ``inline=True`` for per-row
    functions (inlined into their callers).

    Kernels never allocate: callers hand in every array, so the kernels are compiled without
    numba's reference counting (``_nrt=False``), which would otherwise cost an atomic
    increment and decrement per array per call in the per-row loops. Per-row functions are
    inlined (numba's ``inline='always'``) so that passing a tuple of state arrays costs nothing.
    """
    options.setdefault('cache', True)
    options.setdefault('_nrt', False)
    if inline:
        options['inline'] = 'always'
    if fn is None:
        return lambda f: njit(**options)(f)
    return njit(**options)(fn)


def arg(x, dtype=None) -> np.ndarray:
    """``x`` as a C-contiguous, writeable array (of ``dtype``), copied only if needed.

    Kernels are compiled once per combination of argument types, and numba types a read-only
    or strided array differently: the numpy-level wrappers pass every input through here so
    that each kernel is compiled (and cached) for one signature.
    """
    a = np.asarray(x, dtype=dtype)
    if not (a.flags.c_contiguous and a.flags.writeable):
        a = np.array(a, dtype=dtype, order='C')
    return a


# -- scipy.special inside kernels ----------------------------------------------------------

def _cython_symbol(capi_name: str, llvm_name: str) -> None:
    addr = get_cython_function_address('scipy.special.cython_special', capi_name)
    llvm_binding.add_symbol(llvm_name, addr)


_cython_symbol('__pyx_fuse_0betainc', 'swarm_scipy_betainc')
_cython_symbol('ndtri', 'swarm_scipy_ndtri')
_cython_symbol('gammaincinv', 'swarm_scipy_gammaincinv')
_I32 = ir.IntType(32)
_F64 = ir.DoubleType()


def _external(name: str, n_args: int):
    # cython_special's cpdef functions take a trailing ``int skip_dispatch`` (0 here)
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(_F64, [_F64] * n_args + [_I32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, name)
        return builder.call(fn, list(args) + [ir.Constant(_I32, 0)])
    return codegen


@intrinsic
def betainc(typingctx, a, b, x):
    """scipy.special.betainc(a, b, x), regularized incomplete beta (float64 arguments)."""
    return (types.float64(types.float64, types.float64, types.float64),
            _external('swarm_scipy_betainc', 3))


@intrinsic
def ndtri(typingctx, p):
    """scipy.special.ndtri(p), inverse of the standard normal CDF."""
    return types.float64(types.float64), _external('swarm_scipy_ndtri', 1)


@intrinsic
def gammaincinv(typingctx, a, y):
    """scipy.special.gammaincinv(a, y), inverse of the regularized lower incomplete gamma."""
    return types.float64(types.float64, types.float64), _external('swarm_scipy_gammaincinv', 2)
