# Collisions of paper with paper (itself and other fliers), after Bridson, Fedkiw and Anderson
# (2002): the fail-safe behind the sweeps' contacts (paper_contact.py), for what they leave, after
# each substep of a frame with contacts and after the step (warpboard/collisions.py).
#   1. proximity: a particle closer than the gap to a triangle it is not part of is pushed back
#      to the gap, on the side it was on at the start of the motion (so the stacking order holds);
#   2. continuous check of the straight-line motion since the substep's (or the frame's) start,
#      vertex-face and edge-edge (the cubic of coplanarity in float64, each root tested for
#      contact): a pair collides where its motion passes through an odd number of times (a chord
#      that dips through and back out stands for sweeps that kept the two apart), and the end is
#      checked as a state too (an edge through a triangle);
#   3. response: the colliding pairs join impact zones (with those of earlier rounds) that move
#      rigidly from the start, their momentum and angular momentum kept (Bridson et al. 2002,
#      sec. 7.4; Harmon et al. 2008); a zone whose pinned and held particles move apart goes back
#      to its start; 2-3 repeat until no collision is left, and in the end whole fliers in contact
#      go back to where they started (the last resort);
#   4. repair: once nothing collides, Jacobi passes over the stretch pairs take the paper around
#      the zones back toward its lengths, the zones, the particles sent back and the pins held
#      still (repair_accumulate), and 2-3 run again over the repaired motion. The zones' rigid
#      motions tore the paper at their borders, where their neighbours kept the sweeps' motion
#      (the demo with collisions: 34.4 % worst stretch before, CPU, 2026-12-21).
#   The start is free of crossings and only motions without collision are kept, so the end is
#   too: paper never passes through paper. Why zones from the first round and a check per
#   substep: particles stopped short of their contacts one by one, over a frame's motion, tore
#   the paper they left behind, and held it torn (a loose sheet pulled out of a stack of three:
#   1336 % worst stretch; now 3.85 %, against 1.56 % without collisions, CPU, 2026-12-21).
# Broad phase: a box per flier (start and end of the frame); only fliers whose boxes overlap
# another moving flier's, or that are folded (a triangle facing away from the viewer or edge
# on), take part, and a BVH over triangles' swept boxes finds the candidate pairs.
import functools

import warp as wp

from .sleep import ASLEEP, AWAKE, HELD

wp.set_module_options({"enable_backward": False})

FOLDED_NZ = 0.3  # a flier with a triangle whose unit normal's z is under this can fold onto itself
ROOT_ITERS = 50  # bisection steps per root of the coplanarity cubic (float64)
BARY_TOL = 1e-6  # barycentric slack of a vertex-face contact
EDGE_TOL = 1e-7  # m: distance at which coplanar edges count as touching


@wp.func
def differ(a: wp.vec3d, b: wp.vec3d) -> bool:
    return a[0] != b[0] or a[1] != b[1] or a[2] != b[2]


# ------------------------------------------------------------------------ gather / scatter
@functools.cache
def transfer_kernels(scalar):
    """Kernels copying a group's particles (``pos[p, slot]`` of ``scalar`` precision) to and from
    the collision arrays (float64, flier-major: vertex ``base + i * n + p`` for the i-th slot):
    ``(gather, scatter, gather_motion)``."""
    vec3 = wp.types.vector(3, scalar)

    @wp.kernel
    def gather(pos: wp.array2d(dtype=vec3), inv_mass: wp.array2d(dtype=scalar), slots: wp.array(dtype=int),
               pick: wp.array(dtype=int), base: int, with_w: int, x: wp.array(dtype=wp.vec3d),
               w: wp.array(dtype=wp.float64)):
        """The particles of the group's fliers ``pick`` (indices i into ``slots``)."""
        p, j = wp.tid()
        i = pick[j]
        v = base + i * pos.shape[0] + p
        x[v] = wp.vec3d(pos[p, slots[i]])
        if with_w != 0:  # inverse masses change only between frames: read once, with the end positions
            w[v] = wp.float64(inv_mass[p, slots[i]])

    @wp.kernel
    def scatter(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), stopped: wp.array(dtype=int),
                zoned: wp.array(dtype=int), changed: wp.array(dtype=int), slots: wp.array(dtype=int), base: int,
                substeps: int, pos: wp.array2d(dtype=vec3), prev: wp.array2d(dtype=vec3)):
        p, i = wp.tid()
        v = base + i * pos.shape[0] + p
        f = slots[i]
        if zoned[v] != 0:  # moved with its impact zone: it goes on at the zone's velocity
            prev[p, f] = vec3(x1[v] - (x1[v] - x0[v]) / wp.float64(substeps))
        elif stopped[v] != 0:  # sent back to where it started: it starts again at rest
            prev[p, f] = vec3(x1[v])
        if changed[v] != 0:
            pos[p, f] = vec3(x1[v])

    @wp.kernel
    def gather_motion(pos: wp.array2d(dtype=vec3), prev: wp.array2d(dtype=vec3), inv_mass: wp.array2d(dtype=scalar),
                      slots: wp.array(dtype=int), base: int, inv_h: wp.float64, vel: wp.array(dtype=wp.vec3d),
                      w: wp.array(dtype=wp.float64)):
        """Velocities over the last substep (``inv_h``: 1 / its length) and inverse masses of a
        group's particles at the frame's start."""
        p, i = wp.tid()
        v = base + i * pos.shape[0] + p
        f = slots[i]
        vel[v] = (wp.vec3d(pos[p, f]) - wp.vec3d(prev[p, f])) * inv_h
        w[v] = wp.float64(inv_mass[p, f])

    return gather, scatter, gather_motion


# ------------------------------------------------------------------------ broad phase
@wp.kernel
def flier_boxes(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), start: wp.array(dtype=int),
                gap: float, lower: wp.array(dtype=wp.vec3), upper: wp.array(dtype=wp.vec3),
                moving: wp.array(dtype=int)):
    """Per flier: the box of its particles at the start and end of the frame (grown by the gap)
    and whether any particle moved."""
    f = wp.tid()
    lo = wp.vec3(1.0e30, 1.0e30, 1.0e30)
    hi = wp.vec3(-1.0e30, -1.0e30, -1.0e30)
    m = int(0)
    for v in range(start[f], start[f + 1]):
        a = wp.vec3(x0[v])
        b = wp.vec3(x1[v])
        lo = wp.min(lo, wp.min(a, b))
        hi = wp.max(hi, wp.max(a, b))
        if differ(x0[v], x1[v]):
            m = 1
    g = wp.vec3(gap, gap, gap)
    lower[f] = lo - g
    upper[f] = hi + g
    moving[f] = m


@wp.func
def facing_away(x: wp.array(dtype=wp.vec3d), i: wp.vec3i) -> bool:
    n = wp.cross(x[i[1]] - x[i[0]], x[i[2]] - x[i[0]])
    return n[2] < wp.float64(FOLDED_NZ) * wp.length(n)


@wp.kernel
def flag_folded(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), tris: wp.array(dtype=wp.vec3i),
                tri_flier: wp.array(dtype=int), folded: wp.array(dtype=int)):
    """A flier with a triangle facing away from the viewer or edge-on (start or end) can fold onto itself."""
    t = wp.tid()
    if facing_away(x0, tris[t]) or facing_away(x1, tris[t]):
        folded[tri_flier[t]] = 1


@wp.kernel
def flag_active(bvh: wp.uint64, lower: wp.array(dtype=wp.vec3), upper: wp.array(dtype=wp.vec3),
                moving: wp.array(dtype=int), folded: wp.array(dtype=int), active: wp.array(dtype=int)):
    """A flier takes part if it is folded and moving, or its box overlaps another flier's and one
    of the two moves. Separated fliers, and fliers resting together, cost nothing more."""
    f = wp.tid()
    a = int(0)
    if folded[f] != 0 and moving[f] != 0:
        a = 1
    else:
        q = wp.bvh_query_aabb(bvh, lower[f], upper[f])
        j = int(0)
        while wp.bvh_query_next(q, j):
            if j != f and (moving[f] != 0 or moving[j] != 0):
                a = 1
    active[f] = a


@wp.kernel
def triangle_boxes(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), tris: wp.array(dtype=wp.vec3i),
                   tri_ids: wp.array(dtype=int), gap: float, lower: wp.array(dtype=wp.vec3),
                   upper: wp.array(dtype=wp.vec3)):
    """Swept box over the frame of each triangle of the active fliers (``tri_ids``), grown by the gap."""
    j = wp.tid()
    i = tris[tri_ids[j]]
    lo = wp.vec3(1.0e30, 1.0e30, 1.0e30)
    hi = wp.vec3(-1.0e30, -1.0e30, -1.0e30)
    for k in range(3):
        a = wp.vec3(x0[i[k]])
        b = wp.vec3(x1[i[k]])
        lo = wp.min(lo, wp.min(a, b))
        hi = wp.max(hi, wp.max(a, b))
    g = wp.vec3(gap, gap, gap) * 1.001 + wp.vec3(1.0e-6, 1.0e-6, 1.0e-6)  # float32 boxes of float64 points
    lower[j] = lo - g
    upper[j] = hi + g


@wp.func
def skip_pair(fa: int, fb: int, folded: wp.array(dtype=int)) -> bool:
    """Within one flier, only folded fliers are tested (a flat-ish sheet cannot meet itself)."""
    return fa == fb and folded[fa] == 0


@wp.func
def barycentric(r: wp.vec3d, e1: wp.vec3d, e2: wp.vec3d) -> wp.vec3d:
    """Barycentric coordinates of ``a + r`` (``r`` in the plane of triangle (a, a + e1, a + e2)),
    or (-1, -1, -1) for a degenerate triangle."""
    d11 = wp.dot(e1, e1)
    d12 = wp.dot(e1, e2)
    d22 = wp.dot(e2, e2)
    den = d11 * d22 - d12 * d12
    if den <= wp.float64(0.0):
        return wp.vec3d(-1.0, -1.0, -1.0)
    r1 = wp.dot(r, e1)
    r2 = wp.dot(r, e2)
    u = (d22 * r1 - d12 * r2) / den
    s = (d11 * r2 - d12 * r1) / den
    return wp.vec3d(wp.float64(1.0) - u - s, u, s)


@wp.func
def inside_triangle(r: wp.vec3d, e1: wp.vec3d, e2: wp.vec3d, tol: wp.float64) -> bool:
    """Whether ``a + r`` lies within ``tol`` (barycentric) of triangle (a, a + e1, a + e2), ``r``
    in its plane."""
    w = barycentric(r, e1, e2)
    return w[1] >= -tol and w[2] >= -tol and w[1] + w[2] <= wp.float64(1.0) + tol


# ------------------------------------------------------------------------ proximity
@wp.kernel
def proximity_push(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), w: wp.array(dtype=wp.float64),
                   vert_ids: wp.array(dtype=int), vert_flier: wp.array(dtype=int), tris: wp.array(dtype=wp.vec3i),
                   tri_ids: wp.array(dtype=int), tri_flier: wp.array(dtype=int), folded: wp.array(dtype=int),
                   bvh: wp.uint64, gap: float, bounds: wp.vec3d, out: wp.array(dtype=wp.vec3d),
                   changed: wp.array(dtype=int),
                   touched: wp.array(dtype=int), counts: wp.array(dtype=int)):
    """Push a free particle to ``gap`` from the nearest triangle face it is closer than ``gap`` to,
    on the side it started the frame on (``out``: the pushed positions of ``vert_ids``)."""
    j = wp.tid()
    v = vert_ids[j]
    p = x1[v]
    out[j] = p
    f = vert_flier[v]
    if w[v] == wp.float64(0.0):
        return
    h = wp.float64(gap)
    pf = wp.vec3(p)
    g = wp.vec3(gap, gap, gap)
    q = wp.bvh_query_aabb(bvh, pf - g, pf + g)
    k = int(0)
    best = wp.float64(0.0)
    push = wp.vec3d(0.0, 0.0, 0.0)
    while wp.bvh_query_next(q, k):
        t = tri_ids[k]
        i = tris[t]
        if i[0] == v or i[1] == v or i[2] == v or skip_pair(f, tri_flier[t], folded):
            continue
        a = x1[i[0]]
        n1 = wp.cross(x1[i[1]] - a, x1[i[2]] - a)
        l1 = wp.length(n1)
        n0 = wp.cross(x0[i[1]] - x0[i[0]], x0[i[2]] - x0[i[0]])
        side = wp.dot(x0[v] - x0[i[0]], n0)
        if l1 == wp.float64(0.0) or side == wp.float64(0.0):
            continue
        n = n1 / l1
        if side < wp.float64(0.0):
            n = -n
        d = wp.dot(p - a, n)  # signed distance on the starting side
        if d >= h or d < -h:
            continue  # far, or crossed by more than the gap: left to the continuous check
        if not inside_triangle(p - d * n - a, x1[i[1]] - a, x1[i[2]] - a, wp.float64(0.0)):
            continue  # the foot of the perpendicular is outside: left to the continuous check
        if h - d > best:
            best = h - d
            push = n * (h - d)
    # a push (at most twice the gap) may lift paper but never below where it was, nor off the board
    moved = p + push
    top = wp.vec3d(moved[0], moved[1], wp.max(moved[2], wp.max(x0[v][2], p[2])))
    if best > wp.float64(0.0) and within(moved, x0[v], top, bounds):  # z in [lowest of start and end, up]
        out[j] = moved
        changed[v] = 1
        touched[f] = 1
        wp.atomic_add(counts, 0, 1)


@wp.func
def stored(x: wp.vec3d, single: int) -> wp.vec3d:
    """``x`` as the board will store it (rounded to float32 on float32 boards), so that the
    continuous check judges exactly the motion that is kept."""
    if single != 0:
        return wp.vec3d(wp.vec3f(x))
    return x


@wp.kernel
def write_pushed(vert_ids: wp.array(dtype=int), pushed: wp.array(dtype=wp.vec3d), single: int,
                 x1: wp.array(dtype=wp.vec3d)):
    j = wp.tid()
    x1[vert_ids[j]] = stored(pushed[j], single)


# ------------------------------------------------------------------------ continuous check
@wp.func
def cubic(c0: wp.float64, c1: wp.float64, c2: wp.float64, c3: wp.float64, t: wp.float64) -> wp.float64:
    return ((c3 * t + c2) * t + c1) * t + c0


@wp.func
def bisect(c0: wp.float64, c1: wp.float64, c2: wp.float64, c3: wp.float64, lo: wp.float64, hi: wp.float64) -> wp.float64:
    flo = cubic(c0, c1, c2, c3, lo)
    a = lo
    b = hi
    for _ in range(ROOT_ITERS):
        m = wp.float64(0.5) * (a + b)
        fm = cubic(c0, c1, c2, c3, m)
        if (fm < wp.float64(0.0)) == (flo < wp.float64(0.0)) and fm != wp.float64(0.0):
            a = m
            flo = fm
        else:
            b = m
    return wp.float64(0.5) * (a + b)


@wp.func
def coplanar_times(d: wp.vec3d, dd: wp.vec3d, e: wp.vec3d, de: wp.vec3d, g: wp.vec3d, dg: wp.vec3d) -> wp.vec3d:
    """Up to three times in [0, 1] at which (d + t dd) . ((e + t de) x (g + t dg)) = 0, ascending,
    padded with -1."""
    exg = wp.cross(e, g)
    mid = wp.cross(e, dg) + wp.cross(de, g)
    dexdg = wp.cross(de, dg)
    c0 = wp.dot(d, exg)
    c1 = wp.dot(dd, exg) + wp.dot(d, mid)
    c2 = wp.dot(dd, mid) + wp.dot(d, dexdg)
    c3 = wp.dot(dd, dexdg)
    # split [0, 1] at the derivative's roots so that each piece is monotone
    qa = wp.float64(3.0) * c3
    qb = wp.float64(2.0) * c2
    qc = c1
    s1 = wp.float64(2.0)
    s2 = wp.float64(2.0)
    if qa != wp.float64(0.0):
        disc = qb * qb - wp.float64(4.0) * qa * qc
        if disc >= wp.float64(0.0):
            sq = wp.sqrt(disc)
            r1 = (-qb - sq) / (wp.float64(2.0) * qa)
            r2 = (-qb + sq) / (wp.float64(2.0) * qa)
            s1 = wp.min(r1, r2)
            s2 = wp.max(r1, r2)
    elif qb != wp.float64(0.0):
        s1 = -qc / qb
    ts = wp.vec4d(wp.float64(0.0), s1, s2, wp.float64(1.0))
    out = wp.vec3d(-1.0, -1.0, -1.0)
    n = int(0)
    lo = wp.float64(0.0)
    for k in range(1, 4):
        hi = ts[k]
        if hi <= lo or hi > wp.float64(1.0):
            if k < 3:
                continue
            hi = wp.float64(1.0)
        flo = cubic(c0, c1, c2, c3, lo)
        fhi = cubic(c0, c1, c2, c3, hi)
        root = wp.float64(-1.0)
        if flo == wp.float64(0.0):
            root = lo
        elif fhi == wp.float64(0.0):
            root = hi
        elif (flo < wp.float64(0.0)) != (fhi < wp.float64(0.0)):
            root = bisect(c0, c1, c2, c3, lo, hi)
        if root >= wp.float64(0.0) and n < 3:
            out[n] = root
            n += 1
        lo = hi
        if lo >= wp.float64(1.0):
            break
    return out


@wp.func
def vertex_face_time(p0: wp.vec3d, p1: wp.vec3d, a0: wp.vec3d, a1: wp.vec3d, b0: wp.vec3d, b1: wp.vec3d,
                     c0: wp.vec3d, c1: wp.vec3d) -> wp.float64:
    """The first time in [0, 1] at which point p meets triangle abc while all move in straight
    lines over the frame, where it passes through the face an odd number of times, or -1. The
    straight lines stand for the substeps' paths, which the sweeps' contacts kept apart: a line
    that dips through the face and comes back out through it is a chord of a path that did not."""
    ts = coplanar_times(p0 - a0, (p1 - a1) - (p0 - a0), b0 - a0, (b1 - a1) - (b0 - a0), c0 - a0,
                        (c1 - a1) - (c0 - a0))
    first = wp.float64(-1.0)
    count = int(0)
    for k in range(3):
        t = ts[k]
        if t < wp.float64(0.0):
            continue
        a = a0 + t * (a1 - a0)
        if inside_triangle(p0 + t * (p1 - p0) - a, b0 + t * (b1 - b0) - a, c0 + t * (c1 - c0) - a,
                           wp.float64(BARY_TOL)):
            if count == 0:
                first = t
            count += 1
    if count % 2 == 1:
        return first
    return wp.float64(-1.0)


@wp.func
def segment_distance(p: wp.vec3d, q: wp.vec3d, r: wp.vec3d, s: wp.vec3d) -> wp.float64:
    """Distance between segments pq and rs."""
    uv = segment_closest(p, q, r, s)
    return wp.length((p + uv[0] * (q - p)) - (r + uv[1] * (s - r)))


@wp.func
def segment_closest(p: wp.vec3d, q: wp.vec3d, r: wp.vec3d, s: wp.vec3d) -> wp.vec2d:
    """Parameters (u on pq, v on rs) of the closest points of segments pq and rs (Ericson,
    Real-Time Collision Detection, 5.1.9)."""
    d1 = q - p
    d2 = s - r
    w = p - r
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    f = wp.dot(d2, w)
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    u = zero
    v = zero
    if a <= wp.float64(1.0e-30) and e <= wp.float64(1.0e-30):
        return wp.vec2d(0.0, 0.0)
    if a <= wp.float64(1.0e-30):
        v = wp.clamp(f / e, zero, one)
    else:
        c = wp.dot(d1, w)
        if e <= wp.float64(1.0e-30):
            u = wp.clamp(-c / a, zero, one)
        else:
            b = wp.dot(d1, d2)
            den = a * e - b * b
            if den > zero:
                u = wp.clamp((b * f - c * e) / den, zero, one)
            v = (b * u + f) / e
            if v < zero:
                v = zero
                u = wp.clamp(-c / a, zero, one)
            elif v > one:
                v = one
                u = wp.clamp((b - c) / a, zero, one)
    return wp.vec2d(u, v)


@wp.func
def edge_edge_time(p0: wp.vec3d, p1: wp.vec3d, q0: wp.vec3d, q1: wp.vec3d, r0: wp.vec3d, r1: wp.vec3d,
                   s0: wp.vec3d, s1: wp.vec3d) -> wp.float64:
    """The first time in [0, 1] at which edges pq and rs meet while their ends move in straight
    lines over the frame, where they meet an odd number of times (vertex_face_time), or -1."""
    ts = coplanar_times(r0 - p0, (r1 - p1) - (r0 - p0), q0 - p0, (q1 - p1) - (q0 - p0), s0 - r0,
                        (s1 - r1) - (s0 - r0))
    first = wp.float64(-1.0)
    count = int(0)
    for k in range(3):
        t = ts[k]
        if t < wp.float64(0.0):
            continue
        gap = segment_distance(p0 + t * (p1 - p0), q0 + t * (q1 - q0), r0 + t * (r1 - r0), s0 + t * (s1 - s0))
        if gap <= wp.float64(EDGE_TOL):
            if count == 0:
                first = t
            count += 1
    if count % 2 == 1:
        return first
    return wp.float64(-1.0)


@wp.func
def far_apart(gap0: wp.float64, m0: wp.float64, m1: wp.float64) -> bool:
    """Whether two features ``gap0`` apart at the start, whose points move at most ``m0`` and
    ``m1`` over the frame, cannot meet (a conservative skip of the cubic)."""
    return gap0 > m0 + m1 + wp.float64(EDGE_TOL)


@wp.func
def within(x: wp.vec3d, a: wp.vec3d, b: wp.vec3d, bounds: wp.vec3d) -> bool:
    """Whether a particle moved by the collision stage to ``x`` stays on the board (x, y within
    ``bounds``) and between the heights it had at the frame's start ``a`` and end ``b`` (so never
    behind its flier's floor nor beyond the glass)."""
    zero = wp.float64(0.0)
    return (x[0] >= zero and x[0] <= bounds[0] and x[1] >= zero and x[1] <= bounds[1]
            and x[2] >= wp.min(a[2], b[2]) and x[2] <= wp.max(a[2], b[2]))


@wp.func
def clamp_pair(v0: int, v1: int, v2: int, v3: int, t: wp.float64, x0: wp.array(dtype=wp.vec3d),
               x1: wp.array(dtype=wp.vec3d), toi: wp.array(dtype=wp.float64), hits: wp.array(dtype=int),
               pairs: wp.array(dtype=wp.vec4i)):
    """A contact at time ``t`` of a pair whose particles are v0..v3 (the earliest over each one's
    contacts is kept), counted if any of them moves, and kept for the impact zones."""
    m = int(0)
    for k in range(4):
        v = v0
        if k == 1:
            v = v1
        elif k == 2:
            v = v2
        elif k == 3:
            v = v3
        wp.atomic_min(toi, v, t)
        if differ(x0[v], x1[v]):
            m = 1
    if m != 0:
        k = wp.atomic_add(hits, 0, 1)
        if k < pairs.shape[0]:  # the round's pairs, for the impact zones (a full list: whole fliers go back)
            pairs[k] = wp.vec4i(v0, v1, v2, v3)


#: an empty box for dirty_box to grow: (lo x, y, z, hi x, y, z)
EMPTY_BOX = (1.0e30, 1.0e30, 1.0e30, -1.0e30, -1.0e30, -1.0e30)


@wp.kernel
def dirty_box(tris: wp.array(dtype=wp.vec3i), tri_ids: wp.array(dtype=int), dirty: wp.array(dtype=int),
              lower: wp.array(dtype=wp.vec3), upper: wp.array(dtype=wp.vec3), box: wp.array(dtype=float)):
    """The box of every triangle of the narrow phase (its box over the motion, ``lower`` and
    ``upper``) with a particle that the last round moved (``dirty``), grown into ``box`` (lo x,
    y, z, hi x, y, z; EMPTY_BOX before). After the first round a particle or an edge that did not
    move can meet only such a triangle, inside this box: the checks skip the tree walks of those
    whose boxes lie outside it (outside_box), which would find nothing."""
    j = wp.tid()
    i = tris[tri_ids[j]]
    if dirty[i[0]] != 0 or dirty[i[1]] != 0 or dirty[i[2]] != 0:
        lo = lower[j]
        hi = upper[j]
        for k in range(3):
            wp.atomic_min(box, k, lo[k])
            wp.atomic_max(box, k + 3, hi[k])


@wp.func
def outside_box(lo: wp.vec3, hi: wp.vec3, box: wp.array(dtype=float)) -> bool:
    """Whether the box lo..hi lies wholly outside ``box`` (dirty_box's; touching is inside)."""
    return (lo[0] > box[3] or lo[1] > box[4] or lo[2] > box[5] or hi[0] < box[0] or hi[1] < box[1]
            or hi[2] < box[2])


@wp.kernel
def vertex_face_ccd(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), vert_ids: wp.array(dtype=int),
                    vert_flier: wp.array(dtype=int), tris: wp.array(dtype=wp.vec3i), tri_ids: wp.array(dtype=int),
                    tri_flier: wp.array(dtype=int), folded: wp.array(dtype=int), bvh: wp.uint64, gap: float,
                    dirty: wp.array(dtype=int), first: int, dbox: wp.array(dtype=float),
                    toi: wp.array(dtype=wp.float64), touched: wp.array(dtype=int), hits: wp.array(dtype=int),
                    pairs: wp.array(dtype=wp.vec4i)):
    """Each particle of the active fliers against the triangles near its path over the frame.
    After the ``first`` round, only pairs with a particle moved by the last round (``dirty``):
    the others' motions, and so their verdicts (no contact), are unchanged; a particle that did
    not move walks the tree only where its box meets those triangles' (``dbox``, dirty_box)."""
    v = vert_ids[wp.tid()]
    f = vert_flier[v]
    lo = wp.min(wp.vec3(x0[v]), wp.vec3(x1[v])) - wp.vec3(gap, gap, gap)
    hi = wp.max(wp.vec3(x0[v]), wp.vec3(x1[v])) + wp.vec3(gap, gap, gap)
    if first == 0 and dirty[v] == 0 and outside_box(lo, hi, dbox):
        return
    q = wp.bvh_query_aabb(bvh, lo, hi)
    j = int(0)
    while wp.bvh_query_next(q, j):
        t = tri_ids[j]
        i = tris[t]
        if i[0] == v or i[1] == v or i[2] == v or skip_pair(f, tri_flier[t], folded):
            continue
        if first == 0 and dirty[v] == 0 and dirty[i[0]] == 0 and dirty[i[1]] == 0 and dirty[i[2]] == 0:
            continue
        if not differ(x0[v], x1[v]) and not differ(x0[i[0]], x1[i[0]]) and not differ(x0[i[1]], x1[i[1]]) and not differ(x0[i[2]], x1[i[2]]):
            continue  # nothing moves: no new contact
        # conservative skip: the triangle's bounding sphere (about its centroid) stays out of reach
        cen = (x0[i[0]] + x0[i[1]] + x0[i[2]]) / wp.float64(3.0)
        rad = wp.max(wp.max(wp.length(x0[i[0]] - cen), wp.length(x0[i[1]] - cen)), wp.length(x0[i[2]] - cen))
        m_t = wp.max(wp.max(wp.length(x1[i[0]] - x0[i[0]]), wp.length(x1[i[1]] - x0[i[1]])),
                     wp.length(x1[i[2]] - x0[i[2]]))
        if far_apart(wp.length(x0[v] - cen) - rad, wp.length(x1[v] - x0[v]), m_t):
            continue
        th = vertex_face_time(x0[v], x1[v], x0[i[0]], x1[i[0]], x0[i[1]], x1[i[1]], x0[i[2]], x1[i[2]])
        if th >= wp.float64(0.0):
            clamp_pair(v, i[0], i[1], i[2], th, x0, x1, toi, hits, pairs)
            touched[f] = 1
            touched[tri_flier[t]] = 1


@wp.kernel
def flag_held_back(ids: wp.array(dtype=int), vert_flier: wp.array(dtype=int), zoned: wp.array(dtype=int),
                   stopped: wp.array(dtype=int), held_back: wp.array(dtype=int)):
    """The fliers with a particle that the check moved with its zone or sent back (``held_back``,
    by flier)."""
    v = ids[wp.tid()]
    if zoned[v] != 0 or stopped[v] != 0:
        held_back[vert_flier[v]] = 1


@wp.kernel
def count_flags(flags: wp.array(dtype=int), ids: wp.array(dtype=int), slot: int, counts: wp.array(dtype=int)):
    """Add the particles ``ids`` whose ``flags`` are set to ``counts[slot]``."""
    j = wp.tid()
    if flags[ids[j]] != 0:
        wp.atomic_add(counts, slot, 1)


@wp.kernel
def edge_boxes(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), edges: wp.array(dtype=wp.vec2i),
               edge_ids: wp.array(dtype=int), gap: float, lower: wp.array(dtype=wp.vec3),
               upper: wp.array(dtype=wp.vec3)):
    """Swept box over the frame of each edge of the active fliers (``edge_ids``), grown by the gap."""
    j = wp.tid()
    e = edges[edge_ids[j]]
    lo = wp.min(wp.min(wp.vec3(x0[e[0]]), wp.vec3(x1[e[0]])), wp.min(wp.vec3(x0[e[1]]), wp.vec3(x1[e[1]])))
    hi = wp.max(wp.max(wp.vec3(x0[e[0]]), wp.vec3(x1[e[0]])), wp.max(wp.vec3(x0[e[1]]), wp.vec3(x1[e[1]])))
    g = wp.vec3(gap, gap, gap) * 1.001 + wp.vec3(1.0e-6, 1.0e-6, 1.0e-6)
    lower[j] = lo - g
    upper[j] = hi + g


@wp.kernel
def edge_edge_ccd(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), edges: wp.array(dtype=wp.vec2i),
                  edge_ids: wp.array(dtype=int), edge_flier: wp.array(dtype=int), folded: wp.array(dtype=int),
                  bvh: wp.uint64, lower: wp.array(dtype=wp.vec3), upper: wp.array(dtype=wp.vec3),
                  dirty: wp.array(dtype=int), first: int, toi: wp.array(dtype=wp.float64),
                  touched: wp.array(dtype=int), hits: wp.array(dtype=int), pairs: wp.array(dtype=wp.vec4i)):
    """Each edge of the active fliers against the edges whose swept boxes overlap its own, each
    pair once: in the ``first`` round from its edge of the lower index; after it, only pairs with
    a particle moved by the last round (``dirty``), from such an edge (of the lower index where
    both are), so that an edge with no moved particle does not walk the tree at all."""
    j = wp.tid()
    k = edge_ids[j]
    f = edge_flier[k]
    a = edges[k][0]
    b = edges[k][1]
    if first == 0 and dirty[a] == 0 and dirty[b] == 0:
        return  # its pairs with a moved edge are that edge's to test
    q = wp.bvh_query_aabb(bvh, lower[j], upper[j])
    m = int(0)
    while wp.bvh_query_next(q, m):
        k2 = edge_ids[m]
        if skip_pair(f, edge_flier[k2], folded):
            continue
        c = edges[k2][0]
        d = edges[k2][1]
        if k2 <= k and (first != 0 or dirty[c] != 0 or dirty[d] != 0):
            continue  # the other edge's thread tests the pair (or it is this edge)
        if c == a or c == b or d == a or d == b:
            continue
        if not differ(x0[a], x1[a]) and not differ(x0[b], x1[b]) and not differ(x0[c], x1[c]) and not differ(x0[d], x1[d]):
            continue
        m_ab = wp.max(wp.length(x1[a] - x0[a]), wp.length(x1[b] - x0[b]))
        m_cd = wp.max(wp.length(x1[c] - x0[c]), wp.length(x1[d] - x0[d]))
        if far_apart(segment_distance(x0[a], x0[b], x0[c], x0[d]), m_ab, m_cd):
            continue
        th = edge_edge_time(x0[a], x1[a], x0[b], x1[b], x0[c], x1[c], x0[d], x1[d])
        if th >= wp.float64(0.0):
            clamp_pair(a, b, c, d, th, x0, x1, toi, hits, pairs)
            touched[f] = 1
            touched[edge_flier[k2]] = 1


@wp.kernel
def edge_face_crossings(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), edges: wp.array(dtype=wp.vec2i),
                        edge_ids: wp.array(dtype=int), edge_flier: wp.array(dtype=int), tris: wp.array(dtype=wp.vec3i),
                        tri_ids: wp.array(dtype=int), tri_flier: wp.array(dtype=int), folded: wp.array(dtype=int),
                        bvh: wp.uint64, lower: wp.array(dtype=wp.vec3), upper: wp.array(dtype=wp.vec3),
                        dirty: wp.array(dtype=int), first: int, dbox: wp.array(dtype=float),
                        toi: wp.array(dtype=wp.float64), touched: wp.array(dtype=int), hits: wp.array(dtype=int),
                        pairs: wp.array(dtype=wp.vec4i)):
    """The motion's end checked as a state: each edge of the active fliers that passes through the
    inside of a triangle (as wb.penetrations counts) collides with it at the motion's start. The
    continuous check's parity rule leaves a motion that passes through a face and out beside
    it; its edges then pass through the paper, and this finds them. After the ``first`` round,
    only pairs with a particle moved by the last round (``dirty``); an edge that did not move
    walks the tree only where its box meets those triangles' (``dbox``, dirty_box)."""
    j = wp.tid()
    k = edge_ids[j]
    e = edges[k]
    f = edge_flier[k]
    if first == 0 and dirty[e[0]] == 0 and dirty[e[1]] == 0 and outside_box(lower[j], upper[j], dbox):
        return
    p = x1[e[0]]
    q = x1[e[1]]
    qb = wp.bvh_query_aabb(bvh, lower[j], upper[j])
    i = int(0)
    while wp.bvh_query_next(qb, i):
        t = tri_ids[i]
        c = tris[t]
        if c[0] == e[0] or c[1] == e[0] or c[2] == e[0] or c[0] == e[1] or c[1] == e[1] or c[2] == e[1]:
            continue
        if skip_pair(f, tri_flier[t], folded):
            continue
        if (first == 0 and dirty[e[0]] == 0 and dirty[e[1]] == 0 and dirty[c[0]] == 0 and dirty[c[1]] == 0
                and dirty[c[2]] == 0):
            continue
        a = x1[c[0]]
        nrm = wp.cross(x1[c[1]] - a, x1[c[2]] - a)
        dp = wp.dot(p - a, nrm)
        dq = wp.dot(q - a, nrm)
        if dp * dq >= wp.float64(0.0):
            continue
        r = p + (dp / (dp - dq)) * (q - p) - a
        bw = barycentric(r, x1[c[1]] - a, x1[c[2]] - a)  # (-1, -1, -1) for a degenerate one: no hit
        if bw[1] > wp.float64(1.0e-9) and bw[2] > wp.float64(1.0e-9) and bw[1] + bw[2] < wp.float64(1.0 - 1.0e-9):
            clamp_pair(e[0], c[0], c[1], c[2], wp.float64(0.0), x0, x1, toi, hits, pairs)
            clamp_pair(e[1], c[0], c[1], c[2], wp.float64(0.0), x0, x1, toi, hits, pairs)
            touched[f] = 1
            touched[tri_flier[t]] = 1


@wp.func
def go_back(v: int, x0: wp.array(dtype=wp.vec3d), single: int, x1: wp.array(dtype=wp.vec3d),
            stopped: wp.array(dtype=int), changed: wp.array(dtype=int), dirty: wp.array(dtype=int),
            counts: wp.array(dtype=int)):
    """Particle ``v`` back to where it started, flagged as stopped (and counted once)."""
    if differ(x1[v], x0[v]):
        x1[v] = stored(x0[v], single)
        changed[v] = 1
        dirty[v] = 1
    if stopped[v] == 0:
        wp.atomic_add(counts, 1, 1)
    stopped[v] = 1


@wp.kernel
def send_back(vert_ids: wp.array(dtype=int), x0: wp.array(dtype=wp.vec3d), single: int,
              toi: wp.array(dtype=wp.float64), x1: wp.array(dtype=wp.vec3d), stopped: wp.array(dtype=int),
              changed: wp.array(dtype=int), dirty: wp.array(dtype=int), counts: wp.array(dtype=int)):
    """Each particle with a contact (``toi`` set) goes back to where it started, and ``toi`` is
    reset for the next round."""
    v = vert_ids[wp.tid()]
    if toi[v] < wp.float64(1.0e30):
        go_back(v, x0, single, x1, stopped, changed, dirty, counts)
        toi[v] = wp.float64(1.0e30)


@wp.kernel
def stop_fliers(vert_ids: wp.array(dtype=int), vert_flier: wp.array(dtype=int), touched: wp.array(dtype=int),
                toi: wp.array(dtype=wp.float64)):
    """Termination guard: every particle of every flier in contact goes back to its start."""
    v = vert_ids[wp.tid()]
    if touched[vert_flier[v]] != 0:
        toi[v] = wp.float64(0.0)


@wp.kernel
def wake_touched(touched: wp.array(dtype=int), first: int, slots: wp.array(dtype=int), state: wp.array(dtype=int),
                 rest: wp.array(dtype=int)):
    """Paper touched by moving paper wakes up (a group's fliers are ``first + i`` for slot ``slots[i]``)."""
    i = wp.tid()
    if touched[first + i] != 0:
        f = slots[i]
        if state[f] == ASLEEP:
            state[f] = AWAKE
        rest[f] = 0



#: what a flier's state (kernels/sleep.py) is raised by while it is set aside for part of a frame
#: (:func:`park_fliers`): no stage steps it then
PARKED = wp.constant(8)


@wp.kernel
def park_fliers(sweeping: wp.array(dtype=int), first: int, slots: wp.array(dtype=int), want: int,
                state: wp.array(dtype=int)):
    """Set aside the awake or held fliers of a group whose flag in ``sweeping`` (0 or 1: in
    contact this frame) is ``want``: their state is raised by PARKED, which the step kernels skip."""
    i = wp.tid()
    f = slots[i]
    s = state[f]
    if wp.where(sweeping[first + i] != 0, 1, 0) == want and (s == AWAKE or s == HELD):
        state[f] = s + PARKED


@wp.kernel
def unpark_fliers(slots: wp.array(dtype=int), state: wp.array(dtype=int)):
    """Every set-aside flier of a group back to its state."""
    f = slots[wp.tid()]
    if state[f] >= PARKED:
        state[f] = state[f] - PARKED


# ------------------------------------------------------------------------ impact zones
# Bridson, Fedkiw and Anderson 2002, sec. 7.4; Harmon et al. 2008: the particles of the pairs that
# still collide are joined into zones (with the zones of earlier rounds), and each zone moves
# rigidly over the frame, with its particles' mean velocity and angular velocity (momentum and
# angular momentum kept): a zone cannot pass through itself, and the paper in it keeps its shape.
# A zone with a pinned or held particle stays where it started. Zones grow until nothing collides.
@wp.func
def zone_root(zone: wp.array(dtype=int), v: int) -> int:
    r = v
    while zone[r] != r:
        r = zone[r]
    return r


@wp.kernel
def zone_reset(vert_ids: wp.array(dtype=int), zone: wp.array(dtype=int)):
    v = vert_ids[wp.tid()]
    zone[v] = v


@wp.kernel
def zone_join(pairs: wp.array(dtype=wp.vec4i), count: int, zone: wp.array(dtype=int), changed: wp.array(dtype=int)):
    """Each pair's four particles into one zone: every root points at the smallest of the four
    roots (repeated until nothing changes: ``changed``)."""
    k = wp.tid()
    if k >= count:
        return
    p = pairs[k]
    r0 = zone_root(zone, p[0])
    r1 = zone_root(zone, p[1])
    r2 = zone_root(zone, p[2])
    r3 = zone_root(zone, p[3])
    m = wp.min(wp.min(r0, r1), wp.min(r2, r3))
    roots = wp.vec4i(r0, r1, r2, r3)
    for r in range(4):
        rr = roots[r]
        if rr != m:
            old = wp.atomic_min(zone, rr, m)
            if old != m:
                changed[0] = 1


@wp.kernel
def zone_flatten(vert_ids: wp.array(dtype=int), zone: wp.array(dtype=int), root: wp.array(dtype=int)):
    v = vert_ids[wp.tid()]
    root[v] = zone_root(zone, v)


@wp.kernel
def zone_sums(vert_ids: wp.array(dtype=int), root: wp.array(dtype=int), x0: wp.array(dtype=wp.vec3d),
              xs: wp.array(dtype=wp.vec3d), w: wp.array(dtype=wp.float64), mass: wp.array(dtype=wp.float64),
              mx: wp.array(dtype=wp.vec3d), mv: wp.array(dtype=wp.vec3d), members: wp.array(dtype=int),
              fixed: wp.array(dtype=int), fixed_move: wp.array(dtype=wp.vec3d)):
    """Per zone (at its root): mass, first moments of the start positions and of the frame's
    moves ``xs - x0``, member count, and the count and summed moves of its pinned or held
    members."""
    v = vert_ids[wp.tid()]
    r = root[v]
    wp.atomic_add(members, r, 1)
    if w[v] == wp.float64(0.0):
        wp.atomic_add(fixed, r, 1)
        wp.atomic_add(fixed_move, r, xs[v] - x0[v])
        return
    m = wp.float64(1.0) / w[v]
    wp.atomic_add(mass, r, m)
    wp.atomic_add(mx, r, m * x0[v])
    wp.atomic_add(mv, r, m * (xs[v] - x0[v]))


@wp.kernel
def zone_moments(vert_ids: wp.array(dtype=int), root: wp.array(dtype=int), x0: wp.array(dtype=wp.vec3d),
                 xs: wp.array(dtype=wp.vec3d), w: wp.array(dtype=wp.float64), mass: wp.array(dtype=wp.float64),
                 mx: wp.array(dtype=wp.vec3d), members: wp.array(dtype=int), ang: wp.array(dtype=wp.vec3d),
                 inertia: wp.array(dtype=wp.mat33d)):
    """Per zone: the angular momentum of the frame's moves about the zone's centre at the start,
    and the inertia there."""
    v = vert_ids[wp.tid()]
    r = root[v]
    if members[r] < 2 or w[v] == wp.float64(0.0) or mass[r] == wp.float64(0.0):
        return
    m = wp.float64(1.0) / w[v]
    d = x0[v] - mx[r] / mass[r]
    wp.atomic_add(ang, r, m * wp.cross(d, xs[v] - x0[v]))
    eye = wp.identity(n=3, dtype=wp.float64)
    wp.atomic_add(inertia, r, m * (wp.dot(d, d) * eye - wp.outer(d, d)))


@wp.kernel
def zone_move(vert_ids: wp.array(dtype=int), root: wp.array(dtype=int), x0: wp.array(dtype=wp.vec3d),
              w: wp.array(dtype=wp.float64), mass: wp.array(dtype=wp.float64), mx: wp.array(dtype=wp.vec3d),
              mv: wp.array(dtype=wp.vec3d), members: wp.array(dtype=int), fixed: wp.array(dtype=int),
              ang: wp.array(dtype=wp.vec3d), inertia: wp.array(dtype=wp.mat33d), fixed_move: wp.array(dtype=wp.vec3d),
              xs: wp.array(dtype=wp.vec3d), bounds: wp.vec3d, single: int, x1: wp.array(dtype=wp.vec3d),
              zoned: wp.array(dtype=int), changed: wp.array(dtype=int), dirty: wp.array(dtype=int),
              out: wp.array(dtype=int)):
    """Each particle of a zone of two or more to where the zone's rigid motion over the frame takes
    it (a rotation by the angle of its angular velocity, exactly). A zone with pinned or held
    particles is as heavy as they are: its free particles move by their mean move, and they by
    their own (``xs``). A zone that this takes out of the board's box is flagged (``out``, at its
    root): zone_inside keeps it where it started."""
    v = vert_ids[wp.tid()]
    r = root[v]
    if members[r] < 2:
        return
    x = x0[v]
    if fixed[r] != 0:
        x = x0[v] + fixed_move[r] / wp.float64(fixed[r])
        if w[v] == wp.float64(0.0):
            x = xs[v]
    elif mass[r] > wp.float64(0.0):
        c = mx[r] / mass[r]
        move = mv[r] / mass[r]
        big = inertia[r]
        tr = big[0, 0] + big[1, 1] + big[2, 2]
        omega = wp.vec3d(0.0, 0.0, 0.0)
        if tr > wp.float64(0.0):  # regularised: a zone on a line turns about it freely
            omega = wp.inverse(big + (wp.float64(1.0e-9) * tr) * wp.identity(n=3, dtype=wp.float64)) * ang[r]
        angle = wp.length(omega)
        d = x0[v] - c
        if angle > wp.float64(0.0):
            k = omega / angle
            d = d * wp.cos(angle) + wp.cross(k, d) * wp.sin(angle) + k * (wp.dot(k, d) * (wp.float64(1.0) - wp.cos(angle)))
        x = c + move + d
    zero = wp.float64(0.0)
    if x[0] < zero or x[1] < zero or x[2] < zero or x[0] > bounds[0] or x[1] > bounds[1] or x[2] > bounds[2]:
        out[r] = 1  # a turn can take a corner through the board, a move through the glass
    x1[v] = stored(x, single)
    zoned[v] = 1
    changed[v] = 1
    dirty[v] = 1


@wp.kernel
def repair_accumulate(pair_ids: wp.array(dtype=int), pairs: wp.array(dtype=wp.vec2i), rest: wp.array(dtype=wp.float64),
                      one_way: wp.array(dtype=int), x1: wp.array(dtype=wp.vec3d), w: wp.array(dtype=wp.float64),
                      stopped: wp.array(dtype=int), zoned: wp.array(dtype=int), dx: wp.array(dtype=wp.vec3d),
                      count: wp.array(dtype=int)):
    """One Jacobi pass of the stretch repair after the impact zones: each stretch pair of the
    active fliers (``pair_ids``) takes its length back to ``rest`` (a pair of ``one_way`` only
    where it is stretched), moving only particles that are free, not in a zone and not sent
    back (those stay where the check left them); the corrections are summed into ``dx``."""
    k = pair_ids[wp.tid()]
    e = pairs[k]
    i = e[0]
    j = e[1]
    wi = w[i]
    wj = w[j]
    if stopped[i] != 0 or zoned[i] != 0:
        wi = wp.float64(0.0)
    if stopped[j] != 0 or zoned[j] != 0:
        wj = wp.float64(0.0)
    if wi + wj == wp.float64(0.0):
        return
    d = x1[j] - x1[i]
    l = wp.length(d)
    if l == wp.float64(0.0):
        return
    c = l - rest[k]
    if one_way[k] != 0 and c < wp.float64(0.0):
        return
    corr = d * (c / (l * (wi + wj)))
    if wi > wp.float64(0.0):
        wp.atomic_add(dx, i, wi * corr)
        wp.atomic_add(count, i, 1)
    if wj > wp.float64(0.0):
        wp.atomic_add(dx, j, -wj * corr)
        wp.atomic_add(count, j, 1)


@wp.kernel
def repair_apply(vert_ids: wp.array(dtype=int), dx: wp.array(dtype=wp.vec3d), count: wp.array(dtype=int),
                 bounds: wp.vec3d, single: int, x1: wp.array(dtype=wp.vec3d), changed: wp.array(dtype=int),
                 dirty: wp.array(dtype=int)):
    """Each particle moved by its pairs' mean correction (repair_accumulate), kept in the board's
    box (``bounds``; not moved further out where it is out already); the sums reset. Why not
    above its flier's floor: the sweeps after take it there, and held at its floor the repair
    left the demo with collisions 31 % stretched at worst, against 12 % (CPU, 2026-12-21)."""
    v = vert_ids[wp.tid()]
    n = count[v]
    if n == 0:
        return
    y = x1[v] + dx[v] / wp.float64(n)
    zero = wp.float64(0.0)
    y = wp.vec3d(wp.clamp(y[0], zero, bounds[0]), wp.clamp(y[1], zero, bounds[1]),
                 wp.clamp(y[2], wp.min(zero, x1[v][2]), wp.max(bounds[2], x1[v][2])))
    x = stored(y, single)
    if differ(x, x1[v]):
        x1[v] = x
        changed[v] = 1
        dirty[v] = 1
    dx[v] = wp.vec3d(0.0, 0.0, 0.0)
    count[v] = 0


@wp.kernel
def zone_fixed_apart(vert_ids: wp.array(dtype=int), root: wp.array(dtype=int), x0: wp.array(dtype=wp.vec3d),
                     xs: wp.array(dtype=wp.vec3d), w: wp.array(dtype=wp.float64), members: wp.array(dtype=int),
                     fixed: wp.array(dtype=int), fixed_move: wp.array(dtype=wp.vec3d), apart: float,
                     back: wp.array(dtype=int)):
    """Flag (at its root) each zone whose pinned or held particles do not move together (by more
    than ``apart``, m, from their mean move: a held sheet and a pinned one in one zone). No
    rigid motion keeps them all where they go; moved by their mean, its free particles would
    tear from the held ones, and the tear would grow as the finger goes on (zone_back sends it
    back instead)."""
    v = vert_ids[wp.tid()]
    r = root[v]
    if members[r] < 2 or fixed[r] < 2 or w[v] != wp.float64(0.0):
        return
    mean = fixed_move[r] / wp.float64(fixed[r])
    if wp.length((xs[v] - x0[v]) - mean) > wp.float64(apart):
        back[r] = 1


@wp.kernel
def zone_mark_back(vert_ids: wp.array(dtype=int), root: wp.array(dtype=int), toi: wp.array(dtype=wp.float64),
                   back: wp.array(dtype=int)):
    """Flag (at its root) each zone with a particle that still collides."""
    v = vert_ids[wp.tid()]
    if toi[v] < wp.float64(1.0e30):
        back[root[v]] = 1


@wp.kernel
def zone_back(vert_ids: wp.array(dtype=int), root: wp.array(dtype=int), back: wp.array(dtype=int),
              x0: wp.array(dtype=wp.vec3d), single: int, x1: wp.array(dtype=wp.vec3d), stopped: wp.array(dtype=int),
              changed: wp.array(dtype=int), dirty: wp.array(dtype=int), counts: wp.array(dtype=int)):
    """Every particle of a flagged zone, held ones too (the finger lags), back to where it started:
    the zone's rigid motion collides with itself (its pinned and held particles move apart) and
    joining more pairs does not grow it."""
    v = vert_ids[wp.tid()]
    if back[root[v]] != 0:
        go_back(v, x0, single, x1, stopped, changed, dirty, counts)


@wp.kernel
def zone_inside(vert_ids: wp.array(dtype=int), root: wp.array(dtype=int), members: wp.array(dtype=int),
                out: wp.array(dtype=int), x0: wp.array(dtype=wp.vec3d), w: wp.array(dtype=wp.float64),
                single: int, x1: wp.array(dtype=wp.vec3d)):
    """A zone whose rigid motion leaves the board's box stays where it started (its pinned or
    held particles where they are): clamped particle by particle it would not be rigid, and
    could collide inside itself."""
    v = vert_ids[wp.tid()]
    r = root[v]
    if members[r] >= 2 and out[r] != 0 and w[v] > wp.float64(0.0):
        x1[v] = stored(x0[v], single)
