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
    """Kinetic and potential energy of every free particle on the board, J.

    Velocities are Verlet's ``(x - x_prev) / h`` over the last substep. The potential counts
    gravity and the push toward the board. Pinned and grabbed particles are left out.
    """
    cfg = board.config
    g = np.array([cfg.gravity[0], cfg.gravity[1], cfg.gravity[2] - cfg.push])
    h = cfg.substep_dt
    kin = pot = 0.0
    for group, slots, pos, prev in board._group_arrays():
        free = group.hold_count[:, slots] == 0
        m = np.where(free, 1.0 / group.base_inv_mass[:, slots].astype(np.float64), 0.0)
        v = (pos.astype(np.float64) - prev) / h
        kin += float(0.5 * np.sum(m * np.sum(v * v, axis=-1)))
        pot += float(-np.sum(m * (pos.astype(np.float64) @ g)))
    return {"kinetic": kin, "potential": pot, "total": kin + pot}


def compound_pendulum_period(masses: np.ndarray, points: np.ndarray, pivot, gravity: float = 9.81) -> float:
    """Small-amplitude period ``T = 2 pi sqrt(I / (M g d))`` (s) of a rigid body of point
    masses ``masses`` (n,) at ``points`` (n, 2 or 3) swinging about ``pivot`` in their plane."""
    m = np.asarray(masses, dtype=np.float64).ravel()
    r = np.asarray(points, dtype=np.float64).reshape(len(m), -1)[:, :2] - np.asarray(pivot, dtype=np.float64)[:2]
    inertia = float(np.sum(m * np.sum(r * r, axis=1)))
    total = float(m.sum())
    d = float(np.linalg.norm((m[:, None] * r).sum(axis=0) / total))
    return 2.0 * np.pi * np.sqrt(inertia / (total * gravity * d))
