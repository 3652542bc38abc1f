# Stage: board contact. The board is the plane z = 0 seen from +z; a flier rests on it at its
# stacking height z_floor (a paper thickness above the fliers beneath it). The board's frame
# keeps particles in 0 <= x <= width and y <= height, the ledge along its bottom edge stops
# them at y = 0, and the glass at z = depth stops them leaving toward the viewer. The push
# toward the board is an acceleration added in the integration stage.
#
# The ledge and the two sides of the frame have Coulomb friction, position-based (Macklin et al.
# 2014, "Unified particle physics for real-time applications", sec. 6.1): a particle pushed
# out of the ledge by a depth d loses up to mu * d of the slip along the ledge it made since
# the start of the substep (all of a smaller slip: it sticks). Friction only removes motion, so contact cannot feed energy in; it
# also stops float32 rounding of the constraint corrections (which is not symmetric between
# particles at different distances from the origin) from sliding a resting flier along the ledge.
# The board plane and the glass are frictionless.
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .types import vec_types


@functools.cache
def board_contact_func(scalar):
    """``board_contact(x, q, z_floor, bounds, mu)`` for ``scalar`` precision."""
    _, vec3, _ = vec_types(scalar)

    @wp.func
    def board_contact(x: vec3, q: vec3, z_floor: scalar, bounds: vec3, mu: scalar):
        """Clamp ``x`` into the board's box ``[0, bounds.x] x [0, bounds.y] x [z_floor, bounds.z]``,
        with friction ``mu`` on the ledge (y = 0) and the sides (x = 0, x = bounds.x) against the
        slip since ``q``, the particle's position at the start of the substep."""
        cx = wp.clamp(x[0], scalar(0.0), bounds[0])
        cy = wp.clamp(x[1], scalar(0.0), bounds[1])
        cz = wp.clamp(x[2], z_floor, bounds[2])
        # Selects, not ifs: the friction is computed for every particle and kept only where it
        # touches, so that a sweep of the unrolled kernel has no branch (see constraints.py).
        lim = mu * (-x[1])  # on the ledge (y < 0): friction along it
        cx = wp.where(x[1] < scalar(0.0), wp.clamp(cx - wp.clamp(cx - q[0], -lim, lim), scalar(0.0), bounds[0]), cx)
        depth = wp.max(-x[0], x[0] - bounds[0])  # against a side: friction along it
        lim = mu * depth
        cy = wp.where(depth > scalar(0.0), wp.clamp(cy - wp.clamp(cy - q[1], -lim, lim), scalar(0.0), bounds[1]), cy)
        return vec3(cx, cy, cz)

    return board_contact
