"""The principal axes written into every robot's USD do not depend on the sign LAPACK gives an eigenvector."""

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


@pytest.mark.parametrize("flip", [(1, 1, -1), (-1, 1, 1), (1, -1, -1), (-1, -1, -1)])
def test_principal_axes_ignore_the_eigenvector_signs(flip, monkeypatch):
    props = _random_inertia(np.random.default_rng(7))
    want = props.principal()[1]
    eigh = np.linalg.eigh

    def eigh_flipped(a):
        values, vectors = eigh(a)
        return values, vectors * np.array(flip)

    monkeypatch.setattr(np.linalg, "eigh", eigh_flipped)
    np.testing.assert_array_equal(props.principal()[1], want)


def test_a_diagonal_tensor_keeps_the_body_axes():
    """A box's inertia (diagonal, ascending): each principal axis is a body axis, pointing its positive way."""
    props = inertia.box(2.0, np.array([0.6, 0.3, 0.2]), np.zeros(3))
    diag, axes = props.principal()
    np.testing.assert_allclose(axes @ np.diag(diag) @ axes.T, props.inertia, atol=1e-15)
    assert np.all(np.abs(axes).max(axis=0) == 1.0) and np.all(axes.max(axis=0)[:2] == 1.0)
