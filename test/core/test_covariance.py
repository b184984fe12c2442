"""The 3x3 covariance arithmetic of `core.covariance` against numpy's."""
from __future__ import annotations

import math

import numpy as np
import pytest

from forklift_nav.core.covariance import along_across, inverse, kalman_update, mahalanobis


def symmetric(m: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in (m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2]))


def random_covariance(rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(size=(3, 3)) * np.array([0.01, 0.02, 0.001])
    return a @ a.T + np.diag([1e-6, 1e-6, 1e-8])


@pytest.mark.parametrize('seed', range(5))
def test_inverse_mahalanobis_and_the_kalman_update_are_numpys(seed: int) -> None:
    rng = np.random.default_rng(seed)
    p, r = random_covariance(rng), random_covariance(rng)
    v = rng.normal(size=3) * 0.01
    s = p + r
    assert np.allclose(inverse(symmetric(s)), symmetric(np.linalg.inv(s)), rtol=1e-9)
    assert mahalanobis(tuple(v), symmetric(s)) == pytest.approx(v @ np.linalg.solve(s, v))
    k = p @ np.linalg.inv(s)
    correction, updated = kalman_update(symmetric(p), symmetric(s), tuple(v))
    assert np.allclose(correction, k @ v, rtol=1e-9, atol=1e-15)
    assert np.allclose(updated, symmetric((np.eye(3) - k) @ p), rtol=1e-7, atol=1e-15)


def test_a_covariance_that_is_not_positive_has_no_inverse() -> None:
    assert inverse((1.0, 0.0, 0.0, 0.0, 0.0, 1.0)) is None
    assert mahalanobis((1.0, 0.0, 0.0), (0.0,) * 6) == math.inf


@pytest.mark.parametrize('heading', [0.0, 0.7, -2.5])
def test_along_and_across_are_the_rotated_position_variances(heading: float) -> None:
    p = random_covariance(np.random.default_rng(9))
    c, s = math.cos(heading), math.sin(heading)
    rotation = np.array([[c, s], [-s, c]])            # map -> along, across
    rotated = rotation @ p[:2, :2] @ rotation.T
    assert along_across(symmetric(p), heading) == pytest.approx((rotated[0, 0], rotated[1, 1]))
