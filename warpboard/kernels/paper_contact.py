# Stage: paper-paper contact inside the sweeps (SimConfig.collisions), after Macklin et al. 2014,
# "Unified particle physics for real-time applications" (contacts as constraints of the position
# solve, sec. 6; friction sec. 6.1) and Bridson, Fedkiw and Anderson 2002 (proximity with the
# paper's thickness, on the side each particle started on).
#
# Once a frame, before the step, the collision stage (warpboard/collisions.py) finds for each
# particle of a flier that can meet other paper up to MAX_CANDIDATES candidate triangles
# (find_candidates), and for each of its edges as many candidate edges (find_edge_candidates):
# triangles and edges of other fliers, or of its own where it is folded, near it at the frame's
# start or where both are headed at their last frame's velocities, the nearest first. A
# triangle of another flier lists the particles that have it as a candidate too (rcand), so that
# each side of a contact takes its part. The side kept is the one a particle starts on where it
# is clearly on one (over the face and more than half a thickness from its plane: nearer that
# side of the gap than its middle), else the stacking order of the two fliers on the board; an
# edge's, the one it starts on where the two edges' closest points are inside both, else the one
# it is headed to.
#
# A frame with candidates launches its substeps' sweeps one by one (step.sweep_kernels, or the
# tiled design's cut, step_tiled.tiled_step_kernel(split=True), which runs contact_bodies in the
# same order, a lane per particle or per row of step_tiled.contact_table), every
# group of fliers with candidates in turn, and copies the particles of every flier into the
# collision arrays before each sweep. In the sweep each candidate is a one-sided constraint: the
# particle (edge) stays `contact_gap` (a paper thickness) from the triangle's face (the other
# edge) on its side (a particle off the face's plane at the substep's start, which the fail-safe
# left crossing-free: the side it is on there). A triangle of the particle's own flier moves too
# (a Gauss-Seidel projection of four particles, by inverse mass and barycentric weight). Another
# flier's is where the copy has it, and the particle takes its share of the correction,
# w / (w + w_triangle): the other
# flier's particles take theirs against this flier's triangles in the same sweep (Jacobi between
# fliers, Gauss-Seidel within one). Friction removes up to `contact_mu` times the push of the
# particle's slip along the face since the substep's start (all of a smaller slip: it sticks),
# under the push and, for paper resting on paper, the push toward the board that the paper's
# floor took in that sweep (paper on paper bears it: the board's stacking heights keep the two a
# thickness apart), so a sheet dragged over a loose one takes it along, and one pinned below it
# stays. The edges' contacts have no friction.
#
# What the sweeps leave (a contact the candidates missed), the continuous check after the step
# catches (kernels/collide.py): paper never passes through paper.
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})

from .collide import barycentric, segment_closest
from .sleep import AWAKE, HELD
from .types import vec_types

#: candidate triangles a particle keeps (the nearest first), and particles a triangle keeps
MAX_CANDIDATES = 8
vec_cand = wp.types.vector(MAX_CANDIDATES, wp.int32)
vec_dist = wp.types.vector(MAX_CANDIDATES, wp.float64)
#: a particle this far (barycentric) beside a candidate triangle still keeps the gap from its face:
#: one over a vertex or an edge of the other paper's grid (two grids laid on each other) is over
#: none of its triangles by rounding
FACE_SLACK = 0.01
#: particles of one flier closer than this many rows and columns in its grid are never candidates
#: of each other (they lie in one another's triangles' planes where the flier is flat)
SELF_RING = 2
#: a particle further than this share of the gap from a candidate face's plane at the substep's
#: start keeps the side of the plane it is on there (face_contact)
SIDE_EPS = 0.01


@wp.func
def face_distance(x: wp.vec3d, a: wp.vec3d, b: wp.vec3d, c: wp.vec3d) -> wp.vec4d:
    """(signed distance of ``x`` from the plane of abc along its unit normal, barycentric
    coordinates of its foot); distance 0 and coordinates -1 for a degenerate triangle."""
    n = wp.cross(b - a, c - a)
    ln = wp.length(n)
    if ln == wp.float64(0.0):
        return wp.vec4d(0.0, -1.0, -1.0, -1.0)
    n = n / ln
    d = wp.dot(x - a, n)
    w = barycentric(x - d * n - a, b - a, c - a)
    return wp.vec4d(d, w[0], w[1], w[2])


@wp.func
def point_segment(p: wp.vec3d, a: wp.vec3d, b: wp.vec3d) -> wp.float64:
    """Distance of ``p`` from segment ab."""
    e = b - a
    l2 = wp.dot(e, e)
    t = wp.float64(0.0)
    if l2 > wp.float64(0.0):
        t = wp.clamp(wp.dot(p - a, e) / l2, wp.float64(0.0), wp.float64(1.0))
    return wp.length(p - (a + t * e))


@wp.func
def point_triangle(p: wp.vec3d, a: wp.vec3d, b: wp.vec3d, c: wp.vec3d) -> wp.float64:
    """Distance of ``p`` from triangle abc (its face where the foot is inside, else its edges)."""
    s = face_distance(p, a, b, c)
    if s[1] >= wp.float64(0.0) and s[2] >= wp.float64(0.0) and s[3] >= wp.float64(0.0):
        return wp.abs(s[0])
    return wp.min(point_segment(p, a, b), wp.min(point_segment(p, b, c), point_segment(p, c, a)))


@wp.func
def rest_neighbours(v: int, u: int, start: int, nx: int) -> bool:
    """Whether vertices ``v`` and ``u`` of the flier whose first vertex is ``start`` lie within
    SELF_RING rows and columns of each other in its grid."""
    a = v - start
    b = u - start
    return wp.abs(a // nx - b // nx) <= SELF_RING and wp.abs(a % nx - b % nx) <= SELF_RING


@wp.func
def no_candidates():
    """An empty candidate list and its distances (insert_sorted)."""
    return (vec_cand(-1, -1, -1, -1, -1, -1, -1, -1),
            vec_dist(1.0e30, 1.0e30, 1.0e30, 1.0e30, 1.0e30, 1.0e30, 1.0e30, 1.0e30))


@wp.func
def insert_sorted(best: vec_cand, dist: vec_dist, code: int, e: wp.float64):
    """``(best, dist)`` with ``code`` at distance ``e`` put in its place (nearest first; the
    farthest drops out)."""
    for m in range(MAX_CANDIDATES):
        if e < dist[m]:
            te = dist[m]
            tc = best[m]
            dist[m] = e
            best[m] = code
            e = te
            code = tc
    return best, dist


@wp.kernel
def flag_awake(state: wp.array(dtype=int), slots: wp.array(dtype=int), first: int, moving: wp.array(dtype=int)):
    """A group's fliers that are awake or held can move this frame (``moving``, by flier)."""
    i = wp.tid()
    s = state[slots[i]]
    if s == AWAKE or s == HELD:
        moving[first + i] = 1


@wp.kernel
def frame_velocity(x0: wp.array(dtype=wp.vec3d), w: wp.array(dtype=wp.float64), dt: float,
                   x_last: wp.array(dtype=wp.vec3d), v0: wp.array(dtype=wp.vec3d)):
    """A free particle's velocity: its move over the last frame, which the contacts and the
    continuous check shaped too (its last substep's velocity can be far from it: a particle the
    check stopped keeps its glide); ``x_last`` becomes this frame's start."""
    v = wp.tid()
    if w[v] > wp.float64(0.0):
        v0[v] = (x0[v] - x_last[v]) / wp.float64(dt)
    x_last[v] = x0[v]


@wp.kernel
def predict(x0: wp.array(dtype=wp.vec3d), v0: wp.array(dtype=wp.vec3d), dt: float, x1: wp.array(dtype=wp.vec3d)):
    """Where each particle's velocity at the frame's start takes it in ``dt``, m."""
    v = wp.tid()
    x1[v] = x0[v] + v0[v] * wp.float64(dt)


@wp.kernel
def find_candidates(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), v0: wp.array(dtype=wp.vec3d), dt: float,
                    vert_ids: wp.array(dtype=int), vert_flier: wp.array(dtype=int), tris: wp.array(dtype=wp.vec3i),
                    tri_ids: wp.array(dtype=int), tri_flier: wp.array(dtype=int), folded: wp.array(dtype=int),
                    wake_speed: float, vstart: wp.array(dtype=int), flier_nx: wp.array(dtype=int),
                    flier_z: wp.array(dtype=wp.float64), bvh: wp.uint64, margin: float, thickness: float,
                    cand: wp.array2d(dtype=int), near: wp.array(dtype=int), wake: wp.array(dtype=int),
                    rcand: wp.array2d(dtype=int), rcount: wp.array(dtype=int), self_cand: wp.array(dtype=int),
                    face_cand: wp.array(dtype=int)):
    """Up to MAX_CANDIDATES triangles (``tri_ids``, in ``bvh``) for each particle of the active
    fliers (``vert_ids``): triangles of other fliers, or of its own folded flier outside its
    SELF_RING, within ``margin`` and the two's moves over the frame (at their last frame's
    velocities ``v0``) of it, the nearest (at the start or where the two are headed) first.
    Each is kept on the side of the face's plane the particle starts on or, where that is not
    clear (not over the face, or within half a ``thickness`` of its plane), below the face of a
    flier stacked above its own (``flier_z``). Why half: a loose sheet blown onto a pinned one
    stacked above it on the board rests a thickness in front of its faces, and the stacking
    order put it behind them, so that its contacts pushed it through. With a whole thickness,
    in the demo's breeze with collisions, 3,701 of the 5,860 crossings of candidate pairs that
    the continuous check found in 40 frames were of candidates kept on the side the particle did
    not start on (2026-12-21). Each other flier's triangle lists the particle too (``rcand``, its
    part of the contact: a pinned or held particle moves only triangles). A particle faster than
    ``wake_speed`` (the sleep speed) wakes its candidates' fliers: resting paper on resting paper
    falls asleep. ``self_cand`` flags a flier with a candidate of its own paper, ``face_cand`` one
    whose triangles have candidates (the tiled sweep's order, step_tiled's paper_contact)."""
    j = wp.tid()
    v = vert_ids[j]
    f = vert_flier[v]
    p0 = x0[v]
    tf = wp.float64(dt)
    p1 = x1[v]
    g = wp.vec3(margin, margin, margin) + wp.vec3(1.0, 1.0, 1.0) * float(wp.length(v0[v]) * tf)
    q = wp.bvh_query_aabb(bvh, wp.min(wp.vec3(p0), wp.vec3(p1)) - g, wp.max(wp.vec3(p0), wp.vec3(p1)) + g)
    k = int(0)
    best, dist = no_candidates()
    h = wp.float64(margin)
    while wp.bvh_query_next(q, k):
        t = tri_ids[k]
        i = tris[t]
        ft = tri_flier[t]
        if ft == f:
            if folded[f] == 0:
                continue
            s = vstart[f]
            nx = flier_nx[f]
            if rest_neighbours(v, i[0], s, nx) or rest_neighbours(v, i[1], s, nx) or rest_neighbours(v, i[2], s, nx):
                continue
        reach = h + (wp.length(v0[v]) + wp.max(wp.length(v0[i[0]]), wp.max(wp.length(v0[i[1]]),
                                                                            wp.length(v0[i[2]])))) * tf
        e = wp.min(point_triangle(p0, x0[i[0]], x0[i[1]], x0[i[2]]),
                   point_triangle(p1, x1[i[0]], x1[i[1]], x1[i[2]]))
        if e > reach:
            continue
        s0 = face_distance(p0, x0[i[0]], x0[i[1]], x0[i[2]])
        over0 = s0[1] >= wp.float64(0.0) and s0[2] >= wp.float64(0.0) and s0[3] >= wp.float64(0.0)
        d0 = s0[0]
        below = d0 < wp.float64(0.0)
        if ft == f and d0 == wp.float64(0.0):
            continue
        if ft != f and not (over0 and wp.abs(d0) > wp.float64(0.5 * thickness)):
            # not clearly on one side at the start (paper on paper): the stacking order on the
            # board decides, as it does where the two lie flat
            below = flier_z[f] < flier_z[ft] or (flier_z[f] == flier_z[ft] and f < ft)
            if wp.cross(x0[i[1]] - x0[i[0]], x0[i[2]] - x0[i[0]])[2] < wp.float64(0.0):
                below = not below  # below in z is above a face turned away from the viewer
        code = 2 * t
        if below:
            code = code + 1  # it is kept below the face
        best, dist = insert_sorted(best, dist, code, e)
    for m in range(MAX_CANDIDATES):
        code = best[m]
        cand[v, m] = code
        if code >= 0:
            near[f] = 1
            t = code // 2
            ft = tri_flier[t]
            if ft == f:
                self_cand[f] = 1
            else:
                slot = wp.atomic_add(rcount, t, 1)
                if slot < MAX_CANDIDATES:
                    rcand[t, slot] = 2 * v + code % 2
                near[ft] = 1
                face_cand[ft] = 1
                if wp.length(v0[v]) > wp.float64(wake_speed):
                    wake[ft] = 1


@wp.func
def segment_params(p: wp.vec3d, q: wp.vec3d, r: wp.vec3d, s: wp.vec3d) -> wp.vec2d:
    """Parameters (u on pq, v on rs) of the closest points of segments pq and rs
    (collide.segment_closest), or (-1, -1) for parallel or degenerate ones: those meet paper by
    their ends, which the particles' contacts keep."""
    d1 = q - p
    d2 = s - r
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    b = wp.dot(d1, d2)
    if a <= wp.float64(1.0e-20) or e <= wp.float64(1.0e-20) or a * e - b * b <= wp.float64(1.0e-6) * a * e:
        return wp.vec2d(-1.0, -1.0)
    return segment_closest(p, q, r, s)


@wp.func
def edge_gap(a0: wp.vec3d, a1: wp.vec3d, b0: wp.vec3d, b1: wp.vec3d) -> wp.vec3d:
    """(signed distance of edge a's line from edge b's along the unit normal of a x b that faces
    the viewer (+z), u, v) at their closest points (segment_params); u = v = -1 where they are
    closest at an end of either (the distance is still the lines', which tells the side), and
    the distance 0 too where they are parallel."""
    uv = segment_params(a0, a1, b0, b1)
    u = uv[0]
    v = uv[1]
    if u == wp.float64(-1.0):
        return wp.vec3d(0.0, -1.0, -1.0)
    n = wp.normalize(wp.cross(a1 - a0, b1 - b0))
    if n[2] < wp.float64(0.0):  # toward the viewer: a side that does not turn over with the edges
        n = -n
    d = wp.dot(a0 - b0, n)  # of the two lines: the side one passes the other on, wherever they are closest
    if u <= wp.float64(0.0) or u >= wp.float64(1.0) or v <= wp.float64(0.0) or v >= wp.float64(1.0):
        return wp.vec3d(d, -1.0, -1.0)
    return wp.vec3d(d, u, v)


@wp.kernel
def find_edge_candidates(x0: wp.array(dtype=wp.vec3d), x1: wp.array(dtype=wp.vec3d), w: wp.array(dtype=wp.float64),
                         edges: wp.array(dtype=wp.vec2i), edge_ids: wp.array(dtype=int),
                         edge_flier: wp.array(dtype=int), folded: wp.array(dtype=int), vstart: wp.array(dtype=int),
                         flier_nx: wp.array(dtype=int), flier_z: wp.array(dtype=wp.float64), bvh: wp.uint64,
                         lower: wp.array(dtype=wp.vec3), upper: wp.array(dtype=wp.vec3), margin: float,
                         thickness: float, ecand: wp.array2d(dtype=int), near: wp.array(dtype=int),
                         self_cand: wp.array(dtype=int), face_cand: wp.array(dtype=int)):
    """Up to MAX_CANDIDATES edges (``edge_ids``, in ``bvh`` over their boxes ``lower``/``upper``)
    for each edge of the active fliers with a free end: edges of other fliers, or of its own
    folded flier outside its SELF_RING, that cross it within ``margin`` (their closest points
    inside both) at the frame's start or where both are headed, the nearest first. Each is kept
    on the side it starts on (where their closest points are at an end of one at the start:
    the side it is headed to) or, within ``thickness``, below the edge of a flier stacked above
    its own (``flier_z``); flags the flier in ``face_cand`` where the edge has candidates, and in
    ``self_cand`` where one is of its own paper."""
    j = wp.tid()
    k = edge_ids[j]
    e = edges[k]
    if w[e[0]] == wp.float64(0.0) and w[e[1]] == wp.float64(0.0):
        return
    f = edge_flier[k]
    q = wp.bvh_query_aabb(bvh, lower[j], upper[j])
    i = int(0)
    best, dist = no_candidates()
    h = wp.float64(margin)
    while wp.bvh_query_next(q, i):
        o = edge_ids[i]
        if o == k:
            continue
        g = edges[o]
        fo = edge_flier[o]
        if fo == f:
            if folded[f] == 0 or o < k:
                continue
            s = vstart[f]
            nx = flier_nx[f]
            if (rest_neighbours(e[0], g[0], s, nx) or rest_neighbours(e[0], g[1], s, nx)
                    or rest_neighbours(e[1], g[0], s, nx) or rest_neighbours(e[1], g[1], s, nx)):
                continue
        s0 = edge_gap(x0[e[0]], x0[e[1]], x0[g[0]], x0[g[1]])
        s1 = edge_gap(x1[e[0]], x1[e[1]], x1[g[0]], x1[g[1]])
        ok0 = s0[1] > wp.float64(0.0) and wp.abs(s0[0]) < h
        ok1 = s1[1] > wp.float64(0.0) and wp.abs(s1[0]) < h
        if not (ok0 or ok1):
            continue
        d0 = s0[0]
        if s0[1] <= wp.float64(0.0):
            d0 = s1[0]
        below = d0 < wp.float64(0.0)
        if fo != f and not (s0[1] > wp.float64(0.0) and wp.abs(d0) > wp.float64(thickness)):
            below = flier_z[f] < flier_z[fo] or (flier_z[f] == flier_z[fo] and f < fo)
        elif d0 == wp.float64(0.0):
            continue
        code = 2 * o
        if below:
            code = code + 1
        dd = wp.min(wp.abs(s0[0]) + wp.where(s0[1] > wp.float64(0.0), wp.float64(0.0), h),
                    wp.abs(s1[0]) + wp.where(s1[1] > wp.float64(0.0), wp.float64(0.0), h))
        best, dist = insert_sorted(best, dist, code, dd)
    for m in range(MAX_CANDIDATES):
        ecand[k, m] = best[m]
        if best[m] >= 0:
            if edge_flier[best[m] // 2] == f:
                self_cand[f] = 1
    if best[0] >= 0:
        near[f] = 1
        face_cand[f] = 1


@wp.func
def face_contact(x: wp.vec3d, dx: wp.vec3d, wx: wp.float64, a: wp.vec3d, b: wp.vec3d, c: wp.vec3d, da: wp.vec3d,
                 db: wp.vec3d, dc: wp.vec3d, wa: wp.float64, wb: wp.float64,
                 wc: wp.float64, below: int, gap: wp.float64, depth: wp.float64, mu: wp.float64, press: wp.float64,
                 own: bool):
    """The projection of particle ``x`` (inverse mass ``wx``, moved ``dx`` since the substep's
    start) out of triangle abc (``wa``..``wc``, moved ``da``..``dc``) to ``gap`` on its side: the
    side of the face's plane it is on at the substep's start, where it is off the plane there by
    more than SIDE_EPS of the gap (and, for a face of its ``own`` flier, over the face), else the
    candidate's (``below``: 1 under the face).

    Why the start's: a particle that came over the face from beside it, or that the frame's start
    left within half a thickness of it, was pushed through the face to the side the frame's start
    chose, and the fail-safe's impact zones caught it there in every substep. It is not better
    on every breeze: the demo with collisions at gust seeds 1-4, 12.3, 29.9, 16.1 and 11.5 %
    worst stretch before, 9.9, 2.2, 16.6 and 24.4 % with it; the gust over overlapping fliers
    6.05 -> 3.36 % (CPU, 2026-12-21). Why over the face for its own flier: a fold brings a
    particle round the border of its own sheet's face within a substep, and the plane's side
    beside the face pushed it back through (the strip crumpled onto the ledge: the fail-safe in
    91 of 120 frames, against 10, for the same stretch).

    ``(corr, share)``: the particle moves by ``share[0] corr`` and the triangle's vertices by
    ``-share[1..3] corr``; shares all zero where the particle is not over the face, or further
    than ``gap`` from it, or more than ``depth`` behind it. ``corr`` holds the push along the
    face's normal and the friction (``mu``) against the slip along it, for a load of the push and
    ``press`` (where the particle rests on the face, within twice the gap: what its floor on the
    board took of it this sweep, the push toward the board that paper on paper bears)."""
    zero = wp.float64(0.0)
    none = wp.vec4d(0.0, 0.0, 0.0, 0.0)
    fd = face_distance(x, a, b, c)
    slack = wp.float64(-FACE_SLACK)
    if fd[1] < slack or fd[2] < slack or fd[3] < slack:
        return wp.vec3d(), none  # not over the face: nothing on either side (the start's plane not needed)
    if wp.abs(fd[0]) >= depth and wp.abs(fd[0]) >= gap + gap:
        return wp.vec3d(), none  # too far in front of it to touch, or too deep behind, on either side
    side = wp.float64(1.0)
    if below == 1:
        side = wp.float64(-1.0)
    # off the face's plane at the substep's start, which the fail-safe left crossing-free: the side
    # of the plane it is on there (the kept side stands for particles in the plane, and for those
    # beside a face of their own flier)
    f0 = face_distance(x - dx, a - da, b - db, c - dc)
    over0 = f0[1] >= zero and f0[2] >= zero and f0[3] >= zero
    if wp.abs(f0[0]) > wp.float64(SIDE_EPS) * gap and (over0 or not own):
        side = wp.sign(f0[0])
    d = side * fd[0]
    if d <= -depth:
        return wp.vec3d(), none
    # on (or just beside) an edge or a corner of the face: the nearest point of the face takes it
    bw = wp.vec3d(wp.max(fd[1], zero), wp.max(fd[2], zero), wp.max(fd[3], zero))
    bw = bw / (bw[0] + bw[1] + bw[2])
    fd = wp.vec4d(fd[0], bw[0], bw[1], bw[2])
    push = wp.max(gap - d, zero)
    load = push
    if d < gap + gap:
        load = push + press
    if load == zero:
        return wp.vec3d(), none
    wt = fd[1] * fd[1] * wa + fd[2] * fd[2] * wb + fd[3] * fd[3] * wc
    wsum = wx + wt
    if wsum == zero:
        return wp.vec3d(), none
    n = wp.normalize(wp.cross(b - a, c - a)) * side
    rel = dx - (fd[1] * da + fd[2] * db + fd[3] * dc)  # the slip over the face since the substep's start
    slip = rel - wp.dot(rel, n) * n
    ls = wp.length(slip)
    corr = n * push
    if ls > zero:
        corr = corr - slip * wp.min(mu * load / ls, wp.float64(1.0))
    return corr, wp.vec4d(wx / wsum, fd[1] * wa / wsum, fd[2] * wb / wsum, fd[3] * wc / wsum)


@functools.cache
def contact_bodies(scalar, types):
    """``(particle, triangle, edge)``: the contacts' stage for one item of flier ``f`` in memory,
    as ``wp.func``s that every design's stage calls in its order: ``particle(f, q, g, m, s, c, p)``,
    particle ``q`` against its candidate triangles; ``triangle(f, t, g, m, s, c, p)``, the flier's
    triangle ``t`` (a collider index) against the other fliers' particles that have it as a
    candidate; ``edge(f, k, g, m, s, c, p)``, its edge ``k`` against its candidate edges (``g``:
    the flier's collider index). A particle's contacts with other fliers move it alone; those with
    its own folded flier, a triangle's and an edge's move the flier's other particles too."""
    GroupModel, GroupState, GroupControl, StepParams = types
    _, vec3, _ = vec_types(scalar)

    @wp.func
    def constants(p: StepParams):
        """(gap, depth, mu, zero): the contacts' settings in float64."""
        return wp.float64(p.contact_gap), wp.float64(p.contact_depth), wp.float64(p.contact_mu), wp.float64(0.0)

    @wp.func
    def particle(f: int, q: int, g: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        base = c.vstart[g]
        gap, depth, mu, zero = constants(p)
        zf = wp.float64(m.z_floor[f])
        wq = wp.float64(m.inv_mass[q, f])
        for k in range(wp.static(MAX_CANDIDATES)):
            code = c.cand[base + q, k]
            if code < 0:
                break
            tri = c.tris[code // 2]
            own = c.tri_flier[code // 2] == g
            ia = tri[0] - base
            ib = tri[1] - base
            ic = tri[2] - base
            x = wp.vec3d(s.pos[q, f])
            dx = x - wp.vec3d(s.prev[q, f])
            if own:
                a = wp.vec3d(s.pos[ia, f])
                b = wp.vec3d(s.pos[ib, f])
                cc = wp.vec3d(s.pos[ic, f])
                corr, share = face_contact(x, dx, wq, a, b, cc, a - wp.vec3d(s.prev[ia, f]),
                                           b - wp.vec3d(s.prev[ib, f]), cc - wp.vec3d(s.prev[ic, f]),
                                           wp.float64(m.inv_mass[ia, f]), wp.float64(m.inv_mass[ib, f]),
                                           wp.float64(m.inv_mass[ic, f]), code % 2, gap, depth, mu, zero, True)
                if share[0] > zero or share[1] + share[2] + share[3] > zero:
                    s.pos[q, f] = vec3(x + share[0] * corr)
                    s.pos[ia, f] = vec3(a - share[1] * corr)
                    s.pos[ib, f] = vec3(b - share[2] * corr)
                    s.pos[ic, f] = vec3(cc - share[3] * corr)
            else:
                a = c.obst_x[tri[0]]
                b = c.obst_x[tri[1]]
                cc = c.obst_x[tri[2]]
                corr, share = face_contact(x, dx, wq, a, b, cc, a - c.obst_q[tri[0]], b - c.obst_q[tri[1]],
                                           cc - c.obst_q[tri[2]], c.obst_w[tri[0]], c.obst_w[tri[1]],
                                           c.obst_w[tri[2]], code % 2, gap, depth, mu,
                                           wp.max(zf - x[2], zero) * wp.float64(1 - code % 2), False)
                if share[0] > zero:
                    s.pos[q, f] = vec3(x + share[0] * corr)

    @wp.func
    def triangle(f: int, t: int, g: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        base = c.vstart[g]
        gap, depth, mu, zero = constants(p)
        tri = c.tris[t]
        ia = tri[0] - base
        ib = tri[1] - base
        ic = tri[2] - base
        wa = wp.float64(m.inv_mass[ia, f])
        wb = wp.float64(m.inv_mass[ib, f])
        wc = wp.float64(m.inv_mass[ic, f])
        for k in range(wp.static(MAX_CANDIDATES)):
            code = c.rcand[t, k]
            if code < 0:
                break
            v = code // 2
            a = wp.vec3d(s.pos[ia, f])
            b = wp.vec3d(s.pos[ib, f])
            cc = wp.vec3d(s.pos[ic, f])
            x = c.obst_x[v]
            corr, share = face_contact(x, x - c.obst_q[v], c.obst_w[v], a, b, cc, a - wp.vec3d(s.prev[ia, f]),
                                       b - wp.vec3d(s.prev[ib, f]), cc - wp.vec3d(s.prev[ic, f]), wa, wb, wc,
                                       code % 2, gap, depth, mu,
                                       wp.max(c.flier_z[c.vert_flier[v]] - x[2], zero) * wp.float64(1 - code % 2),
                                       False)
            if share[1] + share[2] + share[3] > zero:
                s.pos[ia, f] = vec3(a - share[1] * corr)
                s.pos[ib, f] = vec3(b - share[2] * corr)
                s.pos[ic, f] = vec3(cc - share[3] * corr)

    @wp.func
    def edge(f: int, k: int, g: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        base = c.vstart[g]
        gap, depth, _mu, zero = constants(p)
        ed = c.edges[k]
        i0 = ed[0] - base
        i1 = ed[1] - base
        w0 = wp.float64(m.inv_mass[i0, f])
        w1 = wp.float64(m.inv_mass[i1, f])
        for j in range(wp.static(MAX_CANDIDATES)):
            code = c.ecand[k, j]
            if code < 0:
                break
            go = c.edges[code // 2]
            side = wp.float64(1.0)
            if code % 2 == 1:
                side = wp.float64(-1.0)
            own = c.edge_flier[code // 2] == g
            j0 = go[0] - base
            j1 = go[1] - base
            a0 = wp.vec3d(s.pos[i0, f])
            a1 = wp.vec3d(s.pos[i1, f])
            b0 = wp.vec3d()
            b1 = wp.vec3d()
            v0 = zero
            v1 = zero
            if own:
                b0 = wp.vec3d(s.pos[j0, f])
                b1 = wp.vec3d(s.pos[j1, f])
                v0 = wp.float64(m.inv_mass[j0, f])
                v1 = wp.float64(m.inv_mass[j1, f])
            else:
                b0 = c.obst_x[go[0]]
                b1 = c.obst_x[go[1]]
                v0 = c.obst_w[go[0]]
                v1 = c.obst_w[go[1]]
            eg = edge_gap(a0, a1, b0, b1)
            u = eg[1]
            if u <= zero:
                continue
            d = side * eg[0]
            if d >= gap or d <= -depth:
                continue
            r = eg[2]
            one = wp.float64(1.0)
            wsum = (one - u) * (one - u) * w0 + u * u * w1 + (one - r) * (one - r) * v0 + r * r * v1
            if wsum == zero:
                continue
            n = wp.normalize(wp.cross(a1 - a0, b1 - b0))
            if n[2] < zero:
                n = -n
            corr = n * (side * (gap - d) / wsum)
            s.pos[i0, f] = vec3(a0 + ((one - u) * w0) * corr)
            s.pos[i1, f] = vec3(a1 + (u * w1) * corr)
            if own:
                s.pos[j0, f] = vec3(b0 - ((one - r) * v0) * corr)
                s.pos[j1, f] = vec3(b1 - (r * v1) * corr)

    return particle, triangle, edge


@functools.cache
def contact_stages(scalar, types):
    """``{"paper_contact": ...}``: the generic design's stage of SWEEP (frame.py), as a
    ``stage(f, m, s, c, p)`` function of flier ``f`` in memory: :func:`contact_bodies` over its
    particles, then its triangles, then its edges, in order."""
    GroupModel, GroupState, GroupControl, StepParams = types
    particle, triangle, edge = contact_bodies(scalar, types)

    @wp.func
    def paper_contact(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        g = c.gid[f]
        if g < 0:
            return
        if c.near[g] == 0:
            return
        base = c.vstart[g]
        for q in range(m.nx * m.ny):
            if c.cand[base + q, 0] >= 0:
                particle(f, q, g, m, s, c, p)
        if c.face_cand[g] == 0:
            return
        for t in range(c.tstart[g], c.tstart[g + 1]):
            if c.rcand[t, 0] >= 0:
                triangle(f, t, g, m, s, c, p)
        for k in range(c.estart[g], c.estart[g + 1]):
            if c.ecand[k, 0] >= 0:
                edge(f, k, g, m, s, c, p)

    return {"paper_contact": paper_contact}
