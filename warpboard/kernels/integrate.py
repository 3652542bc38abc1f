# Stage: integration. Position Verlet without stored velocities (Jakobsen 2001, "Advanced
# Character Physics"): x' = x + damp * (x - x_prev) + a * h^2, with damp = exp(-damping * h) so
# that the decay per second does not depend on h. Particles of zero inverse mass (pinned or
# grabbed) are kinematic and are not moved here.
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .fast_math import fast_div_sqrt
from .types import vec_types


@functools.cache
def verlet_move(scalar):
    """``verlet_move(x, x_prev, damp, accel_h2, max_move)``: the displacement of one Verlet step,
    for ``scalar`` precision."""
    _, vec3, _ = vec_types(scalar)

    @wp.func
    def move(x: vec3, q: vec3, damp: scalar, accel_h2: vec3, max_move: scalar):
        """``damp * (x - q) + accel_h2`` capped at ``max_move`` (m), so that violent input cannot
        inject unbounded energy; zero when it is not finite (a corrupted velocity moves nothing
        rather than spreading NaN). Selects, no branch (see constraints.py)."""
        m = damp * (x - q) + accel_h2
        n2 = wp.dot(m, m)
        if wp.static(scalar == wp.float32):
            s = fast_div_sqrt(max_move, n2)
        else:
            s = max_move / wp.sqrt(n2)
        m = m * wp.where(n2 > max_move * max_move, s, scalar(1.0))
        return wp.where(wp.isfinite(n2), m, vec3(scalar(0.0), scalar(0.0), scalar(0.0)))

    return move


@functools.cache
def verlet_integrator(scalar):
    """``verlet_particle`` for ``scalar`` precision."""
    _, vec3, _ = vec_types(scalar)
    move = verlet_move(scalar)

    @wp.func
    def verlet_particle(
        p: int,
        f: int,
        damp: scalar,
        accel_h2: vec3,
        max_move: scalar,
        inv_mass: wp.array2d(dtype=scalar),
        pos: wp.array2d(dtype=vec3),
        prev: wp.array2d(dtype=vec3),
    ):
        """One Verlet step of particle ``p`` of flier ``f``; ``accel_h2`` is the acceleration
        times h^2 (m). Kinematic particles (zero inverse mass) stay put."""
        if inv_mass[p, f] > scalar(0.0):
            x = pos[p, f]
            m = wp.static(move)(x, prev[p, f], damp, accel_h2, max_move)
            prev[p, f] = x
            pos[p, f] = x + m

    return verlet_particle
