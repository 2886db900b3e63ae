"""Frame conversions (links.frames: the seed's NWU/FLU <-> NED/FRD): round trips and the seed's
conventions.  The rotations themselves are tested in tests/test_rotations.py."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from core import rotations
from links import frames

angles = st.tuples(
    st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1)
)
vec3 = st.tuples(*(st.floats(-1e3, 1e3) for _ in range(3)))


def test_that_the_seed_earth_frame_maps_north_west_up_to_ned():
    # x north stays north, y west becomes -east, z up becomes -down
    np.testing.assert_array_equal(frames.thesis_to_ned([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    np.testing.assert_array_equal(frames.flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    np.testing.assert_array_equal(
        frames.thesis_euler_to_ned([0.1, 0.2, 0.3]), [0.1, -0.2, -0.3]
    )


@given(vec3)
def test_that_earth_and_body_vectors_round_trip(v):
    np.testing.assert_allclose(frames.ned_to_thesis(frames.thesis_to_ned(v)), v)
    np.testing.assert_allclose(frames.frd_to_flu(frames.flu_to_frd(v)), v)


@given(angles)
@settings(max_examples=200)
def test_that_the_thesis_rotation_reflected_is_the_ned_rotation(e):
    """F R_thesis F with F = diag(1,-1,-1) equals the NED matrix of the converted angles."""
    flip = np.diag([1.0, -1.0, -1.0])
    r_thesis = rotations.euler_to_matrix(np.array(e))  # same Z-Y-X formula, seed's frames
    r_ned = rotations.euler_to_matrix(frames.thesis_euler_to_ned(np.array(e)))
    np.testing.assert_allclose(flip @ r_thesis @ flip, r_ned, atol=1e-12)


def test_that_the_seed_matrix_3_8_is_the_zyx_matrix():
    # element (1,3) of (3-8): c(psi) s(theta) c(phi) + s(psi) s(phi), (3,1): -s(theta)
    phi, theta, psi = 0.3, -0.2, 1.1
    r = rotations.euler_to_matrix(np.array([phi, theta, psi]))
    c, s = np.cos, np.sin
    assert np.isclose(r[0, 2], c(psi) * s(theta) * c(phi) + s(psi) * s(phi))
    assert np.isclose(r[1, 2], s(psi) * s(theta) * c(phi) - c(psi) * s(phi))
    assert np.isclose(r[2, 0], -s(theta))


def test_that_euler_rates_map_to_body_rates_at_level():
    np.testing.assert_allclose(
        rotations.euler_rates_to_body_rates(np.zeros(3), np.array([0.1, 0.2, 0.3])),
        [0.1, 0.2, 0.3],
    )
