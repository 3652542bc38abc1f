# Stage: constraint projection. Distance constraints only, no springs (Provot 1995 for the
# structural / shear / bending set; Jakobsen 2001 for the projection). A constraint between
# x_i and x_j with rest length r and inverse masses w_i, w_j moves them along d = x_j - x_i:
#     x_i += w_i * k * d,   x_j -= w_j * k * d.
# exact:  k = (|d| - r) / (|d| (w_i + w_j))
# approx: Jakobsen's square-root-free form, as printed for equal masses:
#     delta *= r*r / (dot(delta, delta) + r*r) - 0.5;  x1 -= delta;  x2 += delta
#   i.e. k = -2 (r^2 / (|d|^2 + r^2) - 0.5) / (w_i + w_j), which agrees with the exact k to first
#   order in the stretch (a test checks both the agreement and the sign).
#   (computed as (|d|^2 - r^2) / ((|d|^2 + r^2) (w_i + w_j)), one reciprocal)
# Every design computes the two moves w_i k and w_j k with the functions below, one formula for
# all (on the CPU they agree bit for bit; on a card nvcc may fuse differently in each kernel).
# XPBD (Macklin et al. 2016), with compliance: the multiplier lam of each constraint, zero at each
# substep's start, and alpha = compliance / h^2:
#     dl = (|d| - r - alpha lam) / (w_i + w_j + alpha);  lam += dl;  x_i += w_i dl d/|d|; x_j -= ...
# (always with the exact square root).
import functools
from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .. import grid
from .fast_math import fast_reciprocal
from .types import vec_types


@functools.cache
def distance_moves(scalar):
    """``(exact, approx)`` functions ``moves(d, rest, w_i, w_j) -> (w_i k, w_j k)`` for ``scalar``
    precision: the projection is ``x_i += (w_i k) d``, ``x_j -= (w_j k) d``."""
    _, vec3, _ = vec_types(scalar)

    # No branch: in the register kernel a branch per constraint splits the sweep into 226 basic
    # blocks, which stops ptxas from overlapping one projection with the next (the guards are
    # selects). And the approximate one keeps its chain of dependent instructions short, which
    # is what a sweep's time follows on a card (benchmarks/RESULTS.md, section 2): three FMAs
    # from r^2 for the denominator, its product with w_i + w_j, the reciprocal, and the weights
    # multiplied into the numerator while the reciprocal runs.
    @wp.func
    def distance_moves_exact(d: vec3, rest: scalar, wi: scalar, wj: scalar):
        """Moves of the exact projection; 0 for coincident particles (no direction) and for two
        kinematic ones (selects: the unused quotient may be inf or NaN)."""
        len2 = wp.dot(d, d)
        length = wp.sqrt(len2)
        w_sum = wi + wj
        k = wp.where(w_sum <= scalar(0.0), scalar(0.0), wp.where(len2 < scalar(1.0e-20), scalar(0.0), (length - rest) / (length * w_sum)))
        return wi * k, wj * k

    @wp.func
    def distance_moves_approx(d: vec3, rest: scalar, wi: scalar, wj: scalar):
        """Moves of Jakobsen's approximate projection (no square root, one reciprocal)."""
        r2 = rest * rest
        denom = r2 + d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        num = denom - scalar(2.0) * r2
        # No select after the reciprocal: 1e-30 added to the divisor keeps it finite for two
        # kinematic particles (the moves are then 0 * num * 1e30 = 0), and coincident ones of zero
        # rest length have num = 0. A real pair's divisor is at least 1 / (3 grammage), where
        # adding 1e-30 changes no bit; and |w_i k| <= w_i / (w_i + w_j) whatever the divisor.
        if wp.static(scalar == wp.float32):
            inv = fast_reciprocal(denom * (wi + wj) + scalar(1.0e-30))
        else:
            inv = scalar(1.0) / (denom * (wi + wj) + scalar(1.0e-30))
        return (wi * num) * inv, (wj * num) * inv

    return distance_moves_exact, distance_moves_approx


@functools.cache
def constraint_projector(exact_sqrt: bool, scalar=wp.float32):
    """The Gauss-Seidel projection of one constraint, with the square root compiled in or out."""
    _, vec3, _ = vec_types(scalar)
    exact, approx = distance_moves(scalar)
    moves = exact if exact_sqrt else approx

    @wp.func
    def project_constraint(
        i: int,
        j: int,
        f: int,
        rest: scalar,
        inv_mass: wp.array2d(dtype=scalar),
        pos: wp.array2d(dtype=vec3),
    ):
        """Project one distance constraint of flier ``f`` in place."""
        wi = inv_mass[i, f]
        wj = inv_mass[j, f]
        if wi + wj > scalar(0.0):
            xi = pos[i, f]
            xj = pos[j, f]
            d = xj - xi
            mi, mj = wp.static(moves)(d, rest, wi, wj)
            pos[i, f] = xi + mi * d
            pos[j, f] = xj - mj * d

    return project_constraint


@wp.func
def kind_compliance(kind: int, compliance_h2: Any):
    """The compliance over h^2 of a constraint of ``kind``: ``compliance_h2[1]`` for the bending
    kinds (grid.BENDING_KINDS, the last ones), ``compliance_h2[0]`` for stretch and shear."""
    return wp.where(kind >= wp.static(grid.BENDING_KINDS[0]), compliance_h2[1], compliance_h2[0])


@functools.cache
def xpbd_projector(scalar=wp.float32):
    """``xpbd_pair(x_i, x_j, w_i, w_j, rest, alpha, lam) -> (x_i, x_j, lam)``: one XPBD projection
    of a distance constraint of compliance ``alpha`` (m/N over h^2, 0: rigid) and multiplier ``lam``,
    its guards (no mass, coincident particles) as selects, for ``scalar`` precision."""
    _, vec3, _ = vec_types(scalar)

    @wp.func
    def xpbd_pair(xi: vec3, xj: vec3, wi: scalar, wj: scalar, rest: scalar, alpha: scalar, lam: scalar):
        d = xj - xi
        length = wp.length(d)
        w_sum = wi + wj
        ok = w_sum > scalar(0.0) and length > scalar(1.0e-10)
        nrm = d / wp.where(ok, length, scalar(1.0))
        dl = (length - rest - alpha * lam) / wp.where(ok, w_sum + alpha, scalar(1.0))
        return (wp.where(ok, xi + (wi * dl) * nrm, xi), wp.where(ok, xj - (wj * dl) * nrm, xj),
                wp.where(ok, lam + dl, lam))

    return xpbd_pair


@functools.cache
def xpbd_constraint_projector(scalar=wp.float32):
    """The XPBD projection of constraint ``c`` of flier ``f`` in place, its positions and its
    multiplier in memory (the generic kernel's sweep, the split design's thread): the
    compliance of its kind (stretch and shear, or bending) from ``compliance_h2``."""
    vec2, vec3, _ = vec_types(scalar)
    pair = xpbd_projector(scalar)

    @wp.func
    def project_xpbd(
        c: int,
        f: int,
        con_i: wp.array(dtype=int),
        con_j: wp.array(dtype=int),
        con_kind: wp.array(dtype=int),
        rest: wp.array2d(dtype=scalar),
        compliance_h2: vec2,
        inv_mass: wp.array2d(dtype=scalar),
        pos: wp.array2d(dtype=vec3),
        lam: wp.array2d(dtype=scalar),
    ):
        i = con_i[c]
        j = con_j[c]
        kind = con_kind[c]
        xi, xj, lc = wp.static(pair)(pos[i, f], pos[j, f], inv_mass[i, f], inv_mass[j, f], rest[kind, f],
                                     kind_compliance(kind, compliance_h2), lam[c, f])
        pos[i, f] = xi
        pos[j, f] = xj
        lam[c, f] = lc

    return project_xpbd
