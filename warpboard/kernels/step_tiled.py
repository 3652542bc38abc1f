# One frame of every flier with one thread block per flier (as NVIDIA's NvCloth does): the
# block loads its flier's positions, previous positions, inverse masses and rest lengths into
# shared memory once, runs all substeps and sweeps there, and stores the flier once at the end.
# A sweep is the colour-ordered constraint list cut into rows of at most one constraint per
# thread, no two of a row sharing a particle (slot_table): each thread projects its slot of a
# row, then the block synchronises, so the rows in order give the generic kernel's Gauss-Seidel
# in colour order bit for bit (the "colored" solver). 12 rows a sweep for a 7x7 flier. Grid
# order (the "gauss-seidel" solver, the default) is cut into rows too, by its dependency levels
# (grid_order_levels): each constraint in the row after the last one before it that shares a
# particle, which gives the generic kernel's grid order bit for bit, in 22 rows for a 7x7 flier.
#
# It is the design for boards of few fliers: a 7x7 flier gives the card 32 threads instead of
# one, so 1,000 fliers fill more of it. It covers float32 Gauss-Seidel in either order without
# long-range attachments (XPBD compliance too: a slot's multiplier in a shared tile, where it fits
# in a block's 48 KB); the frame's wind impulse is a thread-per-particle launch before it
# (wind.wind_particles, the fused kernels' own wind functions). A scene asks for it with
# ``SimConfig(kernel="tiled")``; ``kernel="auto"`` takes it on CUDA in colour order only
# (scene._designs: grid order has not been timed on a card).
# On the CPU a block runs as one lane (Warp's CPU tile semantics), which loops over every slot;
# with wp.config.enable_cpu_blocks it runs a lane per slot as CUDA does, fibers that switch at each
# barrier (a test runs it so, which proves the barriers).
import functools

import numpy as np
import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .. import grid
from .board_contact import IMPACT_DEPTH, board_contact_func, frame_impact_funcs
from .constraints import distance_moves, kind_compliance, xpbd_projector
from .integrate import carried_sum, verlet_move
from .sleep import ASLEEP, AWAKE, HELD, settle

MAX_PARTICLES = 1024  # particle indices are packed in 10 bits (see slot_table)
INDEX_BITS = 10

_contact = board_contact_func(wp.float32)
_reach, _impact_shift, _impact_move = frame_impact_funcs(wp.float32)
_move = verlet_move(wp.float32)
_carried = carried_sum(wp.float32)
_exact, _approx = distance_moves(wp.float32)
_xpbd = xpbd_projector(wp.float32)


# A thread's store into a shared tile without the barrier that Warp's tile_scatter_masked ends
# with: the kernel stores what a phase writes (both ends of a row's constraints, a thread's own
# particles) and then passes one barrier, a masked scatter that stores nothing. (The snippet is
# a template over the tile's type, so the shape in the stub's annotation does not bind it.)
_SharedVec3 = wp.tile(dtype=wp.vec3, shape=(MAX_PARTICLES,), storage="shared")
_SharedFloat = wp.tile(dtype=float, shape=(MAX_PARTICLES,), storage="shared")


@wp.func
def _max4(a: wp.vec4, b: wp.vec4):
    """Componentwise maximum (the block's reduction of the frame reach)."""
    return wp.max(a, b)


@wp.func_native("if (ok) t.data(wp::tile_coord(i)) = v;")
def _store_vec3(t: _SharedVec3, i: int, v: wp.vec3, ok: bool): ...


@wp.func_native("if (ok) t.data(wp::tile_coord(i)) = v;")
def _store_float(t: _SharedFloat, i: int, v: float, ok: bool): ...


def lanes_for(nx: int, ny: int) -> int:
    """Threads per flier: the most constraints of a colour (a warp multiple, see grid.colour_capacity)."""
    return grid.colour_capacity(nx, ny)


def grid_order_levels(nx: int, ny: int) -> np.ndarray:
    """A level per constraint (in build order, which is grid order): one more than the highest
    level of the constraints before it that share a particle with it. No two constraints of a
    level share a particle, and each particle's constraints come in build order level by level,
    so projecting the levels in turn, each in parallel, reads and writes what Gauss-Seidel in grid
    order does, bit for bit: its dependency chain, 22 levels for a 7x7 grid (34 for 11x11, 55
    for 18x18) against colour order's 12-16 rows."""
    ci, cj, _ = grid.build_constraints(nx, ny)
    last = np.full(nx * ny, -1, dtype=np.int64)
    levels = np.empty(len(ci), dtype=np.int64)
    for c, (i, j) in enumerate(zip(ci.tolist(), cj.tolist())):
        levels[c] = level = max(last[i], last[j]) + 1
        last[i] = last[j] = level
    return levels


def slot_table(nx: int, ny: int, lanes: int, colored: bool = True) -> np.ndarray:
    """The constraints in colour order (``colored``; else in grid order, by ``grid_order_levels``)
    as rows of at most ``lanes`` constraints of one colour (or level), shape ``(rows, lanes)``
    (int32): ``i | j << 10 | kind << 20``, -1 for an empty slot. No two constraints of a row
    share a particle, so a row is projected in parallel, one per thread, and the rows in order
    give Gauss-Seidel in that order bit for bit."""
    ci, cj, ck = grid.build_constraints(nx, ny)
    colours = grid.constraint_colors(nx, ny) if colored else grid_order_levels(nx, ny)
    rows = []
    for colour in range(int(colours.max()) + 1):
        members = np.flatnonzero(colours == colour)  # build order within a colour, as colored_order
        for r in range(0, len(members), lanes):
            row = np.full(lanes, -1, dtype=np.int64)
            m = members[r:r + lanes]
            row[:len(m)] = ci[m] | (cj[m] << INDEX_BITS) | (ck[m] << (2 * INDEX_BITS))
            rows.append(row)
    return np.asarray(rows, dtype=np.int32)


def padded(n: int) -> int:
    """Slots of a shared tile of ``n`` entries: a power of two, at least a warp's 32."""
    return max(32, 1 << (n - 1).bit_length())


@functools.cache
def lam_capacity(nx: int, ny: int, colored: bool = True) -> int:
    """Slots of the XPBD multipliers' shared tile: one per slot of the slot table (a slot keeps
    its multiplier, only its own thread reads and writes it), padded to a power of two."""
    rows = slot_table(nx, ny, lanes_for(nx, ny), colored).shape[0]
    return padded(rows * lanes_for(nx, ny))


#: shared memory the XPBD variant may take a block. Warp opts a tile kernel in to more dynamic
#: shared memory than CUDA's default 48 KB where it needs it (it sets the kernel's
#: CU_FUNC_ATTRIBUTE_MAX_DYNAMIC_SHARED_SIZE_BYTES, up to 227 KB on an H100), but a block that
#: large leaves a few on an SM; kept at the default until a card has timed bigger ones
SHARED_BYTES = 48 * 1024


@functools.cache
def tiled_step_kernel(n_pad: int, exact_sqrt: bool, sleeping: bool, lam_pad: int = 0, carried: bool = False):
    """The block-per-flier step kernel for grids of at most ``n_pad`` particles (cached); with
    ``lam_pad`` > 0, XPBD with a shared tile of that many multipliers (``lam_capacity``); with
    ``carried``, the compensated Verlet step (integrate.py), the carries in a shared tile."""
    xpbd = lam_pad > 0
    moves = _exact if exact_sqrt else _approx
    mask = (1 << INDEX_BITS) - 1

    @wp.kernel(module="unique", enable_backward=False)
    def step_fliers_tiled(
        slots: wp.array2d(dtype=int),
        rest: wp.array2d(dtype=float),
        z_floor: wp.array(dtype=float),
        bounds: wp.vec3,
        substeps: int,
        iterations: int,
        damp: float,
        accel_h2: wp.vec3,
        max_move: float,
        friction: float,
        compliance_h2: wp.vec2,
        sleep_move2: float,
        sleep_frames: int,
        active: wp.array(dtype=int),
        rest_frames: wp.array(dtype=int),
        inv_mass: wp.array2d(dtype=float),
        pos: wp.array2d(dtype=wp.vec3),
        prev: wp.array2d(dtype=wp.vec3),
        carry: wp.array2d(dtype=wp.vec3),
    ):
        f, lane = wp.tid()
        state = active[f]
        if state != AWAKE and state != HELD:  # the whole block leaves together
            return
        bd = wp.block_dim()  # the slots' width on CUDA (one thread per slot), 1 on the CPU
        n = pos.shape[0]
        lanes = slots.shape[1]
        zf = z_floor[f]
        tx = wp.tile_zeros(shape=n_pad, dtype=wp.vec3, storage="shared")
        tq = wp.tile_zeros(shape=n_pad, dtype=wp.vec3, storage="shared")
        tw = wp.tile_zeros(shape=n_pad, dtype=float, storage="shared")
        tr = wp.tile_zeros(shape=wp.static(grid.KIND_COUNT), dtype=float, storage="shared")
        if wp.static(xpbd):
            tl = wp.tile_zeros(shape=wp.static(max(lam_pad, 1)), dtype=float, storage="shared")
        if wp.static(carried):
            tc = wp.tile_zeros(shape=n_pad, dtype=wp.vec3, storage="shared")
        for r in range(0, wp.static(grid.KIND_COUNT), bd):  # rest lengths (the load's barrier covers them)
            k = r + lane
            ok = k < wp.static(grid.KIND_COUNT)
            length = float(0.0)
            if ok:
                length = rest[k, f]
            _store_float(tr, k, length, ok)
        for r in range(0, n, bd):  # load the flier once
            p = r + lane
            ok = p < n
            x = wp.vec3(0.0)
            q = wp.vec3(0.0)
            w = float(0.0)
            if ok:
                x = pos[p, f]
                q = prev[p, f]
                w = inv_mass[p, f]
            _store_vec3(tx, p, x, ok)
            _store_vec3(tq, p, q, ok)
            _store_float(tw, p, w, ok)
            if wp.static(carried):
                kept = wp.vec3(0.0)
                if ok:
                    kept = carry[p, f]
                _store_vec3(tc, p, kept, ok)
        wp.tile_scatter_masked(tw, 0, 0.0, False)  # the barrier
        n_rows = slots.shape[0]
        allow = float(IMPACT_DEPTH) * wp.min(tr[0], tr[1])
        for s in range(substeps):
            for r in range(0, n, bd):  # Verlet
                p = r + lane
                ok = p < n
                x = wp.vec3(0.0)
                q = wp.vec3(0.0)
                if ok:
                    x = tx[p]
                    q = tq[p]
                    if tw[p] > 0.0:
                        q = x
                        if wp.static(carried):
                            x, kept = _carried(x, _move(x, tq[p], damp, accel_h2, max_move), tc[p])
                            _store_vec3(tc, p, kept, True)
                        else:
                            x = x + _move(x, tq[p], damp, accel_h2, max_move)
                _store_vec3(tx, p, x, ok)  # a thread reads and writes its own particles only
                _store_vec3(tq, p, q, ok)
            wp.tile_scatter_masked(tq, 0, wp.vec3(0.0), False)  # the barrier
            reach = wp.vec4(-1.0e30)  # the flier's impact on the frame (board_contact.py)
            for r in range(0, n, bd):
                p = r + lane
                if p < n:
                    reach = _reach(tx[p], tw[p], bounds, reach)
            shift = _impact_shift(wp.tile_reduce(_max4, wp.tile(reach, preserve_type=True))[0], allow)
            if shift[0] != 0.0 or shift[1] != 0.0:  # the same in every lane: the block branches together
                for r in range(0, n, bd):
                    p = r + lane
                    ok = p < n
                    x = wp.vec3(0.0)
                    if ok:
                        x = tx[p]
                        if tw[p] > 0.0:
                            x = x + _impact_move(shift, x, tq[p])
                    _store_vec3(tx, p, x, ok)
                wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)  # the barrier
            if wp.static(xpbd):  # the multipliers start from zero each substep (a thread its own slots')
                for row in range(n_rows):
                    for l in range(lane, lanes, bd):
                        _store_float(tl, row * lanes + l, 0.0, True)
            for it in range(iterations):
                for row in range(n_rows):  # a row's constraints share no particle: one per thread
                    for l in range(lane, lanes, bd):
                        c = slots[row, l]
                        ok = c >= 0
                        i = int(0)
                        j = int(0)
                        xi = wp.vec3(0.0)
                        xj = wp.vec3(0.0)
                        if ok:
                            i = c & wp.static(mask)
                            j = (c >> wp.static(INDEX_BITS)) & wp.static(mask)
                            wi = tw[i]
                            wj = tw[j]
                            xi = tx[i]
                            xj = tx[j]
                            kind = c >> wp.static(2 * INDEX_BITS)
                            if wp.static(xpbd):
                                alpha = kind_compliance(kind, compliance_h2)
                                xi, xj, lc = _xpbd(xi, xj, wi, wj, tr[kind], alpha, tl[row * lanes + l])
                                _store_float(tl, row * lanes + l, lc, True)
                            else:
                                d = xj - xi  # a kinematic pair's moves are exactly 0 (constraints.py)
                                mi, mj = moves(d, tr[kind], wi, wj)
                                xi = xi + mi * d
                                xj = xj - mj * d
                        _store_vec3(tx, i, xi, ok)
                        _store_vec3(tx, j, xj, ok)
                    wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)  # the barrier: the next row reads
                for r in range(0, n, bd):  # board contact after each sweep
                    p = r + lane
                    ok = p < n
                    x = wp.vec3(0.0)
                    if ok:
                        x = _contact(tx[p], tq[p], zf, bounds, friction)
                    _store_vec3(tx, p, x, ok)
                wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)  # the barrier
        asleep = False
        if wp.static(sleeping):
            if state == AWAKE:
                m2 = float(0.0)
                for r in range(0, n, bd):
                    p = r + lane
                    if p < n:
                        m2 = wp.max(m2, wp.length_sq(tx[p] - tq[p]))
                moved = wp.tile_max(wp.tile(m2))  # the block's largest move
                new_state, count = settle(state, rest_frames[f], moved[0] < sleep_move2, sleep_frames)
                asleep = new_state == ASLEEP
                if lane == 0:
                    rest_frames[f] = count
                    if asleep:
                        active[f] = ASLEEP
        for r in range(0, n, bd):  # store the flier once (at rest if it fell asleep)
            p = r + lane
            if p < n:
                pos[p, f] = tx[p]
                if wp.static(carried):
                    carry[p, f] = tc[p]
                if asleep:
                    prev[p, f] = tx[p]
                else:
                    prev[p, f] = tq[p]

    return step_fliers_tiled


def supports(nx: int, ny: int, config, carried: bool = False) -> bool:
    """Whether a group of ``nx * ny`` fliers under ``config`` can use the tiled kernel (the wind's
    impulse, when there is wind, is a thread-per-particle launch before it: wind.wind_particles);
    ``carried``: with the compensated Verlet step's tile of carries as well."""
    if not (nx * ny <= MAX_PARTICLES and config.precision == "float32" and config.solver in ("colored", "gauss-seidel")
            and not config.long_range):
        return False
    if config.xpbd or carried:  # the multipliers' and carries' tiles beside the flier's (positions,
        # previous ones, masses) and the block's two reductions, a lane each
        lam = 4 * lam_capacity(nx, ny, config.solver == "colored") if config.xpbd else 0
        return padded(nx * ny) * (40 if carried else 28) + lam + 20 * lanes_for(nx, ny) + 64 <= SHARED_BYTES
    return True
