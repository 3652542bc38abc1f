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
# A flier that moves more than IMPACT_DEPTH of a cell past the ledge or a side of the frame in one
# substep stops there as a whole, after the Verlet step and before the sweeps (frame_impact_funcs).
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
IMPACT_DEPTH = 0.02
#: and in gravity's (and the push's) moves of a substep: a resting flier never stops as a whole
RESTING_REACH = 4.0


@functools.cache
def frame_impact_funcs(scalar):
    """``(frame_reach, frame_impact_shift, frame_impact_move)`` for ``scalar`` precision.

    A flier that moves into the ledge (or a side of the frame) in a substep by more than
    IMPACT_DEPTH of a cell stops there as a whole: after the Verlet step the flier's free
    particles' deepest reach past each of the four sides is measured, and where it passes that
    (and RESTING_REACH times gravity's move of a substep), the flier's free particles are moved
    back by all of it (each by no more than its own move into the frame in that substep): an
    inelastic impact (their previous positions do not move, so the velocity into the frame is
    what goes). Why: stopped particle by particle, the rows that had not reached the frame yet
    ran on into the stopped ones. An A4 sheet dropped 0.1 m onto the ledge at a tilt of 0.3 rad
    squashed the cell at its corner by 17.6 % (34 % from 0.6 m, 13 % flat from 0.6 m); stopped as
    a whole it keeps 2.9 %, 2.7 % and 0.5 % (with half a cell of reach allowed, the rule before
    2026-12-21: a flier 4.5 cm a substep past the ledge had been squashed into a line). A flier
    resting on the ledge reaches past it by gravity's move alone and is stopped particle by
    particle, so that one landing on a corner topples and lies down."""
    _, vec3, vec4 = vec_types(scalar)

    @wp.func
    def frame_reach(x: vec3, w: scalar, bounds: vec3, reach: vec4):
        """``reach`` (past the left side, right side, ledge, top) updated with particle ``x``
        when it is free (``w > 0``)."""
        r = wp.max(reach, vec4(-x[0], x[0] - bounds[0], -x[1], x[1] - bounds[1]))
        return wp.where(w > scalar(0.0), r, reach)

    @wp.func
    def frame_impact_shift(reach: vec4, cell: scalar, accel_h2: vec3):
        """The translation that takes back a flier's reach past each side (``reach``, m) where it
        passes IMPACT_DEPTH of its smaller ``cell`` side and RESTING_REACH times the substep's
        ``accel_h2``, m."""
        z = scalar(0.0)
        allow = wp.max(scalar(IMPACT_DEPTH) * cell, scalar(RESTING_REACH) * wp.length(accel_h2))
        sx = wp.where(reach[0] > allow, reach[0], z) - wp.where(reach[1] > allow, reach[1], z)
        sy = wp.where(reach[2] > allow, reach[2], z) - wp.where(reach[3] > allow, reach[3], z)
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
