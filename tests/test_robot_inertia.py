"""The principal axes written into every robot's USD rebuild its inertia tensor, as a rotation."""

import numpy as np
import pytest

from manyquad.robots import inertia


def _random_inertia(rng: np.random.Generator) -> inertia.MassProperties:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    tensor = q @ np.diag(rng.uniform(0.01, 1.0, size=3)) @ q.T
    return inertia.MassProperties(1.0, np.zeros(3), tensor)


@pytest.mark.parametrize("seed", range(5))
def test_principal_axes_rebuild_the_tensor_as_a_rotation(seed):
    props = _random_inertia(np.random.default_rng(seed))
    diag, axes = props.principal()
    np.testing.assert_allclose(axes @ np.diag(diag) @ axes.T, props.inertia, atol=1e-12)
    np.testing.assert_allclose(axes.T @ axes, np.eye(3), atol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0)
    assert np.all(np.diff(diag) >= 0.0)


def test_a_diagonal_tensor_keeps_the_body_axes():
    """A box's inertia (diagonal): each principal axis is a body axis (up to its sign, which is LAPACK's)."""
    props = inertia.box(2.0, np.array([0.6, 0.3, 0.2]), np.zeros(3))
    diag, axes = props.principal()
    np.testing.assert_allclose(axes @ np.diag(diag) @ axes.T, props.inertia, atol=1e-15)
    np.testing.assert_array_equal(np.abs(axes).max(axis=0), np.ones(3))
    assert np.linalg.det(axes) == pytest.approx(1.0)
