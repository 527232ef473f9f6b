"""The layout helpers that only cut kernels on CPU (docs/performance.md) must be the identity on values:
``matvec``/``rmatvec`` against ``@``, ``one_kernel`` under jit, vmap and grad, and the friction's constant
tangential mask against the task's size."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from anic._pytree import one_kernel
from anic.world.contact.base import normal_and_friction, surface_friction, tangential_axes
from anic.world.robots.base import matvec, rmatvec


@pytest.mark.parametrize("shape", [(2, 2), (3, 3), (6, 7), (3, 5)])
def test_matvec_and_rmatvec_are_the_products_with_a_and_its_transpose(shape):
    rng = np.random.default_rng(3)
    A = rng.normal(size=shape)
    x, y = rng.normal(size=shape[1]), rng.normal(size=shape[0])
    np.testing.assert_allclose(matvec(jnp.asarray(A), jnp.asarray(x)), A @ x, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(rmatvec(jnp.asarray(A), jnp.asarray(y)), A.T @ y, rtol=1e-14, atol=1e-14)


def test_one_kernel_returns_its_inputs_under_jit_vmap_and_grad():
    a, b = jnp.array([1.5, -2.0]), jnp.array([0.25, 4.0])
    ra, rb = jax.jit(one_kernel)(a, b)
    assert np.array_equal(ra, a) and np.array_equal(rb, b)
    va, vb = jax.vmap(one_kernel)(jnp.stack([a, b]), jnp.stack([b, a]))
    assert np.array_equal(va, jnp.stack([a, b])) and np.array_equal(vb, jnp.stack([b, a]))

    def f(x):
        u, v = one_kernel(x * x, 3.0 * x)
        return u + v

    assert float(jax.grad(f)(2.0)) == pytest.approx(2.0 * 2.0 + 3.0)


@pytest.mark.parametrize("d, along", [(2, [1]), (3, [1, 2]), (6, [1, 2])])
def test_the_tangential_mask_is_the_surface_axes_of_the_task(d, along):
    mask = tangential_axes(jnp.zeros(d))
    assert mask.shape == (d,) and list(np.flatnonzero(mask)) == along


def test_friction_opposes_sliding_along_the_surface_only():
    X = jnp.zeros(3)
    dX = jnp.array([0.7, 0.3, -0.4])  # normal, t1, t2 [m/s]
    F = surface_friction(0.3, 0.01, 20.0, X, dX)
    assert float(F[0]) == 0.0  # nothing along the normal
    np.testing.assert_allclose(F[1:], 0.3 * 20.0 * np.tanh(0.5 / 0.01) * np.array([0.3, -0.4]) / 0.5, rtol=1e-12)
    full = normal_and_friction(20.0, 0.3, 0.01, X, dX)
    np.testing.assert_allclose(full, jnp.array([20.0, 0.0, 0.0]) + F, rtol=1e-15)
