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
# substep stops there as a whole, at its earliest time of impact, after the Verlet step and before
# the sweeps (frame_impact_funcs).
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
#: sides in one substep; deeper, the whole flier stops (frame_impact_funcs)
IMPACT_DEPTH = 0.02
#: and in gravity's (and the push's) moves of a substep: a resting flier never stops as a whole
RESTING_REACH = 4.0


@functools.cache
def frame_impact_funcs(scalar):
    """``(frame_allow, frame_reach, frame_impact_move)`` for ``scalar`` precision.

    A flier that moves into the ledge (or a side or the top of the frame) in a substep by more
    than IMPACT_DEPTH of a cell (and RESTING_REACH times gravity's move of a substep) stops there
    as a whole: after the Verlet step, every free particle's move of the substep is cut to the
    share ``keep`` of it that takes the first of those particles to the frame (the earliest time
    of impact, each particle moving on its straight line), so that the flier's shape between its
    start and its end is kept (a rotation's chords shorten by (omega h)^2 / 8 at most) and all of
    its motion, not only the part into the frame, stops at the impact: an inelastic impact of
    the flier as a body (its previous positions do not move, so the velocity left is ``keep``
    times what it was).

    Why a body: stopped particle by particle, the rows that had not reached the frame yet ran on
    into the stopped ones. An A4 sheet dropped 0.1 m onto the ledge at a tilt of 0.3 rad squashed
    the cell at its corner by 17.6 % (34 % from 0.6 m, 13 % flat from 0.6 m). And why all of the
    motion: the rule before 2026-12-21 moved each particle back out of the frame by the deepest
    particle's depth (no more than its own move into it), which stops a translation but not a
    rotation. A sheet on one pin, swinging flat on the board, struck the frame's side with its
    corner at 2 m/s and went on turning: its bottom row was pressed 21 % short against the side
    (the demo's breeze, wind seed 4, 2026-12-21). A flier resting on the ledge reaches past it
    by gravity's move alone and is stopped particle by particle, so that one landing on a corner
    topples and lies down."""
    _, vec3, _ = vec_types(scalar)
    zero, one = scalar(0.0), scalar(1.0)

    @wp.func
    def frame_allow(cell: scalar, accel_h2: vec3):
        """How far a particle may move past the frame in a substep before its flier stops as a
        whole, m: IMPACT_DEPTH of the flier's smaller ``cell`` side, or RESTING_REACH times the
        substep's ``accel_h2``, whichever is more."""
        return wp.max(scalar(IMPACT_DEPTH) * cell, scalar(RESTING_REACH) * wp.length(accel_h2))

    @wp.func
    def side_keep(after: scalar, before: scalar, allow: scalar, keep: scalar):
        """``keep`` with a particle's depth past one side at the substep's end (``after``) and
        start (``before``, m; negative inside): the share of its move that ends on the side,
        where it went deeper than ``allow`` and deeper than it started."""
        hit = after > allow and after > before
        share = wp.clamp(-before / wp.where(hit, after - before, one), zero, one)
        return wp.where(hit, wp.min(keep, share), keep)

    @wp.func
    def frame_reach(x: vec3, q: vec3, w: scalar, bounds: vec3, allow: scalar, keep: scalar):
        """``keep``, the share of the substep's motion that the flier keeps (1: it strikes
        nothing), updated with particle ``x`` (at the substep's start ``q``) when it is free
        (``w > 0``): past the left side, the right side, the ledge and the top."""
        k = side_keep(-x[0], -q[0], allow, keep)
        k = side_keep(x[0] - bounds[0], q[0] - bounds[0], allow, k)
        k = side_keep(-x[1], -q[1], allow, k)
        k = side_keep(x[1] - bounds[1], q[1] - bounds[1], allow, k)
        return wp.where(w > zero, k, keep)

    @wp.func
    def frame_impact_move(keep: scalar, x: vec3, q: vec3):
        """A free particle's move (added to ``x``) when its flier keeps the share ``keep`` of the
        substep's motion: back along its own move ``x - q`` (the impact only removes motion; a
        1 cm flier that the impact deformed had fed its rebound when particles coming back out
        of the frame moved too, and bounced from a 0.6 m fall to the board's top)."""
        return (keep - one) * (x - q)

    return frame_allow, frame_reach, frame_impact_move


@functools.cache
def frame_impact_stage(scalar):
    """``stop_flier(f, n, keep, inv_mass, pos, prev)`` for ``scalar`` precision: a flier in
    memory that keeps the share ``keep`` of its substep's motion (frame_impact_funcs), each free
    particle moved by ``frame_impact_move``; nothing where ``keep`` is 1."""
    _, vec3, _ = vec_types(scalar)
    _, _, frame_impact_move = frame_impact_funcs(scalar)

    @wp.func
    def stop_flier(f: int, n: int, keep: scalar, inv_mass: wp.array2d(dtype=scalar), pos: wp.array2d(dtype=vec3),
                   prev: wp.array2d(dtype=vec3)):
        if keep < scalar(1.0):  # the flier hit the frame as a whole
            for p in range(n):
                if inv_mass[p, f] > scalar(0.0):
                    x = pos[p, f]
                    pos[p, f] = x + frame_impact_move(keep, x, prev[p, f])

    return stop_flier
