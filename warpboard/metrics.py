"""Error and energy measures of a board, for tests, benchmarks and users' own scenes.

All functions read the board's current state; none of them changes it.
"""

from __future__ import annotations

import numpy as np


def constraint_strain(positions: np.ndarray, i: np.ndarray, j: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Relative length error ``(|x_j - x_i| - r) / r`` of each constraint.

    ``positions`` has shape (P, ..., 3) (particle first), ``i``/``j`` shape (C,), ``rest`` shape
    (C, ...) broadcastable against the batch dimensions. Returns shape (C, ...).
    """
    d = positions[j] - positions[i]
    length = np.sqrt(np.sum(np.asarray(d, dtype=np.float64) ** 2, axis=-1))
    return (length - rest) / rest


def constraint_pairs(group, families=None, *, unilateral: bool = False):
    """The pairs ``(C, 2)`` and rest rows ``(C,)`` of a group's families named in ``families``
    (None: the stretch families, the paper's in-plane structural and shear ones); with
    ``unilateral``, also ``(C,)`` whether each belongs to a family that resists stretch only."""
    topo = group.topology
    pairs, rows = [np.zeros((0, 2), dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
    one_way = [np.zeros(0, dtype=bool)]
    for fam, index, r in zip(topo.families, topo.index, topo.rest_rows):
        if fam.stretch if families is None else fam.name in families:
            if fam.arity != 2:
                raise ValueError(f"family {fam.name!r} has {fam.arity} particles a constraint: its stretch is not "
                                 "a length's")
            pairs.append(index)
            rows.append(r)
            one_way.append(np.full(len(index), fam.unilateral))
    if unilateral:
        return np.concatenate(pairs), np.concatenate(rows), np.concatenate(one_way)
    return np.concatenate(pairs), np.concatenate(rows)


def family_strain(positions, pairs, rest, one_way) -> np.ndarray:
    """``|strain|`` of each pair (:func:`constraint_strain`), its stretch alone where ``one_way``
    (a family that resists stretch only: its shortening is the sheet bending, not an error)."""
    e = constraint_strain(positions, pairs[:, 0], pairs[:, 1], rest)
    mask = np.asarray(one_way).reshape((-1,) + (1,) * (e.ndim - 1))
    return np.where(mask, np.maximum(e, 0.0), np.abs(e))


def _check_names(families):
    if families is None:
        return None
    if isinstance(families, str):
        return (families,)
    return tuple(families)


def stretch(board, families=None) -> dict[str, float]:
    """Max and RMS of ``|l - l0| / l0`` over the stretch constraints (the paper's structural and
    shear families; or the families named in ``families``) of every flier on the board
    (dimensionless; 0.001 is 0.1 %); of a family that resists stretch only (the paper model's
    shear diagonals), its stretch ``max(l - l0, 0) / l0``. Zero for an empty board."""
    names = _check_names(families)
    worst, sq, n = 0.0, 0.0, 0
    for group, slots, pos, _ in board.group_positions():
        pairs, rows, one_way = constraint_pairs(group, names, unilateral=True)
        rest = group.rest_host[rows][:, slots].astype(np.float64)
        e = family_strain(pos, pairs, rest, one_way)
        worst = max(worst, float(e.max(initial=0.0)))
        sq += float(np.sum(e * e))
        n += e.size
    return {"max": worst, "rms": float(np.sqrt(sq / n)) if n else 0.0}


def flier_stretch(board, flier, families=None, positions=None) -> dict[str, float]:
    """:func:`stretch` for one flier (``positions``: its particles as the caller read them, (n, 3)
    or (ny, nx, 3); None: read from the board)."""
    group = board.model.groups[flier.key]
    pos = (board.positions(flier) if positions is None else np.asarray(positions)).reshape(-1, 3)
    pairs, rows, one_way = constraint_pairs(group, _check_names(families), unilateral=True)
    rest = group.rest_host[rows, flier.slot].astype(np.float64)
    e = family_strain(pos, pairs, rest, one_way)
    return {"max": float(e.max(initial=0.0)), "rms": float(np.sqrt(np.mean(e * e))) if e.size else 0.0}


def energy(board) -> dict[str, float]:
    """Kinetic, potential and constraint energy of every free particle on the board, J.

    Velocities are Verlet's ``(x - x_prev) / h`` over the last substep, a velocity at the
    middle of that substep, so the potential (gravity and the push toward the board) is taken at
    the same instant, the midpoint ``(x + x_prev) / 2``. This pairing is the discrete energy that
    position Verlet conserves exactly in free fall; pairing with ``x`` instead would make the
    measure swing by ``m g . v h / 2`` as a flier moves. Pinned and grabbed particles are left out.

    ``"constraint"`` is ``sum C^2 / (2 h^2 (w_i + w_j))`` over every constraint of a pair family
    (taken as a distance of rest length ``l0``) with error ``C = l - l0`` (m) between particles of
    inverse masses ``w_i``, ``w_j``: the kinetic energy that projecting the remaining error away
    in one substep would create. It is what a solver that does not converge stores in its
    constraints, like the elastic energy of a spring, and trades with the other two; a solver
    that holds the paper keeps it small. ``"bending"`` is the elastic energy of the linear
    families, ``sum k / 2 |C|^2`` (the paper model's curvature stencils, C = x_0 - 2 x_1 + x_2,
    and twisted cells, C = x_00 - x_10 - x_01 + x_11); 0 for the chords, whose bending chords count in
    ``"constraint"``. A creased flier's bending energy is that of its creased rest shape,
    ``sum k / 2 |C - r|^2`` (kernels/crease.py). ``"total"`` is kinetic + potential + bending.
    """
    cfg = board.config
    g = np.array([cfg.gravity[0], cfg.gravity[1], cfg.gravity[2] - cfg.push])
    kin = pot = con = bend = 0.0
    for group, slots, pos, prev in board.group_positions():
        h = group.h
        free = board.control.groups[group.key].hold_count[:, slots] == 0
        w = np.where(free, group.base_inv_mass[:, slots].astype(np.float64), 0.0)
        m = np.where(free, 1.0 / group.base_inv_mass[:, slots].astype(np.float64), 0.0)
        x = pos.astype(np.float64)
        v = (x - prev) / h
        kin += float(0.5 * np.sum(m * np.sum(v * v, axis=-1)))
        pot += float(-np.sum(m * ((0.5 * (x + prev)) @ g)))
        names = [f.name for f in group.topology.families if f.arity == 2]
        pairs, rows, one_way = constraint_pairs(group, names, unilateral=True)
        ci, cj = pairs[:, 0], pairs[:, 1]
        length = np.sqrt(np.sum((x[cj] - x[ci]) ** 2, axis=-1))
        c = length - group.rest_host[rows][:, slots].astype(np.float64)
        c = np.where(one_way[:, None], np.maximum(c, 0.0), c)  # a diagonal that resists stretch only
        w_sum = w[ci] + w[cj]
        ok = w_sum > 0
        con += float(0.5 * np.sum(np.where(ok, c * c / (h * h * np.where(ok, w_sum, 1.0)), 0.0)))
        topo = group.topology
        for k, fam in enumerate(topo.families):
            if fam.linear:  # k/2 |C|^2 with C = sum_a b_a x_a and k = 1 / (rest compliance)
                st = topo.index[k]
                curv = sum(wgt * x[st[:, i]] for i, wgt in enumerate(fam.coefficients))
                rest = group.rest_host[topo.rest_rows[k]][:, slots].astype(np.float64)
                bend += float(0.5 * np.sum(np.sum(curv * curv, axis=-1) / (rest * fam.compliance)))
        bend += _crease_energy(board.state.groups[group.key], group, slots, x)
    return {"kinetic": kin, "potential": pot, "constraint": con, "bending": bend, "total": kin + pot + bend}


def _crease_energy(state, group, slots, x) -> float:
    """What the creases (kernels/crease.py) change in the bending energy of a group's fliers in
    ``slots`` at positions ``x`` (particles, k, 3), J: sum_j k_j / 2 |C_j - r_j|^2 less
    sum_j k_j / 2 |C_j|^2 is -F . x + sum_j k_j / 2 |r_j|^2, |r_j| = |u0_j| L_j, with the force F
    and the offsets u0 of the frame's end (a constraint folded flat through, whose offset adds no
    force in that frame, is counted as if it did)."""
    if not state.creasing:
        return 0.0
    from .state import creasing_families

    topo = group.topology
    force = state.crease_force.numpy()[:, slots].astype(np.float64)
    offsets = state.creases.numpy()[:, slots].astype(np.float64)
    hinge = group.hinge_data(group.cell_host[0, slots].astype(np.float64), group.cell_host[1, slots].astype(np.float64))
    out, base = -float(np.sum(force * x)), 0
    for k, _, _ in creasing_families(topo):
        rows, fam = topo.rest_rows[k], topo.families[k]
        u0 = offsets[base:base + len(rows)]
        length = u0 * hinge[rows]
        out += float(0.5 * np.sum(length * length / (group.rest_host[rows][:, slots] * fam.compliance)))
        base += len(rows)
    return out


def compound_pendulum_period(masses: np.ndarray, points: np.ndarray, pivot, gravity: float = 9.81) -> float:
    """Small-amplitude period ``T = 2 pi sqrt(I / (M g d))`` (s) of a rigid body of point
    masses ``masses`` (n,) at ``points`` (n, 2 or 3) swinging about ``pivot`` in their plane."""
    m = np.asarray(masses, dtype=np.float64).ravel()
    r = np.asarray(points, dtype=np.float64).reshape(len(m), -1)[:, :2] - np.asarray(pivot, dtype=np.float64)[:2]
    inertia = float(np.sum(m * np.sum(r * r, axis=1)))
    total = float(m.sum())
    d = float(np.linalg.norm((m[:, None] * r).sum(axis=0) / total))
    return 2.0 * np.pi * np.sqrt(inertia / (total * gravity * d))


def segment_triangle_crossings(p, q, a, b, c, skip=None) -> np.ndarray:
    """Which segments ``p[e]-q[e]`` (E, 3) pass through the inside of which triangles ``a[t] b[t]
    c[t]`` (T, 3): a boolean (E, T) array, in float64. Touching (an end on the plane, or the
    crossing on an edge of the triangle) does not count. ``skip`` (E, T) masks pairs out."""
    p, q, a, b, c = (np.asarray(v, dtype=np.float64) for v in (p, q, a, b, c))
    n = np.cross(b - a, c - a)
    dp = np.einsum("etk,tk->et", p[:, None] - a[None], n)
    dq = np.einsum("etk,tk->et", q[:, None] - a[None], n)
    crosses = dp * dq < 0.0
    s = dp / np.where(crosses, dp - dq, 1.0)
    x = p[:, None] + s[..., None] * (q - p)[:, None] - a[None]
    e1, e2 = b - a, c - a
    d11, d12, d22 = (e1 * e1).sum(-1), (e1 * e2).sum(-1), (e2 * e2).sum(-1)
    x1, x2 = (x * e1[None]).sum(-1), (x * e2[None]).sum(-1)
    den = np.where(d11 * d22 - d12 * d12 > 0, d11 * d22 - d12 * d12, 1.0)
    u = (d22 * x1 - d12 * x2) / den
    v = (d11 * x2 - d12 * x1) / den
    hit = crosses & (u > 1e-9) & (v > 1e-9) & (u + v < 1.0 - 1e-9)
    if skip is not None:
        hit &= ~skip
    return hit


def penetrations(board) -> dict[str, int]:
    """Edges that pass through triangles, counted with plain NumPy (independent of the kernels):
    ``"self"`` within a flier (edge and triangle sharing no particle) and ``"between"`` two
    fliers whose bounding boxes overlap. Zero for paper that never passes through itself or
    through other paper."""
    meshes = []
    for group, slots, pos, _ in board.group_positions():
        tris, edges = group.topology.triangles, group.topology.edges
        shared = (edges[:, None, :, None] == tris[None, :, None, :]).any(axis=(2, 3))
        for k in range(len(slots)):
            x = pos[:, k].astype(np.float64)
            meshes.append((x, tris, edges, shared, x.min(axis=0), x.max(axis=0)))
    own = between = 0
    for i, (x, tris, edges, shared, lo, hi) in enumerate(meshes):
        own += int(segment_triangle_crossings(x[edges[:, 0]], x[edges[:, 1]], x[tris[:, 0]], x[tris[:, 1]],
                                              x[tris[:, 2]], skip=shared).sum())
        for j, (y, tris_j, edges_j, _, lo_j, hi_j) in enumerate(meshes):
            if j == i or (lo > hi_j).any() or (lo_j > hi).any():
                continue  # broad phase: boxes apart
            between += int(segment_triangle_crossings(x[edges[:, 0]], x[edges[:, 1]], y[tris_j[:, 0]], y[tris_j[:, 1]],
                                                      y[tris_j[:, 2]]).sum())
    return {"self": own, "between": between}
