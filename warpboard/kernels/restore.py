# Stage: shape restoring. Paper cannot pass through itself, and it does not stretch by
# percents; a sheet of distance constraints without collisions can do both. A violent gesture
# (a finger that jumps metres in a frame) can drag a flier through itself into a tangle that
# Gauss-Seidel cannot undo: a local minimum whose constraints stay strained by 8-25 % RMS, at
# rest, or turning at the speed cap for ever. A tangle keeps feeding that turn: the
# projection along a constraint's current direction is not the constraint force of the
# previous positions (SHAKE's), and a compressed constraint of a turning pair adds angular
# momentum, k r x (v_j - v_i) per projection; in a tangle such constraints stay compressed
# sweep after sweep (benchmarks/RESULTS.md, section 4). Paper crushed into a line is such a
# state too (a landing no longer crushes it: board_contact.frame_impact_funcs).
#
# So every RESTORE_CHECK seconds each awake flier that no finger holds has its RMS stretch
# (structural and shear constraints; of the paper model's diagonals, which resist stretch only,
# their stretch alone: a strip bent or twisted across shortens them) measured, and its largest. After RESTORE_CHECKS checks in a
# row over SimConfig.restore_strain (paper-like, 5 %, by default), or one constraint over
# RESTORE_PEAK times it, or over RESTORE_CAPPED times it while moving at the speed cap, the
# flier is RESTORING for RESTORE_TIME:
# the step kernels skip it (as they skip a sleeping one), and this kernel moves each free
# particle a share beta of the way to the flier's rest shape laid flat, parallel to the board,
# at the rigid placement that fits it best (Mueller et al. 2005, "Meshless deformations based on
# shape matching", in the board's plane), every frame, and the whole way in the last; the flier
# is then at rest in its shape, and the step takes it again. A pull inside the step would fight
# the constraints, which drag the half-restored tangle back into its minimum (a crumpled 1 cm
# flier stayed at 15 % under a pull of half the way a frame).
# - Pins and other kinematic particles stay put and weigh PIN_WEIGHT times the whole flier in
#   the fit, so the shape comes back through them (the least-squares fit of pins that the
#   paper's own stretch no longer matches).
# - The shape is kept within the board's frame as a whole: a clamp per particle would crush it
#   against the ledge again. Not a pinned one: the pins hold it where they are.
# - A pose that the tangle mirrored comes back face down (a turn about an axis in the board's
#   plane), not mirrored. A pinned flier is not shifted off its pins to fit the frame; where
#   its fit overflows the frame it is turned instead, as far as its pins allow: on two pins to
#   its other face (a sheet pinned at its top corners came back face down above them, off the
#   board), on one pin about it too (a 1.8 m sheet on a pin at its side came back into the
#   frame's side and the ledge, and was crushed there at 11 % RMS).
# - Paper strained for a moment (let go of by a finger, a long strip toppling at a coarse
#   substep) is under the limit again before the third check. A flier that its pins or its own
#   weight strain again after a restore is not restored again until a check finds it under the
#   limit, or a finger has held it: a restore is for states the constraints cannot leave, not
#   for a load they carry. A pinned flier must also have been still since the check before (the
#   sleep stage's count of still frames; with sleeping off only a finger clears it): a strip that
#   the solver cannot hold (40 cm x 1.2 cm, clamped at one end by three pins: the cantilever
#   swings down, at 3 x 4 sweeps) passes under the limit as it swings, and was restored every
#   1.4 s, for ever; the ends of its swing are still for an instant. A free flier falls from its
#   restore and may land crushed (a 1 m x 2.6 cm strip at one substep of 1/16 s): its mark goes
#   at the first check under the limit (benchmarks/RESULTS.md, section 4).
#
# - Under a wind that moves the stage is left out, as sleeping is (still air keeps both): gusts
#   load paper past the limit wherever the solver is coarse for the grid (an 18x18 sheet on four
#   pins in a gusty 1.5 m/s at 3 x 4 sweeps averages 5 % RMS), and stretch cannot tell a load
#   from a tangle. When the wind drops, a tangle it left is put back.
#
# Cost: one read and write of a counter per awake flier and frame; a pass over the structural
# and shear constraints every RESTORE_CHECK, the group's fliers in turn; the restore itself only
# for the fliers that need it. Asleep fliers cost one read. restore_strain = 0, or a wind that
# moves, leaves the launch out.
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .sleep import AWAKE, HELD, RESTORING, largest_move_func
from .types import vec_types

#: seconds between two stretch checks of an awake flier
RESTORE_CHECK = 0.1
#: checks in a row that must find a flier over the limit before it is restored: paper that a
#: finger let go of strained, or a long strip toppling at a coarse substep, is over it for a
#: moment and comes back by itself; a tangle stays
RESTORE_CHECKS = 3
#: a flier is over the limit too where one structural or shear constraint is strained (or
#: compressed) by more than this many times SimConfig.restore_strain: a tangle of a few cells
#: in a long or fine flier is under the RMS limit (three cells of a 42 x 5 flier folded
#: through: 2.5 % RMS, 29 % at one constraint; a 21 x 2 strip with crossed cells: 3.7 % and
#: 17 %), where paper hanging from pins at the default settings peaks at 1.3-1.6 % (an A4
#: sheet, a 3 m one)
RESTORE_PEAK = 3.0
#: a flier moving at the speed cap (SimConfig.max_speed; its fastest particle's last move at
#: CAP_SHARE of the cap or more) is over the limit too where its RMS stretch passes this share of
#: restore_strain: paper that no finger holds leaves the cap within a substep under its damping,
#: so paper that stays there is fed by its compressed constraints (a 2 m x 33 cm strip of 2 x 5
#: wedged between the board and the glass turned at the cap, 3.9 % RMS, 9.6 % at most, for
#: good); the stretch keeps paper falling at the cap on a tall board without air out of it
RESTORE_CAPPED = 0.2
#: share of the speed cap's move a substep (SimConfig.max_speed * h) at which a particle counts
#: as at the cap (the sweeps after the capped Verlet move shift it a little either way)
CAP_SHARE = 0.99
#: seconds a restore lasts
RESTORE_TIME = 0.25
#: weight of a kinematic particle (a pin) in the fit, in units of the flier's free mass: the
#: shape comes back through its pins (within a micrometre of a pin on a 2 m sheet). At 1 (the
#: first version) it came back between its pins and where the paper hung: a 1.8 m sheet on one
#: pin then met its pin 10 cm off, and its constraints flung it at 12 m/s
PIN_WEIGHT = 1.0e6
#: rate at which a restored flier closes the distance to its shape, 1/s: each frame moves it
#: a share 1 - exp(-RESTORE_RATE dt) of the way (8 % at 1/240 s, 74 % at 1/15 s), so a quarter
#: second closes all but exp(-5), under 1 %
RESTORE_RATE = 20.0


@functools.cache
def restore_funcs(scalar, one_way_shear: bool = False):
    """``(strains, pinned, restore_flier)`` for ``scalar`` precision; ``one_way_shear``: the
    diagonals count their stretch only (the paper model's, which shorten where the sheet bends
    across them: a strip bent or twisted across was restored as if crushed)."""
    vec2, vec3, _ = vec_types(scalar)

    @wp.func
    def strains(f: int, nx: int, ny: int, cell: wp.array2d(dtype=scalar), pos: wp.array2d(dtype=vec3)):
        """``(rms, peak)``: the RMS and the largest magnitude of ``(|x_j - x_i| - l) / l`` over the
        structural and shear constraints of flier ``f`` (grid.build_constraints' kinds 0, 1 and
        2), walked cell by cell: a particle is read by its own cell and its neighbours', not once
        per constraint through the index lists."""
        dx = cell[0, f]
        dy = cell[1, f]
        dd = cell[2, f]
        s = scalar(0.0)
        peak = scalar(0.0)
        for r in range(ny):
            for c in range(nx):
                p = r * nx + c
                x = pos[p, f]
                if c + 1 < nx:
                    e = wp.length(pos[p + 1, f] - x) / dx - scalar(1.0)
                    s += e * e
                    peak = wp.max(peak, wp.abs(e))
                if r + 1 < ny:
                    e = wp.length(pos[p + nx, f] - x) / dy - scalar(1.0)
                    s += e * e
                    peak = wp.max(peak, wp.abs(e))
                    if c + 1 < nx:  # the cell's two diagonals
                        e = wp.length(pos[p + nx + 1, f] - x) / dd - scalar(1.0)
                        if wp.static(one_way_shear):
                            e = wp.max(e, scalar(0.0))
                        s += e * e
                        peak = wp.max(peak, wp.abs(e))
                        e = wp.length(pos[p + nx, f] - pos[p + 1, f]) / dd - scalar(1.0)
                        if wp.static(one_way_shear):
                            e = wp.max(e, scalar(0.0))
                        s += e * e
                        peak = wp.max(peak, wp.abs(e))
        count = (nx - 1) * ny + nx * (ny - 1) + 2 * (nx - 1) * (ny - 1)
        return wp.sqrt(s / scalar(count)), peak

    @wp.func
    def fit_weight(w: scalar, mass: scalar):
        """A particle's weight in the fit: its mass, or ``mass`` if kinematic."""
        return wp.where(w > scalar(0.0), scalar(1.0) / wp.where(w > scalar(0.0), w, scalar(1.0)), mass)

    @wp.func
    def pinned(f: int, n: int, inv_mass: wp.array2d(dtype=scalar)):
        """Whether flier ``f`` has a kinematic particle (a pin: no finger holds an AWAKE flier)."""
        for p in range(n):
            if inv_mass[p, f] == scalar(0.0):
                return True
        return False

    @wp.func
    def rest_uv(p: int, nx: int, dx: scalar, dy: scalar):
        """Particle ``p``'s place in the flat rest shape, m (column and row times the cell)."""
        r = p / nx
        return vec2(scalar(p - r * nx) * dx, scalar(r) * dy)

    @wp.func
    def place(flip: scalar, angle: scalar, cx: vec3, cq: vec2, nx: int, ny: int, dx: scalar, dy: scalar,
              bounds: vec3):
        """The shape turned by ``angle`` (rad), ``flip`` = -1 mirrored (face down), with its
        point ``cq`` at ``cx``: the shift ``(sx, sy)`` that would keep it within the board's
        frame as a whole, and by how much it overflows the frame unshifted (m, summed over the
        four sides)."""
        cs = wp.cos(angle)
        sn = wp.sin(angle)
        lo = vec2(scalar(1.0e30), scalar(1.0e30))  # the shape's corners bound it
        hi = vec2(scalar(-1.0e30), scalar(-1.0e30))
        for corner in range(4):
            u = scalar(corner % 2) * scalar(nx - 1) * dx - cq[0]
            v = (scalar(corner / 2) * scalar(ny - 1) * dy - cq[1]) * flip
            g = vec2(cx[0] + cs * u - sn * v, cx[1] + sn * u + cs * v)
            lo = wp.min(lo, g)
            hi = wp.max(hi, g)
        sx = wp.where(lo[0] < scalar(0.0), -lo[0], wp.min(bounds[0] - hi[0], scalar(0.0)))
        sy = wp.where(lo[1] < scalar(0.0), -lo[1], wp.min(bounds[1] - hi[1], scalar(0.0)))
        over = (wp.max(-lo[0], scalar(0.0)) + wp.max(hi[0] - bounds[0], scalar(0.0)) + wp.max(-lo[1], scalar(0.0))
                + wp.max(hi[1] - bounds[1], scalar(0.0)))
        return sx, sy, over

    @wp.func
    def restore_flier(f: int, nx: int, ny: int, cell: wp.array2d(dtype=scalar), z_floor: wp.array(dtype=scalar),
                      bounds: vec3, beta: scalar, inv_mass: wp.array2d(dtype=scalar), pos: wp.array2d(dtype=vec3),
                      prev: wp.array2d(dtype=vec3)):
        """Move each free particle of flier ``f`` a share ``beta`` of the way to the flier's flat
        rest shape at its best rigid placement in the board's plane, at rest (see the module
        comment)."""
        n = nx * ny
        dx = cell[0, f]
        dy = cell[1, f]
        mass = scalar(0.0)  # of the free particles
        kinematic = int(0)
        for p in range(n):
            mass += fit_weight(inv_mass[p, f], scalar(0.0))
            kinematic += wp.where(inv_mass[p, f] > scalar(0.0), 0, 1)
        if mass == scalar(0.0):
            return  # held everywhere: nothing to move
        pin_weight = scalar(PIN_WEIGHT) * mass  # of each kinematic particle
        wsum = scalar(0.0)
        cx = vec3(scalar(0.0), scalar(0.0), scalar(0.0))  # weighted centres: current and rest
        cq = vec2(scalar(0.0), scalar(0.0))
        for p in range(n):
            m = fit_weight(inv_mass[p, f], pin_weight)
            wsum += m
            cx += m * pos[p, f]
            cq += m * rest_uv(p, nx, dx, dy)
        cx = cx / wsum
        cq = cq / wsum
        a00 = scalar(0.0)  # sum m (x - cx)_a (q - cq)_b, a in (x, y), b in (u, v)
        a01 = scalar(0.0)
        a10 = scalar(0.0)
        a11 = scalar(0.0)
        for p in range(n):
            m = fit_weight(inv_mass[p, f], pin_weight)
            q = rest_uv(p, nx, dx, dy) - cq
            x = pos[p, f] - cx
            a00 += m * x[0] * q[0]
            a01 += m * x[0] * q[1]
            a10 += m * x[1] * q[0]
            a11 += m * x[1] * q[1]
        # mirrored in the board's plane, the shape comes back face down (a pose the tangle
        # mirrored); the rotation that best fits is that of the 2x2 polar decomposition
        flip = scalar(1.0)
        if a00 * a11 - a01 * a10 < scalar(0.0):
            flip = scalar(-1.0)
        angle = wp.atan2(a10 - flip * a01, a00 + flip * a11)
        sx, sy, over = place(flip, angle, cx, cq, nx, ny, dx, dy, bounds)
        if kinematic > 0:  # the pins hold it where they are: turned or turned over to fit, not shifted
            sx = scalar(0.0)
            sy = scalar(0.0)
            # two pins allow the other face (a mirror about the line through them); one, any
            # turn about it: the other face, then turns of 45 degrees either way, first that fits
            tries = wp.where(kinematic == 1, 16, wp.where(kinematic == 2, 2, 1))
            best = over
            f0 = flip
            for c in range(1, tries):
                fc = wp.where(c % 2 == 0, f0, -f0)
                k = c / 2
                side = wp.where(k % 2 == 1, scalar(1.0), scalar(-1.0))
                turn = scalar((k + 1) / 2) * side * scalar(0.7853981633974483)  # 0, +-45, +-90, +-135, 180 degrees
                ac = wp.atan2(a10 - fc * a01, a00 + fc * a11) + turn
                if best > scalar(0.0):
                    _sx, _sy, oc = place(fc, ac, cx, cq, nx, ny, dx, dy, bounds)  # pinned: no shift
                    if oc < best:
                        best = oc
                        flip = fc
                        angle = ac
        cs = wp.cos(angle)
        sn = wp.sin(angle)
        gz = wp.clamp(cx[2], z_floor[f], bounds[2])
        for p in range(n):
            if inv_mass[p, f] > scalar(0.0):
                q = rest_uv(p, nx, dx, dy) - cq
                u = q[0]
                v = q[1] * flip
                goal = vec3(cx[0] + cs * u - sn * v + sx, cx[1] + sn * u + cs * v + sy, gz)
                x = pos[p, f]
                y = x + beta * (goal - x)
                pos[p, f] = y
                prev[p, f] = y

    return strains, pinned, restore_flier


@functools.cache
def restore_stage(scalar, one_way_shear: bool = False):
    """``check_restore(f, nx, ny, cell, z_floor, bounds, limit, cap_move2, check_frames, restore_frames,
    beta, active, rest_frames, health, strained, inv_mass, pos, prev)`` for
    ``scalar`` precision: run after the step, in the shape checks' kernel
    (kernels/shape_checks.py); ``one_way_shear`` as :func:`restore_funcs`."""
    _, vec3, _ = vec_types(scalar)
    strains, pinned, restore_flier = restore_funcs(scalar, one_way_shear)
    largest_move2 = largest_move_func(scalar)

    @wp.func
    def check_restore(
        f: int,
        nx: int,
        ny: int,
        cell: wp.array2d(dtype=scalar),
        z_floor: wp.array(dtype=scalar),
        bounds: vec3,
        limit: scalar,
        cap_move2: scalar,
        check_frames: int,
        restore_frames: int,
        beta: scalar,
        active: wp.array(dtype=int),
        rest_frames: wp.array(dtype=int),
        health: wp.array(dtype=int),
        strained: wp.array(dtype=int),
        inv_mass: wp.array2d(dtype=scalar),
        pos: wp.array2d(dtype=vec3),
        prev: wp.array2d(dtype=vec3),
    ):
        """Count the frames of awake flier ``f``; every ``check_frames`` measure its stretch, and
        after RESTORE_CHECKS checks in a row above ``limit`` (RMS; or RESTORE_PEAK times it at
        one constraint; or RESTORE_CAPPED times it while a particle moves at the speed cap, its
        last move's square at ``cap_move2`` or more) make it RESTORING for
        ``restore_frames`` frames: the step kernels skip it while this stage moves it a share
        ``beta`` of the way to its shape each frame, and the whole way in the last. ``health``
        counts the frames since the last check, or up to 0 from ``-restore_frames`` during a
        restore; ``strained`` counts the checks in a row over the limit, and is -1 after a
        restore until a check finds the flier under it, and a pinned one still too, for the
        ``check_frames`` before it (``rest_frames``, the sleep stage's count: a flier that a pin
        or its own weight strains again is restored once, not again and again, until a finger
        has held it). A finger that takes a RESTORING flier (HELD) ends its restore."""
        state = active[f]
        h = health[f]
        if state == RESTORING:
            h += 1
            restore_flier(f, nx, ny, cell, z_floor, bounds, wp.where(h == 0, scalar(1.0), beta), inv_mass, pos, prev)
            health[f] = h
            if h == 0:  # in its shape, at rest: the step takes it again
                active[f] = AWAKE
                rest_frames[f] = 0
            return
        if state == HELD:  # what a finger does to it is the finger's: checked afresh once it lets go
            strained[f] = 0
        if state != AWAKE:
            return
        if h < 0:  # a finger took it during its restore
            h = 0
        if h + 1 < check_frames:
            health[f] = h + 1
            return
        health[f] = 0
        count = strained[f]
        rms, peak = strains(f, nx, ny, cell, pos)
        fed = False  # turning at the cap, strained: the pass over the moves only where strained
        if rms > scalar(RESTORE_CAPPED) * limit:
            fed = largest_move2(f, nx * ny, pos, prev) >= cap_move2
        if rms <= limit and peak <= scalar(RESTORE_PEAK) * limit and not fed:
            # a free flier's mark goes now (it falls from its restore and may land crushed); a
            # pinned one's once it has been still since the last check (swinging through its
            # shape, or turning at the end of a swing, is not being back in it)
            if count >= 0 or not pinned(f, nx * ny, inv_mass) or rest_frames[f] >= check_frames:
                strained[f] = 0
        elif count >= 0:  # over the limit again (not since its last restore)
            count += 1
            strained[f] = count
            if count >= wp.static(RESTORE_CHECKS):
                active[f] = RESTORING
                health[f] = -restore_frames
                strained[f] = -1  # until a check finds it under the limit: its load, not a tangle

    return check_restore
