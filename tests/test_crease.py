"""Creases (``SimConfig.crease_angle``, kernels/crease.py): paper folded past its elastic limit
keeps part of the fold. Checked against a NumPy reading of the same plastic law: the offsets'
yield, the force they put on the particles and the bending energy of the creased rest shape."""

import math

import numpy as np
import pytest
import warp as wp

import warpboard as wb
from warpboard.families import curvature_hinge, curvature_stencils, twist_cells, twist_hinge
from warpboard.kernels import crease
from warpboard.metrics import constraint_pairs
from warpboard.state import creasing_families

A4 = (0.210, 0.297)


def fold_and_release(config, seconds=3.0):
    """An A4 sheet on two top pins whose bottom-right corner a finger folds over toward the
    sheet's centre in half a second and holds for a quarter, then lets go; the board after
    ``seconds`` more, its flier, and the corner's position before the fold."""
    board = wb.Board(config=config, device="cpu")
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
    p = board.positions(f)
    corner, centre = p[0, -1].copy(), p[3, 3, :2].copy()
    g = board.grab(tuple(corner[:2]))
    for k in range(30):
        board.move_grab(g, tuple(corner[:2] + (centre - corner[:2]) * 0.8 * (k + 1) / 30))
        board.step()
    board.step(15)
    board.release(g)
    board.step(int(round(seconds / config.dt)))
    return board, f, corner


def numpy_normals(x, nx, ny):
    """Each particle's unit grid normal (central differences, one-sided at the edges), (n, 3)."""
    g = x.reshape(ny, nx, 3)
    c = np.arange(nx)
    r = np.arange(ny)
    u = g[:, np.minimum(c + 1, nx - 1)] - g[:, np.maximum(c - 1, 0)]
    v = g[np.minimum(r + 1, ny - 1)] - g[np.maximum(r - 1, 0)]
    n = np.cross(u, v).reshape(-1, 3)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(ln > 0, n / np.where(ln > 0, ln, 1.0), n)


def numpy_creases(board, flier):
    """The flier's creasing constraints as NumPy reads kernels/crease.py: a list per family of
    ``(C, normal n_j or nan where undefined, hinge L, stiffness k, offset u0)``."""
    gm, gs = board.model.groups[flier.key], board.state.groups[flier.key]
    topo = gm.topology
    x = board.positions(flier).reshape(-1, 3).astype(np.float64)
    normals = numpy_normals(x, gm.nx, gm.ny)
    dx, dy = gm.cell_host[0, [flier.slot]].astype(np.float64), gm.cell_host[1, [flier.slot]].astype(np.float64)
    hinge = gm.hinge_data(dx, dy)[:, 0]
    offsets = gs.creases.numpy()[:, flier.slot].astype(np.float64)
    out, base = [], 0
    for k, _, coefficients in creasing_families(topo):
        index, rows, fam = topo.index[k], topo.rest_rows[k], topo.families[k]
        c = sum(b * x[index[:, a]] for a, b in enumerate(coefficients))
        ns = normals[index].sum(axis=1)
        ln = np.linalg.norm(ns, axis=1, keepdims=True)
        n = np.where(ln > 0.5, ns / np.where(ln > 0.5, ln, 1.0), np.nan)
        stiff = 1.0 / (gm.rest_host[rows, flier.slot].astype(np.float64) * fam.compliance)
        out.append((index, coefficients, c, n, hinge[rows], stiff, offsets[base:base + len(index)]))
        base += len(index)
    return out


def test_a_folded_corner_stays_folded_and_paper_that_never_creases_flattens():
    board, f, corner = fold_and_release(wb.SimConfig(), seconds=10.0)
    flat, g, _ = fold_and_release(wb.SimConfig(crease_angle=0.0))
    assert board.state.groups[f.key].creased.numpy()[f.slot] == 1
    assert not flat.state.groups[g.key].creasing  # no crease arrays, no crease launch
    moved = float(np.linalg.norm(board.positions(f)[0, -1, :2] - corner[:2]))
    assert moved > 0.005  # a dog-ear: the corner stays turned in (by 0.8 cm on 2026-12-21)
    assert float(np.linalg.norm(flat.positions(g)[0, -1, :2] - corner[:2])) < 1e-3  # flat again
    assert board.status(f) == "asleep"  # at rest in its creased shape (its corner swings for seconds)
    assert wb.flier_stretch(board, f)["max"] < 0.01  # a crease bends the paper, it does not stretch it
    u0 = np.concatenate([c[-1] for c in numpy_creases(board, f)])
    assert 0 < np.count_nonzero(u0) < u0.size // 3  # along the fold only


def test_the_offsets_follow_the_plastic_law_and_their_force_is_the_creased_energy_gradient():
    """After each frame with the finger on the paper, unless the flier is stretched by more than
    CREASE_STRAIN: every offset within the yield of its hinge's angle, those that moved exactly
    at the yield; the crease force F_i = sum_j k_j b_ja u0_j L_j n_j
    (N) as NumPy sums it from the kernel's offsets and the frame's normals; and energy()'s bending
    term the creased rest shape's, sum_j k_j / 2 |C_j - u0_j L_j n_j|^2."""
    cfg = wb.SimConfig()
    board = wb.Board(config=cfg, device="cpu")
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
    p = board.positions(f)
    corner, centre = p[0, -1, :2].copy(), p[3, 3, :2].copy()
    g = board.grab(tuple(corner))
    yield_ = 2.0 * math.sin(0.5 * cfg.crease_angle)
    gm, gs = board.model.groups[f.key], board.state.groups[f.key]
    before = np.zeros(gs.creases.shape[0])
    at_yield = 0
    pairs, rows = constraint_pairs(gm)
    rest = gm.rest_host[rows, f.slot].astype(np.float64)
    open_frames = 0
    for k in range(40):  # the fold in 0.4 s, then held: paper the finger stretches does not yield
        board.move_grab(g, tuple(corner + (centre - corner) * 0.8 * min(k + 1, 24) / 24))
        board.step()
        fams = numpy_creases(board, f)
        u0 = np.concatenate([c[-1] for c in fams])
        u = np.concatenate([np.einsum("ij,ij->i", c, np.nan_to_num(n)) / hl for _, _, c, n, hl, _, _ in fams])
        defined = np.concatenate([np.isfinite(n[:, 0]) for _, _, _, n, _, _, _ in fams])
        x = board.positions(f).reshape(-1, 3).astype(np.float64)
        stretched = (np.linalg.norm(x[pairs[:, 1]] - x[pairs[:, 0]], axis=1) / rest - 1.0).max()
        if stretched > crease.CREASE_STRAIN * 1.01:  # a stretched flier does not yield
            assert (u0 == before).all()
        elif stretched < crease.CREASE_STRAIN * 0.99:
            open_frames += 1
            assert (np.abs(u - u0)[defined] <= yield_ + 1e-4).all()
            moved = defined & (u0 != before)
            assert np.allclose(np.abs(u - u0)[moved], yield_, atol=1e-4)
            at_yield += int(moved.sum())
        assert (u0[~defined] == before[~defined]).all()  # no normal: the offset keeps its value
        before = u0
    assert open_frames >= 10 and at_yield > 10
    force = np.zeros((gm.n, 3))
    energy = 0.0
    x = board.positions(f).reshape(-1, 3).astype(np.float64)
    for index, b, c, n, hl, stiff, u0 in numpy_creases(board, f):
        ok = np.isfinite(n[:, 0])
        r = np.where(ok[:, None], (u0 * hl)[:, None] * np.nan_to_num(n), 0.0)
        for a, ba in enumerate(b):
            np.add.at(force, index[:, a], (stiff * ba)[:, None] * r)
        energy += float(0.5 * np.sum(stiff * np.sum((c - r) ** 2, axis=1)))
    got = gs.crease_force.numpy()[:, f.slot].astype(np.float64)
    assert np.abs(force).max() > 1e-3
    assert np.allclose(got, force, rtol=1e-3, atol=1e-6 * np.abs(force).max())
    assert wb.energy(board)["bending"] == pytest.approx(energy, rel=1e-3)
    assert not np.allclose(x[:, 2], x[0, 2])  # the paper is folded up off the board


@pytest.mark.parametrize("angle", [0.3, 1.2])
def test_a_held_bend_under_the_yield_leaves_no_crease_and_past_it_one_of_the_excess(angle):
    """Rows of a 7x7 sheet bent into a cylinder about its columns, 0.3 rad a stencil (under the
    default yield) or 1.2 rad (over it), its positions set while a finger holds it: the offsets
    are 0, or (u - yield) along each row's stencils, u = 2 sin(angle / 2)."""
    cfg = wb.SimConfig(gravity=(0.0, 0.0, 0.0), push=0.0)
    board = wb.Board(config=cfg, device="cpu")
    f = board.add_flier((0.12, 0.12), (512, 512), center=(1.0, 0.6))
    s = 0.02
    t = np.arange(7) * angle  # the turning angle so far, along each row
    xs = np.concatenate([[0.0], np.cumsum(s * np.cos(t[:-1]))])
    zs = np.concatenate([[0.0], np.cumsum(s * np.sin(t[:-1]))])
    pos = np.zeros((7, 7, 3))
    pos[..., 0] = 0.9 + xs[None, :]
    pos[..., 1] = 0.55 + s * np.arange(7)[:, None]
    pos[..., 2] = 0.05 + zs[None, :]
    board.set_positions(f, pos)
    board.grab(tuple(pos[3, 3, :2]))
    assert board.status(f) == "held"
    gm, gs = board.model.groups[f.key], board.state.groups[f.key]
    plan = board.solver.plan(board.model, board.state, board.control)[f.key]
    # the crease stage alone, on the positions as set (a frame would move them first)
    wp.launch(plan.crease_kernel, dim=gm.capacity, device="cpu",
              inputs=[plan.m, plan.s, plan.params, gm.hinge, gs.creases, plan.crease_yield])
    fams = numpy_creases(board, f)
    yield_ = 2.0 * math.sin(0.5 * cfg.crease_angle)
    index, _, c, n, hl, _, u0 = fams[0]
    u = np.einsum("ij,ij->i", c, n) / hl
    along_rows = index[:, 1] - index[:, 0] == 1
    inside = along_rows & (index[:, 0] % 7 != 0) & (index[:, 2] % 7 != 6)  # normals of central differences
    assert np.abs(np.abs(u[inside]) - 2.0 * math.sin(0.5 * angle)).max() < 1e-4
    want = np.where(np.abs(u) > yield_, u - np.sign(u) * yield_, 0.0)
    assert np.abs(u0 - want).max() < 1e-5
    assert (np.abs(want[along_rows]) > 0).all() == (angle > cfg.crease_angle)
    assert np.abs(u0[~along_rows]).max() < 1e-6  # the columns stay straight
    assert np.abs(fams[1][-1]).max() < 1e-6  # a cylinder has no twist
    assert gs.creased.numpy()[f.slot] == (1 if angle > cfg.crease_angle else 0)


def test_a_new_flier_in_a_creased_fliers_slot_starts_with_no_crease():
    board, f, _ = fold_and_release(wb.SimConfig(), seconds=0.2)
    slot, key = f.slot, f.key
    board.remove_flier(f)
    g = board.add_flier(A4, (512, 512), center=(1.0, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
    assert (g.key, g.slot) == (key, slot)
    gs = board.state.groups[key]
    assert gs.creased.numpy()[slot] == 0
    assert not gs.creases.numpy()[:, slot].any() and not gs.crease_force.numpy()[:, slot].any()
    board.step(30)
    assert wb.flier_stretch(board, g)["max"] < 0.002  # it hangs flat


def test_the_hinge_lengths_turn_a_small_fold_into_its_angle():
    """C . n / L of a stencil bent by a small theta, and of a cell folded along its diagonal, is
    theta (what crease_angle is measured in)."""
    dx, dy, theta = 0.03, 0.02, 1e-3
    x = np.array([[0.0, 0.0, 0.0], [dx, 0.0, 0.0], [dx + dx * math.cos(theta), 0.0, dx * math.sin(theta)]])
    st = curvature_stencils(3, 1)[0]
    c = x[st[0]] - 2 * x[st[1]] + x[st[2]]
    assert c[2] / curvature_hinge(np.array([dx]), np.array([dy]))[0, 0] == pytest.approx(theta, rel=1e-3)
    cell = twist_cells(2, 2)[0]
    d = dx * dy / math.hypot(dx, dy)  # the far corner's distance from the diagonal through x10, x01
    q = np.array([[0.0, 0.0, 0.0], [dx, 0.0, 0.0], [0.0, dy, 0.0], [dx, dy, d * theta]])
    ct = q[cell[0]] - q[cell[1]] - q[cell[2]] + q[cell[3]]
    assert ct[2] / twist_hinge(np.array([dx]), np.array([dy]))[0] == pytest.approx(theta, rel=1e-3)


@pytest.mark.parametrize("value", [-0.1, 4.0, math.nan])
def test_a_bad_crease_angle_is_refused_by_name(value):
    with pytest.raises(ValueError, match="crease_angle"):
        wb.SimConfig(crease_angle=value)
