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
#
# A flier that moves more than half a cell past the ledge or a side of the frame in one substep
# stops there as a whole, after the Verlet step and before the sweeps (frame_impact_funcs).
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


#: share of a flier's smaller cell side that its particles may go into the ledge or the frame's
#: sides in one substep; deeper, the whole flier stops (frame_impact_shift)
IMPACT_DEPTH = 0.5


@functools.cache
def frame_impact_funcs(scalar):
    """``(frame_reach, frame_impact_shift, frame_impact_move)`` for ``scalar`` precision.

    A flier that moves more than a row of its grid in a substep toward the ledge (or a side of
    the frame) puts several rows past it at once, and the contact, particle by particle, stops
    them all on the same line: the rows collapse onto each other, with no direction left along
    which the constraints could open them (a 1 cm flier landing at 3 m/s, 4.5 cm a substep at
    1/75 s, was squashed into a line). So after the Verlet step the flier's free particles'
    deepest reach past each of the four sides is measured, and where it passes IMPACT_DEPTH of
    a cell, the flier's free particles are moved back as a whole, by the excess (each by no more
    than its own move into the frame in that substep): the flier stops on the frame with its rows
    apart, an inelastic impact (its previous positions do not move, so the velocity into the
    frame is what goes). A resting flier's reach, gravity's
    g h^2 a substep, stays under it wherever gravity moves it less than half a cell a substep
    (a 1 cm flier: substeps under 13 ms); where it does not, the flier on the ledge is held up
    by the excess, as the ledge would hold a rigid one."""
    _, vec3, vec4 = vec_types(scalar)

    @wp.func
    def frame_reach(x: vec3, w: scalar, bounds: vec3, reach: vec4):
        """``reach`` (past the left side, right side, ledge, top) updated with particle ``x``
        when it is free (``w > 0``)."""
        r = wp.max(reach, vec4(-x[0], x[0] - bounds[0], -x[1], x[1] - bounds[1]))
        return wp.where(w > scalar(0.0), r, reach)

    @wp.func
    def frame_impact_shift(reach: vec4, allow: scalar):
        """The translation that brings a flier's reach past each side back to ``allow``, m."""
        z = scalar(0.0)
        sx = wp.max(reach[0] - allow, z) - wp.max(reach[1] - allow, z)
        sy = wp.max(reach[2] - allow, z) - wp.max(reach[3] - allow, z)
        return vec3(sx, sy, z)

    @wp.func
    def frame_impact_move(shift: vec3, x: vec3, q: vec3):
        """A particle's part of the flier's ``shift``: no more than takes back its own move of
        the substep, ``x - q``, so that the impact only removes motion into the frame. (A flier
        that the impact deforms, one sweep a substep, has particles coming back out; moving them
        too fed its rebound: a 1 cm flier bounced from a 0.6 m fall to the board's top.)"""
        z = vec3(scalar(0.0), scalar(0.0), scalar(0.0))
        back = q - x
        return wp.min(wp.max(shift, wp.min(z, back)), wp.max(z, back))

    return frame_reach, frame_impact_shift, frame_impact_move


@functools.cache
def frame_impact_stage(scalar):
    """``stop_flier(f, n, shift, inv_mass, pos, prev)`` for ``scalar`` precision: a flier in
    memory whose ``frame_impact_shift`` is ``shift`` stopped on the frame, each free particle
    moved by its part of it (``frame_impact_move``); nothing where ``shift`` is zero."""
    _, vec3, _ = vec_types(scalar)
    _, _, frame_impact_move = frame_impact_funcs(scalar)

    @wp.func
    def stop_flier(f: int, n: int, shift: vec3, inv_mass: wp.array2d(dtype=scalar), pos: wp.array2d(dtype=vec3),
                   prev: wp.array2d(dtype=vec3)):
        if shift[0] != scalar(0.0) or shift[1] != scalar(0.0):  # the flier hit the frame as a whole
            for p in range(n):
                if inv_mass[p, f] > scalar(0.0):
                    x = pos[p, f]
                    pos[p, f] = x + frame_impact_move(shift, x, prev[p, f])

    return stop_flier
