"""The compiled core's machinery: scipy functions inside kernels, caches that notice every
source the compiled code depends on."""

import os

from numba import njit
import numpy as np
from scipy import special

from swarm_robot.core import jit, kernels


@njit(cache=False)
def _specials(a, b, x, out):
    for i in range(a.shape[0]):
        out[i, 0] = jit.betainc(a[i], b[i], x[i])
        out[i, 1] = jit.ndtri(x[i])
        out[i, 2] = jit.gammaincinv(a[i], x[i])


def test_scipy_specials_inside_kernels_are_scipys():
    rng = np.random.default_rng(0)
    a = rng.uniform(0.1, 500.0, 2000)
    b = rng.uniform(0.1, 500.0, 2000)
    x = rng.random(2000)
    out = np.empty((2000, 3))
    _specials(a, b, x, out)
    np.testing.assert_array_equal(out[:, 0], special.betainc(a, b, x))
    np.testing.assert_array_equal(out[:, 1], special.ndtri(x))
    np.testing.assert_array_equal(out[:, 2], special.gammaincinv(a, x))


def test_cache_stamp_covers_every_dependency(tmp_path):
    dep = tmp_path / 'dep_kernels.py'
    mod = tmp_path / 'user_kernels.py'
    dep.write_text('A = 1\n')
    mod.write_text('B = 2\n')
    jit.register(str(dep))
    jit.register(str(mod), str(dep))
    deps = jit._DEPS[os.path.realpath(mod)]
    assert os.path.realpath(dep) in deps and os.path.realpath(jit.__file__) in deps
    before = jit._stamp(deps)
    dep.write_text('A = 3\n')                 # only the dependency changes
    assert jit._stamp(deps) != before


def test_kernel_modules_register_their_dependencies():
    from swarm_sim.core import batch_kernel
    from swarm_sim.core import kernels as sim_kernels
    deps = jit._DEPS[os.path.realpath(batch_kernel.__file__)]
    for m in (kernels, sim_kernels, jit):
        assert os.path.realpath(m.__file__) in deps
    assert os.path.realpath(kernels.__file__) in jit._DEPS[os.path.realpath(sim_kernels.__file__)]


def test_kernels_are_cached_with_the_dependency_stamp():
    out = np.empty(1)
    kernels.run_durations(np.array([0.5]), kernels.pack_walk(kernels.WalkParams()), out)
    assert out[0] == 7.565
    impl = kernels.run_durations._cache._impl
    assert type(impl.locator).__name__.startswith('Swarm')
    assert impl.locator.get_source_stamp() == jit._stamp(
        jit._DEPS[os.path.realpath(kernels.__file__)])
