# Stage: bending, in primal form, once a substep before the sweeps. The paper model's bending
# families are linear (model.ConstraintFamily.coefficients): each constraint's C = sum_a b_a x_a
# (a curvature stencil's x_0 - 2 x_1 + x_2, a cell's twist x_00 - x_10 - x_01 + x_11) with the
# quadratic energy k/2 |C|^2, k = 1 / (rest * compliance), together E = 1/2 x^T K x with a constant
# K (Bergou et al. 2006, "A Quadratic Bending Model for Inextensible Surfaces"). The substep's
# implicit step of it minimises
#     1/2 |x - x_t|^2_M + h^2/2 x^T K x,   i.e.  H x = M x_t,  H = M + h^2 K,
# over the free particles (x_t: the Verlet prediction). Each substep runs (per coordinate, since K
# acts alike on x, y and z):
#   1. the start: x_t is kept, and the iteration starts from it without the substep's load
#      a h^2 (gravity and the push), so that paper at rest under its load is a fixed point however
#      few iterations run (from x_t the load sits in the smooth modes that local sweeps barely
#      move: a compliant projection from there left short strips 20 times too soft);
#   2. one steepest-descent step preconditioned by M: r = M x_t - H x, z = M^-1 r, x += s(z).
#      Two forms of it, blended by the flier's motion: b = sum m |v h|^2 / (sum m |v h|^2 + r.z)
#      (v h: the substep's inertial move, x - x_prev at the start; r.z: its load's), 1 where
#      paper moves and 0 where it rests:
#      - moving, a step length for each coordinate, a_c = r_c.z_c / z_c.Hz_c: the exact minimum
#        over the three coordinates' directions, the most of the implicit step one step takes;
#      - at rest, one length a = r.z / z.Hz for all three. The step is then along M^-1 r, as the
#        sweeps' corrections are along M^-1 J^T, so paper at rest under its load and its stretch
#        forces (r = -J^T lambda) is a fixed point at the true balance. With the lengths for each
#        coordinate the fixed point is another balance: a clamped 10 cm strip drooped 3.3 % short
#        of the elastica, 8.7 % short with the sweeps converged. With one length in motion too,
#        fliers in a gust peaked at 6.4 % stretch (3.0 % blended): the load along one coordinate
#        sets the length, too long for the rough modes along the others (CPU, 2026-12-21).
#      Both are exact for a load in the rigid and affine modes (K z = 0: free fall, a swing);
#   3. one damped Jacobi sweep, x_i -= omega (m_i (x_i - x_t,i) + h^2 (K x)_i) / (m_i + h^2 K_ii),
#      for the rough modes.
# A creased flier's rest offsets (kernels/crease.py) are a force F on its particles: it adds
# w h^2 F to the prediction x_t and to the load of step 2.
# Then the sweeps hold the stretch. Every design runs these value-level functions in the same
# order: the designs' bits agree on the CPU. Step 2's sums (over the particles, and over the
# linear constraints in their families' order) are each SUM_LANES interleaved partial sums, terms
# j, j + SUM_LANES, ... in order, added in order: the tiled design's lanes take a partial each, and
# the others add in that order too.
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .types import vec_types

#: the Jacobi sweep's damping: its iteration matrix's spectrum reaches about 2.7 for the
#: curvature's (1, -4, 6, -4, 1) rows, so omega under 0.74 converges. With 0.5 (against 0) the
#: breeze's worst stretch was 1.66 % (3.06 %) and a held fold's RMS 0.070 % (0.061 %), and the
#: clamped strips within 1 % of the elastica either way (CPU, 2026-12-21, accuracy.py's scenes,
#: with the descent step's single length everywhere, commit fa9d3a6)
BEND_OMEGA = 0.5
#: the partial sums of step 2's sums (a warp's lanes in the tiled design, which sum them in
#: parallel rather than in one lane); every design adds them in that order
SUM_LANES = 32


@functools.cache
def linear_combination(coefficients: tuple, scalar):
    """``combine(x_0, ..., x_{k-1}) -> sum_a b_a x_a`` (vec3) of a linear family's
    ``coefficients`` b, in ``scalar`` precision."""
    _, vec3, _ = vec_types(scalar)
    b = tuple(float(v) for v in coefficients)
    if len(b) == 2:
        @wp.func
        def combine2(x0: vec3, x1: vec3):
            return x0 * scalar(wp.static(b[0])) + x1 * scalar(wp.static(b[1]))

        return combine2
    if len(b) == 3:
        @wp.func
        def combine3(x0: vec3, x1: vec3, x2: vec3):
            return x0 * scalar(wp.static(b[0])) + x1 * scalar(wp.static(b[1])) + x2 * scalar(wp.static(b[2]))

        return combine3

    @wp.func
    def combine4(x0: vec3, x1: vec3, x2: vec3, x3: vec3):
        return (x0 * scalar(wp.static(b[0])) + x1 * scalar(wp.static(b[1])) + x2 * scalar(wp.static(b[2]))
                + x3 * scalar(wp.static(b[3])))

    return combine4


@functools.cache
def bending_funcs(scalar):
    """The stage's value-level functions for ``scalar`` precision:
    ``(stiffness_h2, descent_direction, descent_terms, descent_motion, descent_step, descent_move, relax,
    mass_terms, crease_load)``."""
    _, vec3, _ = vec_types(scalar)
    zero3 = vec3(scalar(0.0), scalar(0.0), scalar(0.0))

    @wp.func
    def stiffness_h2(rest: scalar, alpha: scalar):
        """h^2 k = 1 / (rest alpha) of a constraint (alpha = compliance / h^2), kg."""
        return scalar(1.0) / (rest * alpha)

    @wp.func
    def mass_terms(z: vec3, w: scalar):
        """A particle's terms of r.z = m z.z, per coordinate (0 for a held one)."""
        held = w <= scalar(0.0)
        return wp.where(held, zero3, wp.cw_mul(z, z) / wp.where(held, scalar(1.0), w))

    @wp.func
    def descent_direction(w: scalar, y: vec3, load: vec3):
        """``(z, m z.z)``: the preconditioned residual z = M^-1 (M x_t - H x) = load - w h^2 (K x)
        of a particle of inverse mass ``w`` (``y`` = h^2 (K x)_i; the start left out the load,
        so x_t - x = load), and its terms of r.z, per coordinate; zero for a held particle."""
        z = wp.where(w <= scalar(0.0), zero3, load - w * y)
        return z, mass_terms(z, w)

    @wp.func
    def descent_terms(cz: vec3, k_h2: scalar):
        """A constraint's terms of z.(h^2 K) z, per coordinate (cz = its C of z)."""
        return wp.cw_mul(cz, cz) * k_h2

    @wp.func
    def descent_motion(move: vec3, w: scalar):
        """A particle's term of m |v h|^2 (``move``: its inertial move in the substep, m; 0 for a
        held one)."""
        held = w <= scalar(0.0)
        return wp.where(held, scalar(0.0), wp.dot(move, move) / wp.where(held, scalar(1.0), w))

    @wp.func
    def descent_step(num: vec3, curv: vec3, motion: scalar):
        """``(each, a, b)`` of step 2 from its sums (``num`` = r.z and ``curv`` = z.(h^2 K) z, per
        coordinate; ``motion`` = sum m |v h|^2): the lengths for each coordinate, the single length
        and the blend toward the lengths for each coordinate (0 where z is 0)."""
        tiny = scalar(1.0e-30)
        total = num[0] + num[1] + num[2]
        a = total / wp.max(total + curv[0] + curv[1] + curv[2], tiny)
        each = wp.cw_div(num, wp.max(num + curv, vec3(tiny, tiny, tiny)))
        return each, a, motion / wp.max(motion + total, tiny)

    @wp.func
    def descent_move(x: vec3, z: vec3, each: vec3, a: scalar, b: scalar):
        """A particle after step 2: x + a z at rest, x + each * z in motion, blended by ``b`` (m;
        z is 0 for a held particle)."""
        return x + z * a + (wp.cw_mul(each, z) - z * a) * b

    @wp.func
    def relax(x: vec3, xt: vec3, w: scalar, y: vec3, diag: scalar, omega: scalar):
        """A particle's damped Jacobi update (``y`` = h^2 (K x)_i, ``diag`` = h^2 K_ii, kg)."""
        return wp.where(w > scalar(0.0), x - ((x - xt) + w * y) * (omega / (scalar(1.0) + w * diag)), x)

    @wp.func
    def crease_load(w: scalar, force: vec3, h: scalar):
        """What the creases' force (N, kernels/crease.py) adds to a particle's prediction in a
        substep of ``h`` s, w h^2 F (m; 0 for a held particle, w = 0)."""
        return force * (w * (h * h))

    return (stiffness_h2, descent_direction, descent_terms, descent_motion, descent_step, descent_move, relax,
            mass_terms, crease_load)
