"""Paper never passes through paper with SimConfig(collisions=True), judged by an independent
NumPy checker (wb.penetrations) on every frame of scripted scenes that do pass through without."""

import dataclasses
import os

import numpy as np
import pytest
import warp as wp

import warpboard as wb
from warpboard import gestures, scenes
from warpboard.kernels import collide

FRAMES = 120  # 2 s at 60 frames/s


def play(scene, collisions, frames=FRAMES, **cfg):
    cfg = {"model": "chords", **cfg}
    board, script = scenes.SCENES[scene](wb.SimConfig(collisions=collisions, **cfg))
    player = gestures.Player(board, script)
    per_frame = []
    for _ in range(frames):
        player.apply_due()
        board.step()
        pen = wb.penetrations(board)
        per_frame.append(pen["self"] + pen["between"])
        for f in board.fliers:  # and nothing is pushed behind the board or off it
            x = board.positions(f)
            assert np.isfinite(x).all() and (x[..., 2] >= 0.0).all()
            assert (x[..., 0] >= 0.0).all() and (x[..., 0] <= board.size[0]).all() and (x[..., 1] >= 0.0).all()
    return board, np.array(per_frame)


@pytest.mark.parametrize("scene, model", [("drag_across", "chords"), ("stack_drag", "chords"), ("crumple", "paper")])
def test_no_paper_passes_through_paper(scene, model):
    """Each scene passes paper through paper without collisions, and not with them. The crumpled
    strip runs the paper model: since a flier striking the frame stops as a body (4414964), the
    chords' strip no longer folds through itself on the ledge without collisions."""
    _, free = play(scene, False, model=model)
    board, guarded = play(scene, True, model=model)
    assert free.sum() > 0, "the scene must make paper pass through paper without collisions"
    assert guarded.max() == 0, f"penetrations at frames {np.flatnonzero(guarded).tolist()}"
    assert all(np.isfinite(board.positions(f)).all() for f in board.fliers)


def test_impact_zones_undo_a_frame_that_passed_through_paper():
    """One frame of ``drag_across`` kept in tests/data/collision_fold_frame.npz (its start and the
    step's end, before the collision stage, with the exact drag impulse of 2026-12-15): the step
    drags the A4 flier through the sheet below (13 crossings). The fail-safe must leave no
    crossing, with impact zones alone (moved rigidly from the start), not the last resort of
    sending whole fliers back."""
    from warpboard.collisions import Collider

    board, _ = scenes.SCENES["drag_across"](wb.SimConfig(model="chords", collisions=True))
    data = np.load(os.path.join(os.path.dirname(__file__), "data", "collision_fold_frame.npz"))

    def write(tag):
        for k, g in board.model.groups.items():
            key = f"{g.ny}x{g.nx}x{g.substeps}"
            board.state.groups[k].pos.assign(data[f"{tag}_pos_{key}"])
            board.state.groups[k].prev.assign(data[f"{tag}_prev_{key}"])
            g.inv_mass.assign(data[f"{tag}_w_{key}"])

    collider = Collider(board)
    write("start")
    assert wb.penetrations(board) == {"self": 0, "between": 0}
    collider.begin()
    write("stepped")
    assert wb.penetrations(board) == {"self": 0, "between": 13}
    collider.finish()
    stats = collider.stats
    assert stats["zoned"] > 0 and stats["stopped"] == 0
    assert wb.penetrations(board) == {"self": 0, "between": 0}


def test_stacking_order_is_kept():
    """At the defaults (the paper model), the dragged lower flier stays under the pinned upper one
    where they overlap, in every frame."""
    board, script = scenes.stack_drag(wb.SimConfig(collisions=True))
    player = gestures.Player(board, script)
    lower, upper = board.fliers
    went_under = False
    for _ in range(FRAMES):
        player.apply_due()
        board.step()
        assert wb.penetrations(board) == {"self": 0, "between": 0}
        under = board.positions(lower).reshape(-1, 3)
        inside = (np.abs(under[:, 0] - 1.0) < 0.13) & (np.abs(under[:, 1] - 0.6) < 0.08)
        went_under |= bool(inside.any())
        for x, y, _ in under[inside]:  # wherever it is under it, the upper flier is the one seen from above
            assert board.pick((float(x), float(y))).flier is upper
    assert went_under  # the lower flier was dragged under it


def test_collisions_cost_nothing_where_nothing_meets():
    """A fold that never brings paper near paper, and fliers far apart, give the same bits with
    and without collisions, and no flier takes part in the narrow phase."""
    a, pa = play("fold_over", True)
    b, pb = play("fold_over", False)
    assert pa.max() == pb.max() == 0
    assert a.positions(a.fliers[0]).tobytes() == b.positions(b.fliers[0]).tobytes()
    board = wb.Board(config=wb.SimConfig(model="chords", collisions=True))
    fliers = [board.add_flier((0.2, 0.2), (512, 512), center=(0.2 + 0.35 * k, 0.6)) for k in range(5)]
    for _ in range(20):  # falling toward the ledge side by side, flat: nothing to test
        board.step()
        assert board.collision_stats["active"] == 0
    assert all(board.positions(f)[..., 1].mean() < 0.55 for f in fliers)


def test_a_flier_that_touches_nothing_runs_as_without_collisions_while_its_group_is_in_contact():
    """Three A4 fliers of one group: a loose one dropped onto a pinned one (in contact in most
    frames) and a third swinging far from both. The far one runs the group's own design and is
    set aside while the pair sweeps in contact: its bits are those of the board without
    collisions, frame by frame, it never sweeps in contact, and the copies between sweeps never
    gather its particles (its part of the snapshot stays zero)."""
    def board_for(coll):
        board = wb.Board(config=wb.SimConfig(collisions=coll), device="cpu")
        board.add_flier(scenes.A4, (512, 512), center=(0.5, 0.6), pins=[(0, 1), (1, 1)])
        board.add_flier(scenes.A4, (512, 512), center=(0.55, 0.62))  # loose, on the pinned one
        board.add_flier(scenes.A4, (512, 512), center=(1.5, 0.6), pins=[(0, 1)])  # swings
        return board

    with_c, without = board_for(True), board_for(False)
    assert len({f.key for f in with_c.fliers}) == 1  # one group
    far = with_c.fliers[2]
    contact_frames = 0
    for _ in range(40):
        with_c.step()
        without.step()
        sweeping = with_c._collider.sweeping.numpy()
        contact_frames += int(sweeping[:2].any())
        assert sweeping[2] == 0
        assert with_c.positions(far).tobytes() == without.positions(without.fliers[2]).tobytes()
    assert contact_frames >= 30  # the pair swept in contact in most frames
    assert wb.penetrations(with_c) == {"self": 0, "between": 0}
    c = with_c._collider
    snap = c.xs.numpy()
    assert not snap[c.vstart[2]:c.vstart[3]].any() and snap[c.vstart[0]:c.vstart[2]].any()


def test_collisions_are_deterministic():
    a, _ = play("stack_drag", True, frames=60)
    b, _ = play("stack_drag", True, frames=60)
    for fa, fb in zip(a.fliers, b.fliers):
        assert a.positions(fa).tobytes() == b.positions(fb).tobytes()


def test_a_finger_slides_off_paper_that_other_paper_blocks():
    """``stack_drag`` at the defaults: the finger drags the lower sheet's free part, lifted,
    toward the upper sheet pinned over its other end, and on past it. The upper sheet's edge
    holds the lifted paper back: once the finger is more than its reach (``grab_radius``) ahead of
    the paper it held, it slides off (the grab ends, ``slipped``), and the paper, let go, is back
    within 0.5 % of its shape within half a second, through it all never through the other
    sheet. (Held on, the glide toward the finger collided in every substep and the whole sheet
    went back to its start: it stayed frozen 16-50 % stretched, the finger 28 cm ahead, until the
    finger let go.)"""
    board, script = scenes.stack_drag(wb.SimConfig(collisions=True))
    player = gestures.Player(board, script)
    slipped_at, grab = None, None
    for k in range(90):
        player.apply_due()
        grab = grab or player.fingers.get(0)
        board.step()
        assert wb.penetrations(board) == {"self": 0, "between": 0}
        if slipped_at is None and grab is not None and grab.slipped:
            slipped_at = k
        if slipped_at is not None and k >= slipped_at + 30:
            break
    assert slipped_at is not None and slipped_at < 30  # during the drag (it lasts 1 s, from frame 0)
    assert not grab.alive and not board.grabs
    assert wb.stretch(board)["max"] < 0.005


def test_contact_sweeps_stop_once_converged_to_the_same_bits(monkeypatch):
    """On the CPU a contact frame's substep stops sweeping once every flier in contact has met the
    tolerance (solver._GroupPlan.swept): fewer sweep launches, and the very positions of running
    every sweep to ``sweeps_max`` (where the later ones return at once)."""
    from warpboard import solver

    launched = []
    split = solver._GroupPlan.launch_split

    def counting(self, kind, it=0):
        launched.append(kind)
        split(self, kind, it)

    monkeypatch.setattr(solver._GroupPlan, "launch_split", counting)

    def run():
        launched.clear()
        board, script = scenes.card_slide(wb.SimConfig(collisions=True))
        board.step(30)
        return np.concatenate([board.positions(f).ravel() for f in board.fliers]), launched.count("sweep")

    early, early_sweeps = run()
    monkeypatch.setattr(solver._GroupPlan, "swept", lambda self, it: it + 1 >= self.params.sweeps_max)
    full, full_sweeps = run()
    assert early.tobytes() == full.tobytes()
    assert 0 < early_sweeps < full_sweeps


def test_moving_paper_wakes_sleeping_paper():
    board = wb.Board(config=wb.SimConfig(model="chords", collisions=True))
    low = board.add_flier((0.4, 0.3), (1024, 768), center=(1.0, 0.4), pins=[(0, 1), (1, 1), (0, 0), (1, 0)])
    board.step(60)
    assert board.is_asleep(low)
    board.add_flier((0.1, 0.6), (128, 1024), center=(0.6, 0.35))
    player = gestures.Player(board, scenes._drag((0.6, 0.6), (1.0, 0.5), 0.5, 0.8))
    woken = 0
    for _ in range(90):  # the strip is swung down over the sleeping sheet
        player.apply_due()
        board.step()
        assert wb.penetrations(board) == {"self": 0, "between": 0}
        woken += not board.is_asleep(low)
    assert woken > 0


@wp.kernel
def _times(p: wp.array(dtype=wp.vec3d), out: wp.array(dtype=wp.float64)):
    out[0] = collide.vertex_face_time(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7])
    out[1] = collide.edge_edge_time(p[8], p[9], p[10], p[11], p[12], p[13], p[14], p[15])


def _ccd(point, tri, edge_a, edge_b):
    pts = wp.array(np.array([*point, *tri, *edge_a, *edge_b], dtype=np.float64), dtype=wp.vec3d, device="cpu")
    out = wp.zeros(2, dtype=wp.float64, device="cpu")
    wp.launch(_times, dim=1, inputs=[pts, out], device="cpu")
    return out.numpy()


def test_continuous_check_finds_the_time_of_contact():
    tri = [(0, 0, 0), (0, 0, 0), (1, 0, 0), (1, 0, 0), (0, 1, 0), (0, 1, 0)]  # a static triangle in z = 0
    # a point falling from z = 0.3 to z = -0.1 over the frame meets it at t = 0.75; a horizontal
    # edge at z = 0.1 moving down to -0.3 meets a static one across it at t = 0.25
    t = _ccd([(0.2, 0.2, 0.3), (0.2, 0.2, -0.1)], tri,
             [(0.5, -1, 0.1), (0.5, -1, -0.3), (0.5, 1, 0.1), (0.5, 1, -0.3)],
             [(-1, 0, 0), (-1, 0, 0), (1, 0, 0), (1, 0, 0)])
    assert t == pytest.approx([0.75, 0.25], abs=1e-9)
    # passing beside the triangle, and edges that pass each other, meet nothing
    t = _ccd([(1.2, 1.2, 0.3), (1.2, 1.2, -0.1)], tri,
             [(2.5, -1, 0.1), (2.5, -1, -0.3), (2.5, 1, 0.1), (2.5, 1, -0.3)],
             [(-1, 0, 0), (-1, 0, 0), (1, 0, 0), (1, 0, 0)])
    assert (t == -1.0).all()
    # a triangle that rotates through a static point (the cubic's interior root)
    moving = [(0, 0, 0), (0, 0, 0), (1, 0, 0.5), (1, 0, -0.5), (0, 1, 0.5), (0, 1, -0.5)]
    t = _ccd([(0.25, 0.25, 0.0), (0.25, 0.25, 0.0)], moving, *[[(0, 0, 5)] * 2] * 2)
    assert t[0] == pytest.approx(0.5, abs=1e-9)


def test_collisions_must_be_a_bool():
    with pytest.raises(TypeError, match="collisions"):
        wb.SimConfig(model="chords", collisions=1)
    assert dataclasses.replace(wb.SimConfig(model="chords"), collisions=True).collisions
