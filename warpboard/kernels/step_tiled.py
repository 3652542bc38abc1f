# The tiled design of the step: one thread block per flier (as NVIDIA's NvCloth does). The block
# loads its flier's positions, previous positions, inverse masses and rest data into shared
# memory once, runs all substeps and sweeps there (the stages of kernels/frame.py, in its order),
# and stores the flier once at the end. A sweep is the topology's constraints cut into rows of at
# most one constraint per thread, no two of a row sharing a particle (slot_tables): each thread
# projects its slot of a row with its family's projection, then the block synchronises, so the
# rows in order give the generic kernel's Gauss-Seidel bit for bit. In colour order (the
# "colored" solver) a row is part of a family's colour; in grid order (the default) a row is part
# of a dependency level (model.dependency_levels): each constraint in the row after the last one
# before it that shares a particle, 22 rows a sweep for a 7x7 flier of the paper's families.
#
# It is the design for boards of few fliers: a 7x7 flier gives the card 32 threads instead of
# one, so 1,000 fliers fill more of it. It covers float32 Gauss-Seidel, the bending solve (its
# scratch in shared tiles, its sums bending.SUM_LANES partial sums, a lane each, added in the
# order every design adds them), long-range attachments
# (a thread's own particles against the anchors in the tile) and XPBD compliance too (a slot's
# multiplier in a shared tile, where it fits in a block's 48 KB); the frame's wind impulse is a thread-per-particle launch before it
# (wind.wind_particles_kernel, the fused kernels' own wind functions). A frame with paper-paper
# contacts runs it cut at its sweeps (``split``: a launch per substep, per sweep and for the
# frame's end, each loading and storing its fliers), the contacts' stage in the generic design's
# order on the flier in memory (a lane per particle; the triangles and edges in the dependency
# rows of contact_table), with the generic design's bits. A scene asks for it with
# ``SimConfig(kernel="tiled")``; ``kernel="auto"`` takes it on CUDA for the paper model in
# either order, and for the chords in colour order (solver.designs).
# On the CPU a block runs as one lane (Warp's CPU tile semantics), which loops over every slot;
# with wp.config.enable_cpu_blocks it runs a lane per slot as CUDA does, fibers that switch at each
# barrier (a test runs it so, which proves the barriers).
import functools
from typing import Any

import numpy as np
import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .board_contact import board_contact_func, frame_impact_funcs
from .constraints import ATTACH_SLACK, MAX_ATTACH, attacher, sweeps_done, sweeps_turn
from .frame import FRAME_END, SUBSTEP, SWEEP, StepFlags, stages, sweeps_on
from .integrate import carried_sum, verlet_move
from .paper_contact import contact_bodies
from .sleep import ASLEEP, AWAKE, HELD, settle
from .types import group_structs
from .bending import BEND_OMEGA, SUM_LANES, bending_funcs, linear_combination

MAX_PARTICLES = 1024  # particle indices are packed in 10 bits (see slot_tables)
INDEX_BITS = 10
_MASK = (1 << INDEX_BITS) - 1

_contact = board_contact_func(wp.float32)
_allow, _reach, _impact_move = frame_impact_funcs(wp.float32)
_move = verlet_move(wp.float32)
_, _, _grid_distance, _pair_slack, _ = attacher(wp.float32, True)
_carried = carried_sum(wp.float32)


# A thread's store into a shared tile without the barrier that Warp's tile_scatter_masked ends
# with: the kernel stores what a phase writes (every particle of a row's constraints, a thread's
# own particles) and then passes one barrier, a masked scatter that stores nothing. (The snippet
# is a template over the tile's type, so the shape in the stub's annotation does not bind it.)
_SharedVec3 = wp.tile(dtype=wp.vec3, shape=(MAX_PARTICLES,), storage="shared")
_SharedFloat = wp.tile(dtype=float, shape=(MAX_PARTICLES,), storage="shared")


@wp.func
def _min1(a: float, b: float):
    """The smaller (the block's reduction of the share of its motion that a flier keeps at the
    frame's impact)."""
    return wp.min(a, b)


@wp.func_native("if (ok) t.data(wp::tile_coord(i)) = v;")
def _store_vec3(t: _SharedVec3, i: int, v: wp.vec3, ok: bool): ...


@wp.func_native("if (ok) t.data(wp::tile_coord(i)) = v;")
def _store_float(t: _SharedFloat, i: int, v: float, ok: bool): ...


def _rows(topo) -> list[np.ndarray]:
    """The constraints (indices into the projection order) of each row, in order."""
    lanes = topo.lanes
    if topo.colored:
        groups = []
        start = 0
        for fam, colours in zip(topo.families, topo.colours):
            for colour in range(int(colours.max()) + 1 if colours.size and not fam.linear else 0):
                groups.append(start + np.flatnonzero(colours == colour))
            start += len(colours)
    else:  # the levels of the projected families (the linear ones are the bending stage's)
        from ..model import dependency_levels

        projected = np.concatenate([np.full(len(i), not f.linear) for f, i in zip(topo.families, topo.index)]
                                   or [np.zeros(0, dtype=bool)])
        which = np.flatnonzero(projected)
        rows = topo.ordered_rows()
        levels = dependency_levels([rows[c] for c in which], topo.n)
        groups = [which[levels == level] for level in range(int(levels.max()) + 1 if levels.size else 0)]
    return [members[r:r + lanes] for members in groups for r in range(0, len(members), lanes)]


def slot_table(topo) -> tuple[np.ndarray, np.ndarray]:
    """The topology's constraints as rows of at most ``topo.lanes`` slots, no two of a row sharing
    a particle, two int32 tables of shape (rows, lanes): ``p0 | p1 << 10 | rest row << 20`` and,
    for constraints of three or four particles, ``p2 | p3 << 10``; -1 for an empty slot."""
    flat = topo.ordered_rows()
    rest = np.concatenate(topo.rest_rows) if topo.rest_rows else np.zeros(0, dtype=np.int64)
    rows = _rows(topo)
    word0 = np.full((max(len(rows), 1), topo.lanes), -1, dtype=np.int64)
    word1 = np.full_like(word0, -1)
    for r, members in enumerate(rows):
        for l, c in enumerate(members.tolist()):
            parts = flat[c] + [0] * (4 - len(flat[c]))
            word0[r, l] = parts[0] | parts[1] << INDEX_BITS | int(rest[c]) << (2 * INDEX_BITS)
            word1[r, l] = parts[2] | parts[3] << INDEX_BITS
    if not rows:
        word0 = word0[:0]
    return word0.astype(np.int32), word1.astype(np.int32)


_TABLES: dict = {}


def slot_tables(topo, lanes: int, device) -> tuple:
    """:func:`slot_table` on ``device`` (made once per topology and device); the second table is a
    (1, 1) stand-in where every family is a pair."""
    key = (id(topo), str(device))
    if key not in _TABLES:
        word0, word1 = slot_table(topo)
        if max(f.arity for f in topo.families) <= 2:
            word1 = np.zeros((1, 1), dtype=np.int32)
        _TABLES[key] = (topo, wp.array(word0 if word0.size else np.full((1, lanes), -1, np.int32), dtype=int,
                                       device=device), wp.array(word1, dtype=int, device=device))
    return _TABLES[key][1:]


def bending_table(topo) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The linear families' constraints for the bending stage: ``(lin, inc, coef)``: ``lin``
    (C, 2) int32, each constraint packed as the slot table's two words (its rest row tells its
    family), families in order; ``inc`` (n, k) int32: each particle's constraints in that order,
    ``index | slot << 16`` (slot: its place in the constraint), -1 past its last; ``coef`` (n, k,
    2) float32: the particle's weight b_a in each of them, and b_a^2 (0 past its last)."""
    lin, per = [], [[] for _ in range(topo.n)]
    for fam, index, rows in zip(topo.families, topo.index, topo.rest_rows):
        if not fam.linear:
            continue
        for parts, row in zip(index.tolist(), rows.tolist()):
            for a, q in enumerate(parts):
                b = float(fam.coefficients[a])
                per[q].append((len(lin) | a << 16, b, b * b))
            parts = parts + [0] * (4 - len(parts))
            lin.append((parts[0] | parts[1] << INDEX_BITS | int(row) << (2 * INDEX_BITS), parts[2] | parts[3] << INDEX_BITS))
    width = max([len(v) for v in per] + [1])
    inc = np.full((topo.n, width), -1, dtype=np.int64)
    coef = np.zeros((topo.n, width, 2), dtype=np.float32)
    for q, v in enumerate(per):
        inc[q, :len(v)] = [e for e, _, _ in v]
        coef[q, :len(v)] = [(b, bb) for _, b, bb in v]
    return np.asarray(lin or [(0, 0)], dtype=np.int32).reshape(-1, 2), inc.astype(np.int32), coef


_BENDING: dict = {}


def bending_tables(topo, device) -> tuple:
    """:func:`bending_table` on ``device`` (made once per topology and device); (1, 2), (1, 1) and
    (1, 1) stand-ins without linear families."""
    key = (id(topo), str(device))
    if key not in _BENDING:
        if any(f.linear for f in topo.families):
            lin, inc, coef = bending_table(topo)
        else:
            lin, inc = np.zeros((1, 2), dtype=np.int32), np.full((1, 1), -1, dtype=np.int32)
            coef = np.zeros((1, 1, 2), dtype=np.float32)
        _BENDING[key] = (topo, wp.array(lin, dtype=int, device=device), wp.array(inc, dtype=int, device=device),
                         wp.array(coef, dtype=wp.vec2, device=device))
    return _BENDING[key][1:]


def padded(n: int) -> int:
    """Slots of a shared tile of ``n`` entries: a power of two, at least a warp's 32."""
    return max(32, 1 << (n - 1).bit_length())


def lam_capacity(topo) -> int:
    """Slots of the XPBD multipliers' shared tile: one per slot of the slot table (a slot keeps
    its multiplier, only its own thread reads and writes it), padded to a power of two."""
    return padded(len(_rows(topo)) * topo.lanes)


def family_rows(topo) -> tuple:
    """The families' projection groups for the kernel's dispatch: ``((index of the family whose
    projection and arity the group shares, ((first rest row, end), ...)), ...)``: families of one
    projection function and arity share a branch."""
    groups: dict = {}
    for k, fam in enumerate(topo.families):
        if fam.linear:  # the bending stage's (linear_rows)
            continue
        key = (fam.projection(wp.float32), fam.arity, fam.compliance > 0.0, fam.keeps_multiplier, fam.reads_start)
        start = topo.rest_offset[k]
        groups.setdefault(key, (k, []))[1].append((start, start + fam.rest_count()))
    return tuple((k, tuple(spans)) for k, spans in groups.values())


def linear_rows(topo) -> tuple:
    """The linear families for the bending stage: ``((family index, first rest row, end,
    constraints), ...)``."""
    return tuple((k, topo.rest_offset[k], topo.rest_offset[k] + fam.rest_count(), len(index))
                 for k, (fam, index) in enumerate(zip(topo.families, topo.index)) if fam.linear)


#: shared memory the XPBD variant may take a block. Warp opts a tile kernel in to more dynamic
#: shared memory than CUDA's default 48 KB where it needs it (it sets the kernel's
#: CU_FUNC_ATTRIBUTE_MAX_DYNAMIC_SHARED_SIZE_BYTES, up to 227 KB on an H100), but a block that
#: large leaves a few on an SM; kept at the default until a card has timed bigger ones
SHARED_BYTES = 48 * 1024
#: registers a thread of the tiled kernel may take (CUDA's __maxnreg__): at 104, its blocks of 32
#: threads filled 16 of an SM's 64 warps; at 64, 32 (H100, 2026-12-21: the paper model's
#: converging solve at 100,000 fliers of 7x7 25.0 ms a frame rather than 30.4, in grid order 45.5
#: rather than 53.2; benchmarks/RESULTS.md, section 0)
MAX_REGISTERS = 64


@functools.cache
def tiled_step_kernel(n_pad: int, flags: StepFlags, families: tuple, lam_pad: int, rest_rows: int, dispatch: tuple,
                      linear: tuple = (), split: bool = False):
    """The block-per-flier step kernel for grids of at most ``n_pad`` particles (cached):
    ``families`` (step.projections), ``rest_rows`` rest values a flier, ``dispatch``
    (:func:`family_rows`); with ``flags.xpbd``, a shared tile of ``lam_pad`` multipliers
    (:func:`lam_capacity`); with ``flags.carried``, the compensated Verlet step's carries in a
    shared tile; ``linear`` (:func:`linear_rows`), the bending stage's families (its scratch in
    two shared tiles, its tables :func:`bending_tables`). With ``split``, the frame cut at its
    sweeps for paper-paper contacts: ``(substep, sweep, end)`` kernels as step.sweep_kernels's (its
    own "start" launch, the wind's, is the caller's). Each kernel takes ``(slots0, slots1, m, s,
    c, p, it)``: ``it`` is the sweep's index for ``sweep`` and unused by the others. The split
    frame keeps no XPBD multipliers (they would have to outlive a launch)."""
    if split and flags.xpbd:
        raise ValueError("the tiled frame cut at its sweeps keeps no XPBD multipliers between launches")
    xpbd, carried = flags.xpbd, flags.carried
    r_pad = padded(max(rest_rows, 1))
    l_pad = max(lam_pad, 1) if xpbd else 1
    c_pad = n_pad if carried else 1
    max_arity = max(fam[1] for fam in families)
    _attach_value = attacher(wp.float32, flags.paper_attach)[4]
    GroupModel, GroupState, GroupControl, StepParams = group_structs(wp.float32)
    TileX = wp.tile(dtype=wp.vec3, shape=(n_pad,), storage="shared")
    TileW = wp.tile(dtype=float, shape=(n_pad,), storage="shared")
    TileR = wp.tile(dtype=float, shape=(r_pad,), storage="shared")
    TileL = wp.tile(dtype=float, shape=(l_pad,), storage="shared")
    TileC = wp.tile(dtype=wp.vec3, shape=(c_pad,), storage="shared")
    # the bending stage's scratch: x_t, z (and the relaxed positions) and the partial sums of
    # r.z and z.(h^2 K) z; h^2 K_ii and the partial sums of m |v h|^2
    b_pad = 2 * n_pad + 2 * SUM_LANES if linear else 1
    g_pad = n_pad + SUM_LANES if linear else 1
    TileB = wp.tile(dtype=wp.vec3, shape=(b_pad,), storage="shared")
    TileG = wp.tile(dtype=float, shape=(g_pad,), storage="shared")
    n_lin = sum(count for *_, count in linear)  # the linear constraints, each its h^2 k C in a tile
    k_pad = max(32 * -(-n_lin // 32), 1)
    TileK = wp.tile(dtype=wp.vec3, shape=(k_pad,), storage="shared")

    @wp.func
    def verlet(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
               slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX, tw: TileW,
               tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
        n = s.pos.shape[0]
        for r in range(0, n, bd):
            q_ = r + lane
            ok = q_ < n
            x = wp.vec3(0.0)
            q = wp.vec3(0.0)
            if ok:
                x = tx[q_]
                q = x
                if tw[q_] > 0.0:
                    if wp.static(carried):
                        x, kept = _carried(x, _move(x, tq[q_], p.damp, p.accel_h2, p.max_move), tc[q_])
                        _store_vec3(tc, q_, kept, True)
                    else:
                        x = x + _move(x, tq[q_], p.damp, p.accel_h2, p.max_move)
                else:  # kinematic: it glides (integrate.py)
                    x = x + (x - tq[q_])
            _store_vec3(tx, q_, x, ok)  # a thread reads and writes its own particles only
            _store_vec3(tq, q_, q, ok)
        wp.tile_scatter_masked(tq, 0, wp.vec3(0.0), False)  # the barrier

    @wp.func
    def frame_impact(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
                     slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX, tw: TileW,
                     tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
        n = s.pos.shape[0]
        allow = _allow(wp.min(m.cell[0, f], m.cell[1, f]), p.accel_h2)
        keep = float(1.0)  # the flier's impact on the frame (board_contact.py)
        for r in range(0, n, bd):
            q_ = r + lane
            if q_ < n:
                keep = _reach(tx[q_], tq[q_], tw[q_], m.bounds, allow, keep)
        keep = wp.tile_reduce(_min1, wp.tile(keep))[0]
        if keep < 1.0:  # the same in every lane: the block branches together
            for r in range(0, n, bd):
                q_ = r + lane
                ok = q_ < n
                x = wp.vec3(0.0)
                if ok:
                    x = tx[q_]
                    if tw[q_] > 0.0:
                        x = x + _impact_move(keep, x, tq[q_])
                _store_vec3(tx, q_, x, ok)
            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)  # the barrier

    @wp.func
    def reset_multipliers(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
                          slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX,
                          tw: TileW, tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
        lanes = slots0.shape[1]
        for row in range(slots0.shape[0]):  # a thread its own slots'
            for l in range(lane, lanes, bd):
                _store_float(tl, row * lanes + l, 0.0, True)

    @wp.func
    def never(row: int):
        return False

    def in_spans(spans):
        """``row`` within one of ``spans`` (compile-time bounds)."""
        if not spans:
            return never
        if spans[0][0] == 0 and spans[0][1] >= rest_rows:

            @wp.func
            def every(row: int):
                return True

            return every
        lo, hi = spans[0]
        rest_of = in_spans(spans[1:])

        @wp.func
        def inside(row: int):
            return (row >= wp.static(lo) and row < wp.static(hi)) or wp.static(rest_of)(row)

        return inside

    linear_spans = in_spans([(lo, hi) for _, lo, hi, _ in linear])  # the bending stage's rest rows

    @wp.func
    def no_family(c0: int, c1: int, index: int, p: StepParams, tx: TileX, tq: TileX, tw: TileW, tr: TileR,
                  tl: TileL):
        z = wp.vec3(0.0)
        return z, z, z, z, int(0), float(0.0)

    def project_slot(groups):
        """The projection of one slot's constraint: the branch of its family's group (``groups``,
        the rest of the dispatch list); the slot's particles back as (x0, x1, x2, x3, arity,
        residual), the residual step.py's (correction / rest)^2 of a stretch pair (with
        flags.converge; else 0)."""
        if not groups:
            return no_family
        k, spans = groups[0]
        project, arity, compliant, keeps, start, _, stretch = families[k]
        track = flags.converge and stretch and arity == 2
        inside = in_spans(spans)
        others = project_slot(groups[1:])
        last = len(groups) == 1

        @wp.func
        def slot(c0: int, c1: int, index: int, p: StepParams, tx: TileX, tq: TileX, tw: TileW, tr: TileR,
                 tl: TileL):
            row = c0 >> wp.static(2 * INDEX_BITS)
            i0 = c0 & wp.static(_MASK)
            i1 = (c0 >> wp.static(INDEX_BITS)) & wp.static(_MASK)
            i2 = c1 & wp.static(_MASK)
            i3 = (c1 >> wp.static(INDEX_BITS)) & wp.static(_MASK)
            x0 = tx[i0]
            x1 = tx[i1]
            x2 = wp.vec3(0.0)
            x3 = wp.vec3(0.0)
            done = int(0)
            res = float(0.0)
            if wp.static(inside)(row):
                alpha = float(0.0)
                lam = float(0.0)
                if wp.static(compliant):
                    alpha = p.alpha[row]
                if wp.static(keeps):
                    lam = tl[index]
                if wp.static(arity == 2 and start):
                    d0, d1, lam = wp.static(project)(x0, x1, tq[i0], tq[i1], tw[i0], tw[i1], tr[row], alpha, lam)
                    x0 = x0 + d0
                    x1 = x1 + d1
                if wp.static(arity == 2 and not start):
                    d0, d1, lam = wp.static(project)(x0, x1, tw[i0], tw[i1], tr[row], alpha, lam)
                    x0 = x0 + d0  # a held pair's moves are exactly 0 (constraints.py)
                    x1 = x1 + d1
                if wp.static(track):  # step.py's residual
                    res = wp.length_sq(d0 - d1) / (tr[row] * tr[row])
                if wp.static(arity == 3 and start):
                    x2 = tx[i2]
                    d0, d1, d2, lam = wp.static(project)(x0, x1, x2, tq[i0], tq[i1], tq[i2], tw[i0], tw[i1], tw[i2],
                                                         tr[row], alpha, lam)
                    x0 = x0 + d0
                    x1 = x1 + d1
                    x2 = x2 + d2
                if wp.static(arity == 3 and not start):
                    x2 = tx[i2]
                    d0, d1, d2, lam = wp.static(project)(x0, x1, x2, tw[i0], tw[i1], tw[i2], tr[row], alpha, lam)
                    x0 = x0 + d0
                    x1 = x1 + d1
                    x2 = x2 + d2
                if wp.static(arity == 4 and start):
                    x2 = tx[i2]
                    x3 = tx[i3]
                    d0, d1, d2, d3, lam = wp.static(project)(x0, x1, x2, x3, tq[i0], tq[i1], tq[i2], tq[i3], tw[i0],
                                                             tw[i1], tw[i2], tw[i3], tr[row], alpha, lam)
                    x0 = x0 + d0
                    x1 = x1 + d1
                    x2 = x2 + d2
                    x3 = x3 + d3
                if wp.static(arity == 4 and not start):
                    x2 = tx[i2]
                    x3 = tx[i3]
                    d0, d1, d2, d3, lam = wp.static(project)(x0, x1, x2, x3, tw[i0], tw[i1], tw[i2], tw[i3], tr[row],
                                                             alpha, lam)
                    x0 = x0 + d0
                    x1 = x1 + d1
                    x2 = x2 + d2
                    x3 = x3 + d3
                if wp.static(keeps):
                    _store_float(tl, index, lam, True)
                done = wp.static(arity)
            if wp.static(not last):
                if done == 0:
                    x0, x1, x2, x3, done, res = wp.static(others)(c0, c1, index, p, tx, tq, tw, tr, tl)
            return x0, x1, x2, x3, done, res

        return slot

    slot_projection = project_slot(dispatch)

    def constraints_stage(now: bool):
        """The "constraints" stage (``now``: "constraints_now", frame.py: the current positions
        in place of the substep's start ones)."""

        @wp.func
        def constraints(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
                        slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX, tw: TileW,
                        tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
            lanes = slots0.shape[1]
            worst = float(0.0)
            for row in range(slots0.shape[0]):  # a row's constraints share no particle: one per thread
                for l in range(lane, lanes, bd):
                    c0 = slots0[row, l]
                    ok = c0 >= 0
                    c1 = int(0)
                    if wp.static(max_arity > 2):
                        if ok:
                            c1 = slots1[row, l]
                    x0 = wp.vec3(0.0)
                    x1 = wp.vec3(0.0)
                    x2 = wp.vec3(0.0)
                    x3 = wp.vec3(0.0)
                    arity = int(0)
                    if ok:
                        if wp.static(now):
                            x0, x1, x2, x3, arity, res = wp.static(slot_projection)(c0, c1, row * lanes + l, p, tx, tx,
                                                                                    tw, tr, tl)
                        else:
                            x0, x1, x2, x3, arity, res = wp.static(slot_projection)(c0, c1, row * lanes + l, p, tx, tq,
                                                                                    tw, tr, tl)
                        worst = wp.max(worst, res)
                    c0 = wp.where(ok, c0, 0)
                    _store_vec3(tx, c0 & wp.static(_MASK), x0, ok)
                    _store_vec3(tx, (c0 >> wp.static(INDEX_BITS)) & wp.static(_MASK), x1, ok)
                    if wp.static(max_arity > 2):
                        _store_vec3(tx, c1 & wp.static(_MASK), x2, ok and arity >= 3)
                        _store_vec3(tx, (c1 >> wp.static(INDEX_BITS)) & wp.static(_MASK), x3, ok and arity >= 4)
                wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)  # the barrier: the next row reads
            if wp.static(flags.converge):  # the block's residual, written alike by every lane (each reads its own)
                p.residual[f] = wp.tile_max(wp.tile(worst))[0]

        return constraints

    @wp.func
    def contact(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
                slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX, tw: TileW,
                tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
        n = s.pos.shape[0]
        zf = m.z_floor[f]
        for r in range(0, n, bd):  # board contact after each sweep
            q_ = r + lane
            ok = q_ < n
            x = wp.vec3(0.0)
            if ok:
                x = _contact(tx[q_], tq[q_], zf, m.bounds, p.friction)
            _store_vec3(tx, q_, x, ok)
        wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)  # the barrier

    @wp.func
    def sleep(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
              slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX, tw: TileW,
              tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
        # every lane reads the state and the count before the reduction's barrier, after which
        # lane 0 writes them (a lane reading the count lane 0 had written would decide apart)
        state = s.active[f]
        rest = s.rest_frames[f]
        n = s.pos.shape[0]
        m2 = float(0.0)
        for r in range(0, n, bd):
            q_ = r + lane
            if q_ < n:
                m2 = wp.max(m2, wp.length_sq(tx[q_] - tq[q_]))
        moved = wp.tile_max(wp.tile(m2))  # the block's largest move
        if state == AWAKE:
            new_state, count = settle(state, rest, moved[0] < p.sleep_move2, p.sleep_frames)
            if lane == 0:
                s.rest_frames[f] = count
                if new_state == ASLEEP:
                    s.active[f] = ASLEEP
            if new_state == ASLEEP:  # at rest: its previous positions are its positions
                for r in range(0, n, bd):
                    q_ = r + lane
                    if q_ < n:
                        _store_vec3(tq, q_, tx[q_], True)  # a thread's own particles: no barrier

    @wp.func
    def long_range(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
                   slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX, tw: TileW,
                   tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
        # constraints.attacher's: a thread's own particles, the anchors read from the tile (they are
        # held, and no thread moves them), then the barrier
        if c.attach[0, f] >= 0:  # the same in every lane: the block branches together
            n = s.pos.shape[0]
            nx = m.nx
            dx = m.cell[0, f]
            dy = m.cell[1, f]
            sigma = float(0.0)
            if wp.static(flags.paper_attach):
                worst = float(0.0)
                for k in range(MAX_ATTACH):
                    a = c.attach[k, f]
                    for j in range(k + 1, MAX_ATTACH):
                        b = c.attach[j, f]
                        worst = _pair_slack(tx[wp.max(a, 0)], tx[wp.max(b, 0)], a, b, nx, dx, dy, worst)
                sigma = float(ATTACH_SLACK) * worst
            for r in range(0, n, bd):
                q_ = r + lane
                ok = q_ < n
                x = wp.vec3(0.0)
                if ok:
                    x = tx[q_]
                    if tw[q_] > 0.0:
                        for k in range(MAX_ATTACH):
                            a = c.attach[k, f]
                            if a >= 0:
                                rest = _grid_distance(q_, a, nx, dx, dy)
                                if wp.static(flags.paper_attach):
                                    rest = rest * (1.0 + sigma)
                                x = wp.static(_attach_value)(x, tq[q_], tx[a], tq[a], rest)
                _store_vec3(tx, q_, x, ok)  # a thread's own particles
            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)  # the barrier

    (stiffness_h2, descent_direction, descent_terms, descent_motion, descent_step, descent_move, relax, mass_terms,
     crease_load) = bending_funcs(wp.float32)

    def linear_value(groups, curvature: bool):
        """``value(c, p, src, off, tr) -> vec3`` of linear constraint ``c`` (a row of
        ``p.bend_lin``), C of the vectors in tile ``src`` from ``off`` on, ``tr`` its rest row's h^2 k
        (the kernel's load puts it in place of the rest value): h^2 k C (its force's share, times
        b_a at particle a), or with ``curvature`` its terms of z.(h^2 K) z; the branch of its
        family among ``groups`` (:func:`linear_rows`), by its rest row."""
        k, lo, hi, _ = groups[0]
        arity, b = families[k][1], families[k][5]
        combine = linear_combination(b, wp.float32)
        last = len(groups) == 1
        others = None if last else linear_value(groups[1:], curvature)

        @wp.func
        def value(c: int, p: StepParams, src: Any, off: int, tr: TileR):
            c0 = p.bend_lin[c, 0]
            row = c0 >> wp.static(2 * INDEX_BITS)
            acc = wp.vec3(0.0)
            if row >= wp.static(lo) and row < wp.static(hi):
                c1 = p.bend_lin[c, 1]
                x0 = src[off + (c0 & wp.static(_MASK))]
                x1 = src[off + ((c0 >> wp.static(INDEX_BITS)) & wp.static(_MASK))]
                if wp.static(arity == 2):
                    cv = wp.static(combine)(x0, x1)
                if wp.static(arity == 3):
                    cv = wp.static(combine)(x0, x1, src[off + (c1 & wp.static(_MASK))])
                if wp.static(arity == 4):
                    cv = wp.static(combine)(x0, x1, src[off + (c1 & wp.static(_MASK))],
                                            src[off + ((c1 >> wp.static(INDEX_BITS)) & wp.static(_MASK))])
                if wp.static(curvature):
                    acc = descent_terms(cv, tr[row])
                else:
                    acc = cv * tr[row]
            else:
                if wp.static(not last):
                    acc = wp.static(others)(c, p, src, off, tr)
            return acc

        return value

    if linear:
        force_of, curv_term = linear_value(linear, False), linear_value(linear, True)

        @wp.func
        def forces(lane: int, bd: int, p: StepParams, tx: TileX, tr: TileR, tk: TileK):
            """Each linear constraint's h^2 k C of the positions in ``tx``, into ``tk`` (a lane's own
            constraints; the caller's barrier follows)."""
            for r in range(0, wp.static(n_lin), bd):
                c = r + lane
                ok = c < wp.static(n_lin)
                g = wp.vec3(0.0)
                if ok:
                    g = force_of(c, p, tx, 0, tr)
                _store_vec3(tk, c, g, ok)

        @wp.func
        def gathered(q_: int, p: StepParams, tk: TileK):
            """A particle's h^2 (K x)_i: its constraints' h^2 k C (in ``tk``) times its b_a, in order."""
            y = wp.vec3(0.0)
            for j in range(p.bend_inc.shape[1]):
                e = p.bend_inc[q_, j]
                if e >= 0:
                    y = y + tk[e & 0xFFFF] * p.bend_coef[q_, j][0]
            return y

        @wp.func
        def bending_load(f: int, lane: int, bd: int, m: GroupModel, p: StepParams, tr: TileR, tg: TileG):
            """At the kernel's load: each linear rest row's h^2 k = 1 / (rest alpha) in place of its
            rest value (only the bending stage reads those rows), then (after a barrier) each
            particle's h^2 K_ii, fixed over the frame, into ``tg``; the caller's barrier follows."""
            for r in range(0, wp.static(rest_rows), bd):
                k = r + lane
                ok = k < wp.static(rest_rows)
                kh2 = float(0.0)
                if ok:
                    ok = wp.static(linear_spans)(k)
                    if ok:
                        kh2 = stiffness_h2(m.rest[k, f], p.alpha[k])
                _store_float(tr, k, kh2, ok)
            wp.tile_scatter_masked(tr, 0, 0.0, False)  # the barrier
            n = m.nx * m.ny
            for r in range(0, n, bd):
                q_ = r + lane
                ok = q_ < n
                dg = float(0.0)
                if ok:
                    for j in range(p.bend_inc.shape[1]):
                        e = p.bend_inc[q_, j]
                        if e >= 0:
                            row = p.bend_lin[e & 0xFFFF, 0] >> wp.static(2 * INDEX_BITS)
                            dg = dg + tr[row] * p.bend_coef[q_, j][1]
                _store_float(tg, q_, dg, ok)

        @wp.func
        def bending(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
                    slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX, tw: TileW,
                    tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
            # step.bending_stage's, a thread's own particles (and linear constraints) at a time; the
            # scratch in shared tiles: x_t in tb[0, n_pad), z and the relaxed positions in
            # tb[n_pad, 2 n_pad), h^2 K_ii in tg[0, n_pad) (bending_load's), the partial sums after
            # them, each constraint's h^2 k C in tk
            n = s.pos.shape[0]
            creased = False
            if wp.static(flags.creases):
                creased = s.creased[f] != 0
            for r in range(0, n, bd):  # 1. the prediction kept; the iteration starts without the load
                q_ = r + lane
                ok = q_ < n
                x = wp.vec3(0.0)
                xt = wp.vec3(0.0)
                if ok:
                    x = tx[q_]
                    xt = x
                    if wp.static(flags.creases):
                        if creased:
                            xt = x + crease_load(tw[q_], s.crease_force[q_, f], p.h)
                    x = wp.where(tw[q_] > 0.0, x - p.accel_h2, x)
                _store_vec3(tb, q_, xt, ok)
                _store_vec3(tx, q_, x, ok)
            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)  # the barrier
            forces(lane, bd, p, tx, tr, tk)
            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)
            for r in range(0, n, bd):  # 2. steepest descent: z
                q_ = r + lane
                ok = q_ < n
                z = wp.vec3(0.0)
                if ok:
                    load = p.accel_h2
                    if wp.static(flags.creases):
                        if creased:
                            load = load + crease_load(tw[q_], s.crease_force[q_, f], p.h)
                    z, _t = descent_direction(tw[q_], gathered(q_, p, tk), load)
                _store_vec3(tb, wp.static(n_pad) + q_, z, ok)
            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)
            for w in range(lane, wp.static(SUM_LANES), bd):  # the partial sums (bending.SUM_LANES), a lane's own
                num = wp.vec3(0.0)
                motion = float(0.0)
                for q_ in range(w, n, wp.static(SUM_LANES)):
                    num = num + mass_terms(tb[wp.static(n_pad) + q_], tw[q_])
                    motion = motion + descent_motion(tx[q_] - tq[q_], tw[q_])
                cv = wp.vec3(0.0)
                for k in range(w, wp.static(n_lin), wp.static(SUM_LANES)):
                    cv = cv + curv_term(k, p, tb, wp.static(n_pad), tr)
                _store_vec3(tb, wp.static(2 * n_pad) + w, num, True)
                _store_vec3(tb, wp.static(2 * n_pad + SUM_LANES) + w, cv, True)
                _store_float(tg, wp.static(n_pad) + w, motion, True)
            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)
            num = wp.vec3(0.0)  # every lane adds them in order, alike
            curv = wp.vec3(0.0)
            motion = float(0.0)
            for w in range(wp.static(SUM_LANES)):
                num = num + tb[wp.static(2 * n_pad) + w]
                curv = curv + tb[wp.static(2 * n_pad + SUM_LANES) + w]
                motion = motion + tg[wp.static(n_pad) + w]
            each, alen, blend = descent_step(num, curv, motion)
            for r in range(0, n, bd):
                q_ = r + lane
                ok = q_ < n
                x = wp.vec3(0.0)
                if ok:
                    x = descent_move(tx[q_], tb[wp.static(n_pad) + q_], each, alen, blend)
                _store_vec3(tx, q_, x, ok)
            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)
            forces(lane, bd, p, tx, tr, tk)  # 3. a damped Jacobi sweep, from every position before it
            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)
            for r in range(0, n, bd):
                q_ = r + lane
                ok = q_ < n
                x = wp.vec3(0.0)
                if ok:
                    x = relax(tx[q_], tb[q_], tw[q_], gathered(q_, p, tk), tg[q_], float(BEND_OMEGA))
                _store_vec3(tb, wp.static(n_pad) + q_, x, ok)
            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)
            for r in range(0, n, bd):
                q_ = r + lane
                ok = q_ < n
                x = wp.vec3(0.0)
                if ok:
                    x = tb[wp.static(n_pad) + q_]
                _store_vec3(tx, q_, x, ok)
            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)
    if flags.contacts:
        _particle, _triangle, _edge = contact_bodies(wp.float32, (GroupModel, GroupState, GroupControl, StepParams))

        @wp.func
        def paper_contact(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
                          slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX,
                          tw: TileW, tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
            # the generic design's stage (paper_contact.contact_bodies) on the flier in memory, in
            # its order and so with its bits: the particles a lane each where the flier has no
            # candidate of its own paper (c.self_cand: each then moves itself alone), else lane 0
            # over them in order; then, where any has candidates (c.face_cand), the triangles and
            # edges in the dependency rows of contact_table (p.contact_rows), or lane 0 over them in
            # order where an edge's candidate of its own paper moves other particles. The previous
            # positions in memory are the substep's start (the split substep stores them).
            g = c.gid[f]
            if g >= 0:  # the same in every lane: the block branches together
                if c.near[g] != 0:
                    n = s.pos.shape[0]
                    base = c.vstart[g]
                    own = c.self_cand[g]  # a candidate of its own paper: its contacts move its other particles
                    for r in range(0, n, bd):
                        q_ = r + lane
                        if q_ < n:
                            s.pos[q_, f] = tx[q_]
                    wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)  # the barrier: memory is the flier's
                    if own == 0:
                        for r in range(0, n, bd):
                            q_ = r + lane
                            if q_ < n:
                                if c.cand[base + q_, 0] >= 0:
                                    _particle(f, q_, g, m, s, c, p)
                    elif lane == 0:
                        for q_ in range(n):
                            if c.cand[base + q_, 0] >= 0:
                                _particle(f, q_, g, m, s, c, p)
                    wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)
                    t0 = c.tstart[g]
                    nt = c.tstart[g + 1] - t0
                    e0 = c.estart[g]
                    ne = c.estart[g + 1] - e0
                    if c.face_cand[g] != 0:  # its triangles and edges with candidates
                        if own == 0:  # in the rows of contact_table
                            lanes = p.contact_rows.shape[1]
                            for row in range(p.contact_rows.shape[0]):
                                for l in range(lane, lanes, bd):
                                    i = p.contact_rows[row, l]
                                    if i >= 0:
                                        if i < nt:
                                            if c.rcand[t0 + i, 0] >= 0:
                                                _triangle(f, t0 + i, g, m, s, c, p)
                                        elif c.ecand[e0 + i - nt, 0] >= 0:
                                            _edge(f, e0 + i - nt, g, m, s, c, p)
                                wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)
                        else:
                            if lane == 0:  # an edge's candidate of its own paper moves that edge too
                                for i in range(nt):
                                    if c.rcand[t0 + i, 0] >= 0:
                                        _triangle(f, t0 + i, g, m, s, c, p)
                                for i in range(ne):
                                    if c.ecand[e0 + i, 0] >= 0:
                                        _edge(f, e0 + i, g, m, s, c, p)
                            wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)
                    for r in range(0, n, bd):
                        q_ = r + lane
                        ok = q_ < n
                        x = wp.vec3(0.0)
                        if ok:
                            x = s.pos[q_, f]
                        _store_vec3(tx, q_, x, ok)
                    wp.tile_scatter_masked(tx, 0, wp.vec3(0.0), False)

    impl = {"verlet": verlet, "frame_impact": frame_impact, "reset_multipliers": reset_multipliers,
            "constraints": constraints_stage(False), "constraints_now": constraints_stage(True), "long_range": long_range,
            "board_contact": contact, "sleep": sleep}
    if linear:  # staged only with linear families (StepFlags.primal)
        impl["bending"] = bending
    if flags.contacts:
        impl["paper_contact"] = paper_contact

    def sequence(funcs):
        if not funcs:
            @wp.func
            def nothing(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
                        slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX,
                        tw: TileW, tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
                pass

            return nothing
        if len(funcs) == 1:
            return funcs[0]
        head, tail = funcs[0], sequence(funcs[1:])

        @wp.func
        def both(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
                 slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX, tw: TileW,
                 tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK):
            wp.static(head)(f, lane, bd, m, s, c, p, slots0, slots1, tx, tq, tw, tr, tl, tc, tb, tg, tk)
            wp.static(tail)(f, lane, bd, m, s, c, p, slots0, slots1, tx, tq, tw, tr, tl, tc, tb, tg, tk)

        return both

    # the frame's start (the air's impulse) is its own launch before this kernel (solver.py)
    substep, sweep, end = (sequence([impl[name] for name in stages(section, flags)])
                           for section in (SUBSTEP, SWEEP, FRAME_END))
    later = sweeps_on(flags, any(fam[4] for fam in families))
    sweep_on = sequence([impl[name] for name in stages(SWEEP, flags, later=True)])

    @wp.func
    def load_flier(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, p: StepParams, tx: TileX, tq: TileX,
                   tw: TileW, tr: TileR, tc: TileC, tg: TileG, bend: bool):
        """The flier into its tiles: rest data, positions, previous positions, inverse masses (and
        the carries); with ``bend``, the bending stage's load (bending_load). Ends with a barrier."""
        n = s.pos.shape[0]
        for r in range(0, wp.static(rest_rows), bd):  # rest data (the load's barrier covers it)
            k = r + lane
            ok = k < wp.static(rest_rows)
            length = float(0.0)
            if ok:
                length = m.rest[k, f]
            _store_float(tr, k, length, ok)
        for r in range(0, n, bd):
            q_ = r + lane
            ok = q_ < n
            x = wp.vec3(0.0)
            q = wp.vec3(0.0)
            w = float(0.0)
            if ok:
                x = s.pos[q_, f]
                q = s.prev[q_, f]
                w = m.inv_mass[q_, f]
            _store_vec3(tx, q_, x, ok)
            _store_vec3(tq, q_, q, ok)
            _store_float(tw, q_, w, ok)
            if wp.static(carried):
                kept = wp.vec3(0.0)
                if ok:
                    kept = s.carry[q_, f]
                _store_vec3(tc, q_, kept, ok)
        wp.tile_scatter_masked(tw, 0, 0.0, False)  # the barrier
        if wp.static(bool(linear)):
            if bend:
                bending_load(f, lane, bd, m, p, tr, tg)
                wp.tile_scatter_masked(tw, 0, 0.0, False)

    @wp.func
    def store_flier(f: int, lane: int, bd: int, s: GroupState, tx: TileX, tq: TileX, tc: TileC, prev: bool):
        """A thread's own particles back to memory: positions (with ``prev``, previous positions
        and carries too)."""
        n = s.pos.shape[0]
        for r in range(0, n, bd):
            q_ = r + lane
            if q_ < n:
                s.pos[q_, f] = tx[q_]
                if prev:
                    s.prev[q_, f] = tq[q_]
                    if wp.static(carried):
                        s.carry[q_, f] = tc[q_]

    @wp.func
    def stepping(s: GroupState, f: int) -> bool:
        state = s.active[f]
        return state == AWAKE or state == HELD

    @wp.func
    def one_sweep(f: int, lane: int, bd: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams,
                  slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), tx: TileX, tq: TileX, tw: TileW,
                  tr: TileR, tl: TileL, tc: TileC, tb: TileB, tg: TileG, tk: TileK, now: bool):
        if wp.static(later):
            if now:
                wp.static(sweep_on)(f, lane, bd, m, s, c, p, slots0, slots1, tx, tq, tw, tr, tl, tc, tb, tg, tk)
            else:
                wp.static(sweep)(f, lane, bd, m, s, c, p, slots0, slots1, tx, tq, tw, tr, tl, tc, tb, tg, tk)
        else:
            wp.static(sweep)(f, lane, bd, m, s, c, p, slots0, slots1, tx, tq, tw, tr, tl, tc, tb, tg, tk)

    def block_kernel(kind: str):
        """The kernel of ``kind``: "frame" (the whole frame: the flier loaded once, every substep
        and sweep in the block, stored once) or, for the frame cut at its sweeps (step.sweep_kernels'
        launches, each loading its fliers and storing them, a flier's state between sweeps in
        p.turn and p.turn_last as the generic design keeps it), "substep", "sweep" (sweep ``it``
        of the substep) or "end"."""

        def kernel(slots0: wp.array2d(dtype=int), slots1: wp.array2d(dtype=int), m: GroupModel, s: GroupState,
                   c: GroupControl, p: StepParams, it: int):
            f, lane = wp.tid()
            if not stepping(s, f):  # an empty slot, or asleep: the whole block leaves together
                return
            t = wp.vec2i(0, 0)
            now = bool(False)  # frame.py: the later sweeps' directions
            last = float(1.0e30)
            if wp.static(kind == "sweep"):
                t = p.turn[f]
                if t[0] != 0:  # this substep's sweeps are done
                    return
                now = t[1] != 0
                last = p.turn_last[f]  # read by every lane before the sweep's barriers, written after them by lane 0
            state = s.active[f]
            bd = wp.block_dim()  # the slots' width on CUDA (one thread per slot), 1 on the CPU
            tx = wp.tile_zeros(shape=n_pad, dtype=wp.vec3, storage="shared")
            tq = wp.tile_zeros(shape=n_pad, dtype=wp.vec3, storage="shared")
            tw = wp.tile_zeros(shape=n_pad, dtype=float, storage="shared")
            tr = wp.tile_zeros(shape=r_pad, dtype=float, storage="shared")
            tl = wp.tile_zeros(shape=l_pad, dtype=float, storage="shared")
            tc = wp.tile_zeros(shape=c_pad, dtype=wp.vec3, storage="shared")
            tb = wp.tile_zeros(shape=b_pad, dtype=wp.vec3, storage="shared")
            tg = wp.tile_zeros(shape=g_pad, dtype=float, storage="shared")
            tk = wp.tile_zeros(shape=k_pad, dtype=wp.vec3, storage="shared")
            load_flier(f, lane, bd, m, s, p, tx, tq, tw, tr, tc, tg, wp.static(kind in ("frame", "substep")))
            if wp.static(kind == "frame"):
                for _sub in range(p.substeps):
                    wp.static(substep)(f, lane, bd, m, s, c, p, slots0, slots1, tx, tq, tw, tr, tl, tc, tb, tg, tk)
                    now = bool(False)
                    last = float(1.0e30)
                    for k in range(p.sweeps_max):
                        one_sweep(f, lane, bd, m, s, c, p, slots0, slots1, tx, tq, tw, tr, tl, tc, tb, tg, tk, now)
                        if wp.static(flags.converge):  # the same value in every lane: the block leaves together
                            res = p.residual[f]
                            if sweeps_done(k, p.iterations, p.sweeps_tight, state == AWAKE, res, p.tol2, p.tol2_loose):
                                break
                            if wp.static(later):
                                now = sweeps_turn(now, k, p.iterations, res, last)
                                last = res
            if wp.static(kind == "substep"):
                wp.static(substep)(f, lane, bd, m, s, c, p, slots0, slots1, tx, tq, tw, tr, tl, tc, tb, tg, tk)
                if lane == 0:
                    p.turn[f] = wp.vec2i(0, 0)
                    p.turn_last[f] = 1.0e30
            if wp.static(kind == "sweep"):
                one_sweep(f, lane, bd, m, s, c, p, slots0, slots1, tx, tq, tw, tr, tl, tc, tb, tg, tk, now)
                if wp.static(flags.converge):
                    res = p.residual[f]
                    if sweeps_done(it, p.iterations, p.sweeps_tight, state == AWAKE, res, p.tol2, p.tol2_loose):
                        t[0] = 1
                    elif wp.static(later):
                        now = sweeps_turn(now, it, p.iterations, res, last)
                        if lane == 0:
                            p.turn_last[f] = res
                        t[1] = wp.where(now, 1, 0)
                    if lane == 0:
                        p.turn[f] = t
            if wp.static(kind in ("frame", "end")):
                wp.static(end)(f, lane, bd, m, s, c, p, slots0, slots1, tx, tq, tw, tr, tl, tc, tb, tg, tk)
            store_flier(f, lane, bd, s, tx, tq, tc, wp.static(kind != "sweep"))

        kernel.__name__ = kernel.__qualname__ = "step_fliers_tiled" if kind == "frame" else f"{kind}_fliers_tiled"
        return wp.kernel(kernel, module="unique", enable_backward=False, cuda_max_registers=MAX_REGISTERS)

    if not split:
        return block_kernel("frame")
    return block_kernel("substep"), block_kernel("sweep"), block_kernel("end")


def contact_table(topo, lanes: int, device) -> wp.array:
    """The tiled contact sweep's order over a flier's triangles, then its edges (an item ``i``:
    triangle ``i`` of ``topo.triangles``, or edge ``i - len(triangles)`` of ``topo.edges``, the
    collider's order): rows of at most ``lanes`` items (-1 pads), each item in the row after the
    last one before it that shares a particle (model.dependency_levels), so that the rows in turn,
    each in parallel, are the generic design's loop over the items in order, bit for bit. A
    triangle's contacts move its three particles, an edge's its two (and, with a candidate edge of
    its own flier, that one's: the kernel runs such a flier's items in order on one lane)."""
    from ..model import dependency_levels

    items = [list(t) for t in np.asarray(topo.triangles).tolist()] + [list(e) for e in np.asarray(topo.edges).tolist()]
    levels = dependency_levels(items, topo.n)
    rows = []
    for level in range(int(levels.max()) + 1 if len(items) else 0):
        members = np.flatnonzero(levels == level)
        rows += [members[k:k + lanes] for k in range(0, len(members), lanes)]
    table = np.full((max(len(rows), 1), lanes), -1, dtype=np.int32)
    for r, members in enumerate(rows):
        table[r, :len(members)] = members
    return wp.array(table, dtype=int, device=device)


def supports(nx: int, ny: int, config, carried: bool = False, families=None) -> bool:
    """Whether a group of ``nx * ny`` fliers under ``config`` (with ``families``, the paper's when
    None) can use the tiled kernel (the wind's impulse, when there is wind, is a
    thread-per-particle launch before it); ``carried``: with the compensated Verlet step's tile of
    carries as well."""
    if not (nx * ny <= MAX_PARTICLES and config.precision == "float32" and config.order != "jacobi"):
        return False
    from ..families import families_for
    from ..model import topology

    families = families_for(config) if families is None else families
    xpbd = any(f.keeps_multiplier for f in families)
    if xpbd or carried:  # the multipliers' and carries' tiles beside the flier's (positions,
        # previous ones, masses), the bending stage's scratch and the block's two reductions, a lane each
        topo = topology(nx, ny, tuple(families), config.solver == "colored")
        lam = 4 * lam_capacity(topo) if xpbd else 0
        bend = 28 * (padded(nx * ny) + SUM_LANES) if any(f.linear for f in families) else 0
        return padded(nx * ny) * (40 if carried else 28) + lam + bend + 20 * topo.lanes + 64 <= SHARED_BYTES
    return True
