"""The constraint projection, kernel by kernel, against a NumPy reference."""

import numpy as np
import pytest
import warp as wp

from warpboard.kernels.constraints import constraint_projector

_KERNELS = {}


def _kernel(exact):
    if exact not in _KERNELS:
        proj = constraint_projector(exact)

        @wp.kernel(module="unique")
        def project_pairs(rest: wp.array(dtype=float), inv_mass: wp.array2d(dtype=float), pos: wp.array2d(dtype=wp.vec3)):
            f = wp.tid()
            wp.static(proj)(0, 1, f, rest[f], inv_mass, pos)

        _KERNELS[exact] = project_pairs
    return _KERNELS[exact]


def project(x1, x2, rest, w1=1.0, w2=1.0, exact=True, device="cpu"):
    pos = wp.array(np.array([[x1], [x2]], dtype=np.float32), dtype=wp.vec3, device=device)
    inv = wp.array(np.array([[w1], [w2]], dtype=np.float32), dtype=float, device=device)
    wp.launch(_kernel(exact), dim=1, inputs=[wp.array([rest], dtype=float, device=device), inv, pos], device=device)
    out = pos.numpy()
    return out[0, 0], out[1, 0]


def jakobsen_reference(x1, x2, r):
    """The seed's formula as printed (equal masses), in NumPy."""
    delta = np.asarray(x2, dtype=np.float64) - np.asarray(x1, dtype=np.float64)
    delta = delta * (r * r / (delta @ delta + r * r) - 0.5)
    return np.asarray(x1) - delta, np.asarray(x2) + delta


@pytest.mark.parametrize("stretch", [1.2, 1.01, 0.8, 0.99])
def test_exact_projection_restores_rest_length(device, stretch):
    x1, x2 = np.array([0.1, 0.2, 0.0]), np.array([0.1 + 0.05 * stretch, 0.2, 0.0])
    a, b = project(x1, x2, 0.05, device=device)
    assert np.linalg.norm(b - a) == pytest.approx(0.05, rel=1e-5)
    np.testing.assert_allclose((a + b) / 2, (x1 + x2) / 2, atol=1e-7)  # equal masses: centre kept


@pytest.mark.parametrize("stretch", [1.3, 1.02, 0.7, 0.98])
def test_approx_projection_is_jakobsens_formula(device, stretch):
    x1, x2 = np.array([0.3, 0.1, 0.01]), np.array([0.3 + 0.04 * stretch, 0.1 + 0.01, 0.01])
    a, b = project(x1, x2, 0.04, exact=False, device=device)
    ra, rb = jakobsen_reference(x1, x2, 0.04)
    np.testing.assert_allclose(a, ra, atol=1e-6)
    np.testing.assert_allclose(b, rb, atol=1e-6)


@pytest.mark.parametrize("stretch", [1.01, 0.99])
def test_approx_agrees_with_exact_for_small_stretch_and_has_its_sign(stretch):
    x1, x2 = np.array([0.0, 0.0, 0.0]), np.array([0.05 * stretch, 0.0, 0.0])
    ea, eb = project(x1, x2, 0.05, exact=True)
    aa, ab = project(x1, x2, 0.05, exact=False)
    moved_exact = ea - x1
    moved_approx = aa - x1
    # same direction (a flipped sign would move the particles the wrong way)
    assert np.sign(moved_exact[0]) == np.sign(moved_approx[0]) != 0
    # first order agreement: the residual error is second order in the stretch
    assert abs(np.linalg.norm(ab - aa) - 0.05) < 0.05 * (stretch - 1) ** 2 * 2


def test_mass_weighted_projection_keeps_pinned_particle():
    x1, x2 = np.array([0.0, 0.0, 0.0]), np.array([0.06, 0.0, 0.0])
    for exact in (True, False):
        a, b = project(x1, x2, 0.05, w1=0.0, w2=1.0, exact=exact)
        np.testing.assert_array_equal(a, x1)
        assert np.linalg.norm(b - a) == pytest.approx(0.05, rel=0.02)


def test_coincident_particles_do_not_make_nan():
    x = np.array([0.1, 0.1, 0.0])
    for exact in (True, False):
        a, b = project(x, x, 0.0, exact=exact)
        assert np.isfinite(a).all() and np.isfinite(b).all()
        a, b = project(x, x, 0.05, exact=exact)
        assert np.isfinite(a).all() and np.isfinite(b).all()
