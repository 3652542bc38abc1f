# Stage: integration. Position Verlet without stored velocities (Jakobsen 2001, "Advanced
# Character Physics"): x' = x + damp * (x - x_prev) + a * h^2, with damp = exp(-damping * h) so
# that the decay per second does not depend on h. Particles of zero inverse mass (pinned or
# grabbed) are kinematic and are not moved here.
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .types import vec_types


@functools.cache
def verlet_integrator(scalar):
    """``verlet_particle`` for ``scalar`` precision."""
    _, vec3, _ = vec_types(scalar)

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
        """One Verlet step of particle ``p`` of flier ``f``.

        ``accel_h2`` is the acceleration times h^2 (m); ``max_move`` caps the distance a
        particle travels in one substep (m), so that violent input cannot inject unbounded energy.
        """
        if inv_mass[p, f] > scalar(0.0):
            x = pos[p, f]
            move = damp * (x - prev[p, f]) + accel_h2
            n = wp.length(move)
            if n > max_move:
                move = move * (max_move / n)
            if not wp.isfinite(n):  # a corrupted velocity moves nothing rather than spreading NaN
                move = vec3(scalar(0.0), scalar(0.0), scalar(0.0))
            prev[p, f] = x
            pos[p, f] = x + move

    return verlet_particle
