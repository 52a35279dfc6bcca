"""The documented conventions hold: flat at rest is identity, scipy order and NED round-trip."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinetrack import _core


def test_flat_at_rest_is_identity():
    q = _core.quat_from_gravity(np.array([[0.0, 0.0, 9.81]]))
    np.testing.assert_allclose(q, [[1.0, 0.0, 0.0, 0.0]], atol=1e-12)


def test_scalar_last_matches_scipy_and_round_trips():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    xyzw = _core.quat_to_scalar_last(q)
    v = rng.normal(size=(50, 3))
    np.testing.assert_allclose(Rotation.from_quat(xyzw).apply(v), _core.quat_rotate(q, v), atol=1e-12)
    np.testing.assert_allclose(_core.quat_from_scalar_last(xyzw), q)


def test_ned_round_trip_and_gravity_sign():
    rng = np.random.default_rng(2)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    back = _core.quat_ned_to_enu(_core.quat_enu_to_ned(q))
    sign = np.sign(np.sum(back * q, axis=1, keepdims=True))
    np.testing.assert_allclose(back * sign, q, atol=1e-12)
    # Up in ENU is down in NED.
    ned = _core.quat_enu_to_ned(np.array([[1.0, 0, 0, 0]]))
    np.testing.assert_allclose(_core.quat_rotate(ned, np.array([[0, 0, 1.0]])), [[0, 0, -1.0]], atol=1e-12)


def test_wrong_shape_is_a_clear_error():
    with pytest.raises(_core.CoreError, match=r"shape \(N, 4\)"):
        _core.quat_rotate(np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(_core.CoreError, match="samples"):
        _core.quat_rotate(np.zeros((3, 4)), np.zeros((2, 3)))
