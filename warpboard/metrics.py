"""Error and energy measures of a board, for tests, benchmarks and users' own scenes.

All functions read the board's current state; none of them changes it.
"""

from __future__ import annotations

import numpy as np

from . import grid


def constraint_strain(positions: np.ndarray, i: np.ndarray, j: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Relative length error ``(|x_j - x_i| - r) / r`` of each constraint.

    ``positions`` has shape (P, ..., 3) (particle first), ``i``/``j`` shape (C,), ``rest`` shape
    (C, ...) broadcastable against the batch dimensions. Returns shape (C, ...).
    """
    d = positions[j] - positions[i]
    length = np.sqrt(np.sum(np.asarray(d, dtype=np.float64) ** 2, axis=-1))
    return (length - rest) / rest


def stretch(board, kinds=grid.STRUCTURAL_KINDS + grid.SHEAR_KINDS) -> dict[str, float]:
    """Max and RMS of ``|l - l0| / l0`` over the structural and shear constraints of every
    flier on the board (dimensionless; 0.001 is 0.1 %). Zero for an empty board."""
    worst, sq, n = 0.0, 0.0, 0
    for group, slots, pos, _ in board._group_arrays():
        sel = np.isin(group.con_kind_np, kinds)
        ci, cj, ck = group.con_i_np[sel], group.con_j_np[sel], group.con_kind_np[sel]
        rest = group.rest_np[ck][:, slots].astype(np.float64)
        e = np.abs(constraint_strain(pos, ci, cj, rest))
        worst = max(worst, float(e.max(initial=0.0)))
        sq += float(np.sum(e * e))
        n += e.size
    return {"max": worst, "rms": float(np.sqrt(sq / n)) if n else 0.0}


def flier_stretch(board, flier, kinds=grid.STRUCTURAL_KINDS + grid.SHEAR_KINDS) -> dict[str, float]:
    """:func:`stretch` for one flier."""
    group = flier._group
    pos = board.positions(flier).reshape(-1, 3)
    sel = np.isin(group.con_kind_np, kinds)
    rest = group.rest_np[group.con_kind_np[sel], flier._slot].astype(np.float64)
    e = np.abs(constraint_strain(pos, group.con_i_np[sel], group.con_j_np[sel], rest))
    return {"max": float(e.max(initial=0.0)), "rms": float(np.sqrt(np.mean(e * e))) if e.size else 0.0}


def energy(board) -> dict[str, float]:
    """Kinetic, potential and constraint energy of every free particle on the board, J.

    Velocities are Verlet's ``(x - x_prev) / h`` over the last substep, a velocity at the
    middle of that substep, so the potential (gravity and the push toward the board) is taken at
    the same instant, the midpoint ``(x + x_prev) / 2``. This pairing is the discrete energy that
    position Verlet conserves exactly in free fall; pairing with ``x`` instead would make the
    measure swing by ``m g . v h / 2`` as a flier moves. Pinned and grabbed particles are left out.

    ``"constraint"`` is ``sum C^2 / (2 h^2 (w_i + w_j))`` over every constraint with error ``C``
    (m) between particles of inverse masses ``w_i``, ``w_j``: the kinetic energy that projecting
    the remaining error away in one substep would create. It is what a solver that does not
    converge stores in its constraints, like the elastic energy of a spring, and trades with the
    other two; a solver that holds the paper keeps it small. ``"total"`` is kinetic + potential.
    """
    cfg = board.config
    g = np.array([cfg.gravity[0], cfg.gravity[1], cfg.gravity[2] - cfg.push])
    h = cfg.substep_dt
    kin = pot = con = 0.0
    for group, slots, pos, prev in board._group_arrays():
        free = group.hold_count[:, slots] == 0
        w = np.where(free, group.base_inv_mass[:, slots].astype(np.float64), 0.0)
        m = np.where(free, 1.0 / group.base_inv_mass[:, slots].astype(np.float64), 0.0)
        x = pos.astype(np.float64)
        v = (x - prev) / h
        kin += float(0.5 * np.sum(m * np.sum(v * v, axis=-1)))
        pot += float(-np.sum(m * ((0.5 * (x + prev)) @ g)))
        ci, cj = group.con_i_np, group.con_j_np
        length = np.sqrt(np.sum((x[cj] - x[ci]) ** 2, axis=-1))
        c = length - group.rest_np[group.con_kind_np][:, slots].astype(np.float64)
        w_sum = w[ci] + w[cj]
        ok = w_sum > 0
        con += float(0.5 * np.sum(np.where(ok, c * c / (h * h * np.where(ok, w_sum, 1.0)), 0.0)))
    return {"kinetic": kin, "potential": pot, "constraint": con, "total": kin + pot}


def compound_pendulum_period(masses: np.ndarray, points: np.ndarray, pivot, gravity: float = 9.81) -> float:
    """Small-amplitude period ``T = 2 pi sqrt(I / (M g d))`` (s) of a rigid body of point
    masses ``masses`` (n,) at ``points`` (n, 2 or 3) swinging about ``pivot`` in their plane."""
    m = np.asarray(masses, dtype=np.float64).ravel()
    r = np.asarray(points, dtype=np.float64).reshape(len(m), -1)[:, :2] - np.asarray(pivot, dtype=np.float64)[:2]
    inertia = float(np.sum(m * np.sum(r * r, axis=1)))
    total = float(m.sum())
    d = float(np.linalg.norm((m[:, None] * r).sum(axis=0) / total))
    return 2.0 * np.pi * np.sqrt(inertia / (total * gravity * d))
