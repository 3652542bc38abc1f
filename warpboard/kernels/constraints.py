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
# XPBD (Macklin et al. 2016), with compliance: the multiplier lam of each constraint, zero at each
# substep's start, and alpha = compliance / h^2:
#     dl = (|d| - r - alpha lam) / (w_i + w_j + alpha);  lam += dl;  x_i += w_i dl d/|d|; x_j -= ...
# (always with the exact square root).
#
# Each is a value-level projection of the form every constraint family has (model.py):
#     project(x_i, x_j, w_i, w_j, rest, alpha, lam) -> (dx_i, dx_j, lam)
# the corrections to add and the new multiplier, one formula that every design runs (on the CPU
# they agree bit for bit; on a card nvcc may fuse differently in each kernel).
#
# Long-range attachments (Kim, Chentanez, Mueller 2012): after every sweep, each free particle is
# kept within its rest distance of each pinned or grabbed particle, which removes the stretch
# that Gauss-Seidel leaves next to pins.
import functools
from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .fast_math import fast_reciprocal
from .types import group_structs, vec_types

MAX_ATTACH = 4  # pinned or grabbed particles per flier used as long-range anchors
PROJECTIONS = ("approx", "exact", "xpbd")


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
def distance_projection(scalar, mode: str):
    """The value-level projection of a distance constraint (``mode``: "approx", Jakobsen's; "exact";
    or "xpbd", with compliance and multiplier) for ``scalar`` precision, as a family's ``project``."""
    if mode not in PROJECTIONS:
        raise ValueError(f"a distance projection is one of {PROJECTIONS}, got {mode!r}")
    _, vec3, _ = vec_types(scalar)
    exact, approx = distance_moves(scalar)
    moves = exact if mode == "exact" else approx

    @wp.func
    def project_distance(xi: vec3, xj: vec3, wi: scalar, wj: scalar, rest: scalar, alpha: scalar, lam: scalar):
        """Rigid: ``(w_i k d, -w_j k d, lam)`` (``alpha`` is not read)."""
        d = xj - xi
        mi, mj = wp.static(moves)(d, rest, wi, wj)
        return mi * d, -(mj * d), lam

    @wp.func
    def project_distance_xpbd(xi: vec3, xj: vec3, wi: scalar, wj: scalar, rest: scalar, alpha: scalar, lam: scalar):
        """XPBD; the guards (no mass, coincident particles) as selects."""
        d = xj - xi
        length = wp.length(d)
        w_sum = wi + wj
        ok = w_sum > scalar(0.0) and length > scalar(1.0e-10)
        nrm = d / wp.where(ok, length, scalar(1.0))
        dl = (length - rest - alpha * lam) / wp.where(ok, w_sum + alpha, scalar(1.0))
        zero = vec3(scalar(0.0), scalar(0.0), scalar(0.0))
        return wp.where(ok, (wi * dl) * nrm, zero), wp.where(ok, -((wj * dl) * nrm), zero), wp.where(ok, lam + dl, lam)

    return project_distance_xpbd if mode == "xpbd" else project_distance


@wp.func
def sweeps_done(it: int, iterations: int, tight: int, free: bool, residual: Any, tol2: Any, tol2_loose: Any):
    """Whether sweep ``it`` is a converging substep's last (SimConfig.tolerance): at least
    ``iterations`` sweeps and its largest correction ``residual`` (over rest, squared) under
    ``tol2``; past ``tight`` sweeps, under ``tol2_loose`` for a ``free`` flier (no finger holds
    it), and at once for a held one."""
    return it + 1 >= iterations and (residual < tol2 or (it + 1 >= tight and (not free or residual < tol2_loose)))


@wp.func
def sweeps_turn(now: bool, it: int, iterations: int, residual: Any, last: Any):
    """Whether the substep's sweeps after sweep ``it`` take the current directions (frame.py):
    they do from the first sweep past ``iterations`` whose largest correction ``residual`` is no
    smaller than ``last``, the sweep's before it, on to the substep's end."""
    return now or (it + 1 >= iterations and residual >= last)


#: SHAKE's direction is the substep's start one while it is within 60 degrees of the current one
#: (cos^2 of the largest angle); past that, or with no root, the current direction
SHAKE_COS2 = 0.25
#: the slack of long-range attachments where a flier's anchors are further apart than its paper
#: reaches: this many times the worst overstretch between two anchors (Kim et al. 2012's limits
#: cannot all hold then, and exact ones push the whole of it onto the links next to one anchor)
ATTACH_SLACK = 1.02


@functools.cache
def attacher(scalar, paper: bool = False):
    """``attach_particles(p, f, m, c, pos, prev, sigma)`` (long-range attachments) and
    ``anchor_slack(f, m, c, pos) -> sigma`` for ``scalar`` precision. With ``paper`` (the paper
    model's) the limits are ``(1 + sigma)`` times the rest distances, sigma = ATTACH_SLACK times
    the anchors' own worst overstretch (0 where the pins and fingers are within the paper's
    reach), and a particle past one is moved back along its direction from the anchor at the
    substep's start, as the stretch constraints are (SHAKE's root: a radial pull along the
    current direction would take a swinging sheet's speed with it)."""
    _, vec3, _ = vec_types(scalar)
    GroupModel, _, GroupControl, _ = group_structs(scalar)

    @wp.func
    def grid_distance(a: int, b: int, nx: int, dx: scalar, dy: scalar):
        """The rest distance between particles ``a`` and ``b`` of a flat grid, m."""
        ra = a / nx
        rb = b / nx
        ca = a - ra * nx
        cb = b - rb * nx
        return wp.sqrt(scalar((ca - cb) * (ca - cb)) * dx * dx + scalar((ra - rb) * (ra - rb)) * dy * dy)

    @wp.func
    def pair_slack(xa: vec3, xb: vec3, a: int, b: int, nx: int, dx: scalar, dy: scalar, worst: scalar):
        """``worst`` and anchors ``a`` and ``b``'s overstretch, whichever is more (-1: unused)."""
        out = worst
        if a >= 0 and b >= 0:
            r = grid_distance(a, b, nx, dx, dy)
            if r > scalar(0.0):
                out = wp.max(worst, wp.length(xa - xb) / r - scalar(1.0))
        return out

    @wp.func
    def anchor_slack(f: int, m: GroupModel, c: GroupControl, pos: wp.array2d(dtype=vec3)):
        """sigma of flier ``f``'s anchors (see the factory)."""
        worst = scalar(0.0)
        for k in range(MAX_ATTACH):
            a = c.attach[k, f]
            for j in range(k + 1, MAX_ATTACH):
                b = c.attach[j, f]
                worst = pair_slack(pos[wp.max(a, 0), f], pos[wp.max(b, 0), f], a, b, m.nx, m.cell[0, f],
                                   m.cell[1, f], worst)
        return scalar(wp.static(ATTACH_SLACK)) * worst

    @wp.func
    def attach_value(x: vec3, q: vec3, xa: vec3, qa: vec3, rest: scalar):
        """``x`` kept within ``rest`` of the anchor at ``xa`` (``q``, ``qa``: at the substep's start)."""
        out = x
        d = x - xa
        len2 = wp.dot(d, d)
        if len2 > rest * rest:
            if wp.static(paper):  # the exact root along the start direction, as shake_projection's
                u = q - qa
                du = wp.dot(d, u)
                g = len2 - rest * rest
                disc = du * du - wp.dot(u, u) * g
                if du * du > scalar(wp.static(SHAKE_COS2)) * len2 * wp.dot(u, u) and du > scalar(0.0) and disc >= scalar(0.0):
                    out = x - u * (g / (du + wp.sqrt(disc)))
                else:
                    out = xa + d * (rest / wp.sqrt(len2))
            else:
                out = xa + d * (rest / wp.sqrt(len2))
        return out

    @wp.func
    def attach_particles(p: int, f: int, m: GroupModel, c: GroupControl, pos: wp.array2d(dtype=vec3),
                         prev: wp.array2d(dtype=vec3), sigma: scalar):
        """Keep particle ``p`` within its rest distance (times 1 + sigma) of each anchor of flier
        ``f`` (unilateral)."""
        if m.inv_mass[p, f] > scalar(0.0):
            x = pos[p, f]
            for k in range(MAX_ATTACH):
                a = c.attach[k, f]
                if a >= 0:
                    rest = grid_distance(p, a, m.nx, m.cell[0, f], m.cell[1, f])
                    if wp.static(paper):
                        rest = rest * (scalar(1.0) + sigma)
                    x = attach_value(x, prev[p, f], pos[a, f], prev[a, f], rest)
            pos[p, f] = x

    return attach_particles, anchor_slack, grid_distance, pair_slack, attach_value


#: successive over-relaxation of the paper model's stretch projections at two sweeps a substep or
#: more: each correction is this many times the projection's (1.5 works from 3 to 7 substeps of
#: 2 sweeps on 7x7 to 18x18 grids). At one sweep a substep none: a sweep then leaves (1 - omega)
#: of a constraint's error, and the Verlet step carries that into the next substep as
#: e' = (1 - omega) (2 e - e_prev), which grows for omega > 4/3.
SOR_OMEGA = 1.5


@functools.cache
def shake_projection(scalar, unilateral: bool, relaxed: bool = True):
    """The paper model's stretch projection for ``scalar`` precision (a family's ``project`` of
    ``reads_start``): the exact SHAKE correction (Ryckaert et al. 1977) of a distance constraint
    along the pair's direction at the substep's start, over-relaxed by SOR_OMEGA where
    ``relaxed``; ``unilateral`` resists stretch only (a shear diagonal: paper buckles rather than
    compress in its plane).

    With d = x_j - x_i, u = q_j - q_i (the start positions), l^2 = |d|^2 and W = w_i + w_j it
    moves x_i by w_i s u and x_j by -w_j s u with the smaller root of |d - W s u|^2 = r^2:
    W s = (l^2 - r^2) / (d.u + sqrt((d.u)^2 - |u|^2 (l^2 - r^2))). Projecting along the start
    direction rather than the current one is what keeps a swinging sheet's energy: the current
    direction takes the pendulum's speed along the pair with each correction, a damping of order
    h a substep. Selects, no branch."""
    _, vec3, _ = vec_types(scalar)

    @wp.func
    def shake_move(d: vec3, u: vec3, w_sum: scalar, rest: scalar):
        """``(s, n, g)``: the pair moves by ``w_i s n`` and ``-w_j s n``; ``g`` = l^2 - r^2 (> 0:
        stretched)."""
        l2 = wp.dot(d, d)
        a = wp.dot(u, u)
        b = wp.dot(d, u)
        g = l2 - rest * rest
        disc = b * b - a * g
        live = w_sum > scalar(0.0) and l2 > scalar(1.0e-20)
        along = live and disc >= scalar(0.0) and b > scalar(0.0) and b * b > scalar(wp.static(SHAKE_COS2)) * a * l2
        root = b + wp.sqrt(wp.max(disc, scalar(0.0)))
        length = wp.sqrt(l2)
        s_start = g / wp.where(along, root * w_sum, scalar(1.0))  # W s = g / root
        s_now = (length - rest) / wp.where(live, length * w_sum, scalar(1.0))
        s = scalar(wp.static(SOR_OMEGA if relaxed else 1.0)) * wp.where(along, s_start, wp.where(live, s_now,
                                                                                               scalar(0.0)))
        return s, wp.where(along, u, d), g

    @wp.func
    def project_shake_stretch(xi: vec3, xj: vec3, qi: vec3, qj: vec3, wi: scalar, wj: scalar, rest: scalar,
                              alpha: scalar, lam: scalar):
        """Stretch only (a shear diagonal)."""
        s, n, g = shake_move(xj - xi, qj - qi, wi + wj, rest)
        s = wp.where(g > scalar(0.0), s, scalar(0.0))
        return (wi * s) * n, -((wj * s) * n), lam

    @wp.func
    def project_shake(xi: vec3, xj: vec3, qi: vec3, qj: vec3, wi: scalar, wj: scalar, rest: scalar, alpha: scalar,
                      lam: scalar):
        """Both ways (a structural link)."""
        s, n, g = shake_move(xj - xi, qj - qi, wi + wj, rest)
        return (wi * s) * n, -((wj * s) * n), lam

    return project_shake_stretch if unilateral else project_shake
