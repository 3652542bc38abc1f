"""Touch: picking (u, v) on flat, rotated, folded and overlapping fliers, and gesture scripts
(fold a corner, drag around a pin, two-finger twist, pin-tool taps) played deterministically."""

import math

import numpy as np
import pytest

import warpboard as wb
from warpboard import gestures as G
from warpboard import grid
from warpboard.scene import _ray_down
from conftest import A4, hanging_board


def angle_of(v):
    return math.degrees(math.atan2(v[1], v[0]))


def test_pick_on_a_rotated_flier_returns_the_rotated_uv():
    board = wb.Board(device="cpu")
    angle = 0.5
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.6), angle=angle)
    for du, dv in [(0.0, 0.0), (0.2, -0.3), (-0.4, 0.1)]:
        local = np.array([du * A4[0], dv * A4[1]])
        c, s = math.cos(angle), math.sin(angle)
        point = (1.0 + c * local[0] - s * local[1], 0.6 + s * local[0] + c * local[1])
        hit = board.pick(point)
        assert hit.flier is f and hit.side == "front"
        assert hit.uv == pytest.approx((0.5 + du, 0.5 + dv), abs=1e-5)


def test_pick_on_a_folded_sheet_returns_the_back_of_the_fold():
    """A 3x2 sheet of 1 m cells whose right column is folded back over the middle one, 1 cm up:
    a ray at x = 0.75 hits the folded cell first, from behind, at u = 0.75."""
    nx, ny = 3, 2
    pos = np.array([[0, 0, 0], [1, 0, 0], [0.5, 0, 0.01], [0, 1, 0], [1, 1, 0], [0.5, 1, 0.01]], dtype=np.float64)
    tris = grid.triangles(nx, ny)
    uvs = grid.uv_grid(nx, ny).reshape(-1, 2)
    uv, point, side = _ray_down(pos, tris, uvs, 0.75, 0.5)
    assert side == "back"
    assert uv == pytest.approx((0.75, 0.5), abs=1e-9)
    assert point[2] == pytest.approx(0.005, abs=1e-9)
    uv, point, side = _ray_down(pos, tris, uvs, 0.25, 0.5)  # beside the fold: the front of the sheet
    assert side == "front" and uv == pytest.approx((0.125, 0.5), abs=1e-9) and point[2] == 0.0
    assert _ray_down(pos, tris, uvs, 1.5, 0.5) is None


def test_fold_a_corner_lifts_it_over_the_flier_and_paper_that_does_not_crease_flattens_after_release():
    board, f = hanging_board(crease_angle=0.0)  # creasing paper keeps a dog-ear (test_crease.py)
    p = board.positions(f)
    corner, centre = p[0, -1, :2].copy(), p[3, 3, :2].copy()
    script = G.fold_corner(corner, centre, fraction=0.8)
    log = board.play(script[:-1], settle=0.1)  # everything but the finger lifting
    assert log[0]["result"] == f.id
    q = board.positions(f)
    assert q[0, -1, 2] >= board.config.lift - 1e-6  # lifted
    assert np.allclose(q[0, -1, :2], corner + 0.8 * (centre - corner), atol=1e-5)  # carried over the flier
    assert q[..., 2].max() > 0.05  # the paper between arches up over the flier
    board.play([G.Touch(0.0, "down", 5, (0.0, 0.0)), G.Touch(0.0, "up", 5, (0.0, 0.0))])  # an empty touch
    board.release(board.grabs[0])
    board.step(180)
    q = board.positions(f).reshape(-1, 3)
    z0 = board.model.groups[f.key].z_floor_host[f.slot]
    assert np.abs(q[:, 2] - z0).max() < 1e-3  # flat again, thanks to the bending constraints
    tris = grid.triangles(7, 7)
    a, b, c = q[tris[:, 0]], q[tris[:, 1]], q[tris[:, 2]]
    assert ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) > 0).all()


def test_dragging_the_free_corner_around_a_pin_rotates_the_flier():
    board = wb.Board(device="cpu", config=wb.SimConfig(damping=3.0))
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.6), pins=[(0.0, 1.0)])
    board.step(240)  # it swings down and comes to rest under its pin
    p = board.positions(f)
    pin, corner = p[-1, 0, :2].copy(), p[0, -1, :2].copy()
    before = angle_of(corner - pin)
    board.play(G.drag_around(corner, pin, math.radians(60.0), seconds=1.0, hold=0.3)[:-1], settle=0.1)
    after = angle_of(board.positions(f)[0, -1, :2] - pin)
    assert after - before == pytest.approx(60.0, abs=2.0)
    assert np.allclose(board.positions(f)[-1, 0, :2], pin)  # the pin held


def test_two_finger_twist_turns_an_unpinned_flier():
    """On a board lying flat (no gravity in its plane, like a table) a two-finger twist turns a
    loose flier as a whole about the fingers' midpoint."""
    board = wb.Board(device="cpu", config=wb.SimConfig(gravity=(0.0, 0.0, 0.0)))
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.6))
    p = board.positions(f)
    a, b = p[2, 1, :2].copy(), p[4, 5, :2].copy()
    log = board.play(G.twist(a, b, math.radians(30.0), seconds=1.0, hold=0.2)[:-2], settle=0.1)  # fingers down
    assert [e["result"] for e in log[:2]] == [f.id, f.id] and len(board.grabs) == 2
    q = board.positions(f)
    for r0, c0, r1, c1 in [(0, 0, 0, 6), (6, 0, 6, 6), (0, 0, 6, 0), (0, 6, 6, 6)]:  # its four edges
        turned = angle_of(q[r1, c1, :2] - q[r0, c0, :2]) - angle_of(p[r1, c1, :2] - p[r0, c0, :2])
        assert turned == pytest.approx(30.0, abs=3.0)


def test_pin_tool_taps_add_a_pin_at_the_touched_uv_and_remove_it():
    board = wb.Board(device="cpu")
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.6))
    point = (1.0 + A4[0] / 2 - 0.002, 0.6 + A4[1] / 2 - 0.002)  # just inside the top-right corner
    log = board.play(G.tap(point))
    assert log[0]["result"] == ("pin", f.id)
    (pin,) = board.pins
    assert pin.uv == pytest.approx((1.0, 1.0), abs=0.02) and pin.particle == (6, 6)
    board.step(30)
    log = board.play(G.tap((point[0] - 0.004, point[1] + 0.003)))  # a tap on the pin takes it out
    assert log[0]["result"] == ("unpin", f.id) and board.pins == [] and not pin.alive
    assert board.play(G.tap((0.2, 1.1)))[0]["result"] is None  # nothing there


def test_a_script_round_trips_through_json_and_plays_the_same_bits(tmp_path):
    def scene():
        board, f = hanging_board()
        p = board.positions(f)
        return board, f, G.fold_corner(p[0, -1, :2], p[3, 3, :2]) + G.tap((1.0, 0.7), t0=1.0)

    board, f, script = scene()
    path = tmp_path / "fold.json"
    G.save_script(script, path)
    assert G.load_script(path) == script
    board.play(path, settle=0.5)
    other, g, _ = scene()
    other.play(script, settle=0.5)
    assert board.positions(f).tobytes() == other.positions(g).tobytes()
    assert len(board.pins) == len(other.pins) == 3
    assert board.frame == other.frame == math.ceil(1.0 * 60) + 30


@pytest.mark.parametrize("events, text", [
    ([{"t": 0.0, "kind": "up", "finger": 0, "point": [1, 1]}], "without going down"),
    ([{"t": 0.0, "kind": "down", "finger": 0, "point": [1, 1]}, {"t": 0.1, "kind": "down", "finger": 0, "point": [1, 1]}],
     "already down"),
    ([{"t": 0.5, "kind": "down", "finger": 0, "point": [1, 1]}, {"t": 0.1, "kind": "up", "finger": 0, "point": [1, 1]}],
     "comes before"),
    ([{"t": 0.0, "kind": "press", "finger": 0, "point": [1, 1]}], "kind"),
    ([{"t": 0.0, "kind": "down", "finger": 0, "point": [1, 1], "tool": "hammer"}], "tool"),
    ([{"t": float("nan"), "kind": "down", "finger": 0, "point": [1, 1]}], "t"),
    ([{"t": 0.0, "kind": "down", "finger": 0, "point": [1, float("inf")]}], "point"),
    ([{"t": 0.0, "kind": "down", "finger": 0}], "bad fields"),
    (["down"], "must be a Touch"),
])
def test_bad_scripts_are_refused_before_anything_moves(events, text):
    board, f = hanging_board()
    before = board.positions(f).copy()
    with pytest.raises((ValueError, TypeError), match=text):
        board.play(events)
    assert board.frame == 0 and np.array_equal(board.positions(f), before)


def test_a_file_that_is_not_a_script_is_refused(tmp_path):
    path = tmp_path / "x.json"
    path.write_text("[1, 2]")
    with pytest.raises(ValueError, match="not a gesture script"):
        G.load_script(path)
    with pytest.raises(ValueError, match="does not exist"):
        G.save_script(G.tap((1, 1)), tmp_path / "missing" / "x.json")


def test_pick_with_the_device_broad_phase_matches_a_brute_force_search():
    """Many overlapping, rotated, swinging fliers: the pick (boxes tested on the device, only the
    fliers under the point read back) finds what a ray test against every flier finds."""
    rng = np.random.default_rng(4)
    board = wb.Board(size=(1.5, 1.0), device="cpu")
    for k in range(40):
        board.add_flier((0.2, 0.25), (512, 512) if k % 2 else (1024, 512), center=tuple(rng.uniform(0.2, 0.8, 2)),
                        angle=float(rng.uniform(-0.6, 0.6)), pins=[(0.0, 1.0)] if k % 3 else [])
    board.step(20)
    for point in rng.uniform((0.0, 0.0), (1.5, 1.0), (60, 2)):
        best = None
        for f in board.fliers:
            hit = _ray_down(board.positions(f).reshape(-1, 3), grid.triangles(f.shape[1], f.shape[0]),
                            grid.uv_grid(f.shape[1], f.shape[0]).reshape(-1, 2), *point)
            if hit is not None and (best is None or (hit[1][2], f.layer, f.id) > best[0]):
                best = ((hit[1][2], f.layer, f.id), f, hit)
        got = board.pick(tuple(point))
        if best is None:
            assert got is None
        else:
            assert got.flier is best[1] and got.uv == best[2][0] and got.side == best[2][2]


def test_a_drag_along_a_path_carries_a_loose_flier_to_its_end():
    """A hand down on a loose flier's centre, dragged along an L-shaped path and held: the flier's
    grabbed point ends at the path's end (lifted by ``lift``), and the events are timed evenly."""
    board = wb.Board(config=wb.SimConfig(), device="cpu")
    f = board.add_flier(A4, (512, 512), center=(0.6, 0.6))
    path = [(0.6, 0.6), (0.8, 0.6), (1.0, 0.6), (1.0, 0.7)]
    script = G.drag(path, seconds=0.6, hold=0.5)
    assert [e.kind for e in script] == ["down", "move", "move", "move", "up"]
    assert [e.t for e in script] == pytest.approx([0.0, 0.2, 0.4, 0.6, 1.1])
    player = G.Player(board, script)
    while board.time < 1.0:  # stop before the finger lifts
        player.apply_due()
        board.step()
    p = board.positions(f)
    centre = p[p.shape[0] // 2, p.shape[1] // 2]
    assert centre[:2] == pytest.approx((1.0, 0.7), abs=0.01)


@pytest.mark.parametrize("points, text", [([(0.5, 0.5)], "at least 2"), ([(0, 0), (1, float("nan"))], "points[1]"),
                                          ([(0, 0), (1, 1, 1)], "points[1]")])
def test_a_bad_drag_is_refused(points, text):
    with pytest.raises((ValueError, TypeError), match=text.replace("[", r"\[").replace("]", r"\]")):
        G.drag(points)
