"""Paper-paper contact inside the sweeps (kernels/paper_contact.py) and the impact zones of the
continuous check (kernels/collide.py), with SimConfig(collisions=True)."""

import numpy as np
import pytest
import warp as wp

import warpboard as wb
from warpboard import gestures, scenes
from warpboard.kernels import collide


def _flat_board(pinned: bool):
    """A board laid flat (no gravity in its plane; the push toward it is gravity), with a sheet
    lying on another, the lower one pinned at its corners or loose."""
    cfg = wb.SimConfig(collisions=True, gravity=(0.0, 0.0, 0.0), push=9.81, lift=0.0)
    board = wb.Board(size=(2.0, 1.2), config=cfg, device="cpu")
    corners = [(0, 0), (1, 0), (0, 1), (1, 1)]
    low = board.add_flier((0.2, 0.2), (512, 512), center=(0.8, 0.6), pins=corners if pinned else [])
    top = board.add_flier((0.2, 0.2), (512, 512), center=(0.8, 0.6))
    return board, low, top


@pytest.mark.parametrize("pinned", [False, True])
def test_a_sheet_dragged_over_another_takes_it_along_by_friction_unless_it_is_pinned(pinned):
    board, low, top = _flat_board(pinned)
    board.step(5)
    start = board.positions(low).reshape(-1, 3).mean(axis=0)
    # the upper sheet dragged by its centre 0.3 m in 1 s
    player = gestures.Player(board, gestures.drag([(0.8 + 0.01 * k, 0.6) for k in range(31)], seconds=1.0, hold=0.0))
    for _ in range(70):
        player.apply_due()
        board.step()
        assert wb.penetrations(board) == {"self": 0, "between": 0}
    moved = board.positions(low).reshape(-1, 3).mean(axis=0) - start
    assert board.positions(top).reshape(-1, 3).mean(axis=0)[0] > 1.05  # the finger took the upper sheet on
    if pinned:
        assert np.abs(moved).max() < 1e-5
    else:
        # Coulomb friction (mu = 0.4 under 9.81 m/s^2) could bring it to the drag's 0.3 m/s within
        # 1.2 cm on this frictionless board, 28.8 cm of the drag's 30; the contacts, a sweep's
        # worth of the push a substep, carry it 14.2 cm (2026-12-21)
        assert 0.05 < moved[0] < 0.3 and abs(moved[1]) < 0.01
    assert wb.stretch(board)["max"] < 0.02


def test_paper_dragged_across_paper_is_pushed_aside_in_the_sweeps():
    """A flier dragged across a pinned one in the breeze: the sweeps' contacts keep the two apart
    in every frame, so the fail-safe never has to move paper, and the dragged paper stretches
    less than 2.5 times as much as without collisions, which let it pass through (1.6 % and
    2.5 % over 120 frames on 2026-12-21; stopping particles after the step took it to 702 %;
    issue 33 asks for 1.25 times)."""
    worst = {}
    for coll in (False, True):
        board, script = scenes.drag_across(wb.SimConfig(collisions=coll), device="cpu")
        player = gestures.Player(board, script)
        worst[coll] = 0.0
        for _ in range(90):
            player.apply_due()
            board.step()
            worst[coll] = max(worst[coll], wb.stretch(board)["max"])
            if coll:
                stats = board.collision_stats
                assert stats["stopped"] == 0 and stats["zoned"] == 0, stats
                assert wb.penetrations(board) == {"self": 0, "between": 0}
    assert worst[True] < 2.5 * worst[False]


def _zone_motion(x0, x1, w, box=(1.0, 1.0, 1.0)):
    """The impact zones' response (collide.zone_*) to one colliding pair of all of ``x0``'s four
    particles moving to ``x1`` over the frame, in a board's ``box``: their positions after it."""
    d = "cpu"
    n = len(x0)
    ids = wp.array(np.arange(n, dtype=np.int32), dtype=int, device=d)
    a = {k: wp.array(np.asarray(v, dtype=np.float64), dtype=wp.vec3d, device=d) for k, v in (("x0", x0), ("x1", x1))}
    wv = wp.array(np.asarray(w, dtype=np.float64), dtype=wp.float64, device=d)
    zone, root = wp.zeros(n, dtype=int, device=d), wp.zeros(n, dtype=int, device=d)
    wp.launch(collide.zone_reset, dim=n, inputs=[ids], outputs=[zone], device=d)
    pairs = wp.array(np.array([[0, 1, 2, 3]], dtype=np.int32), dtype=wp.vec4i, device=d)
    changed = wp.zeros(1, dtype=int, device=d)
    wp.launch(collide.zone_join, dim=1, inputs=[pairs, 1], outputs=[zone, changed], device=d)
    wp.launch(collide.zone_flatten, dim=n, inputs=[ids, zone], outputs=[root], device=d)
    mass, ang = wp.zeros(n, dtype=wp.float64, device=d), wp.zeros(n, dtype=wp.vec3d, device=d)
    mx, mv, fmove = (wp.zeros(n, dtype=wp.vec3d, device=d) for _ in range(3))
    members, fixed = wp.zeros(n, dtype=int, device=d), wp.zeros(n, dtype=int, device=d)
    inertia = wp.zeros(n, dtype=wp.mat33d, device=d)
    wp.launch(collide.zone_sums, dim=n, inputs=[ids, root, a["x0"], a["x1"], wv],
              outputs=[mass, mx, mv, members, fixed, fmove], device=d)
    wp.launch(collide.zone_moments, dim=n, inputs=[ids, root, a["x0"], a["x1"], wv, mass, mx, members],
              outputs=[ang, inertia], device=d)
    out = wp.array(a["x1"].numpy(), dtype=wp.vec3d, device=d)
    flags = [wp.zeros(n, dtype=int, device=d) for _ in range(4)]  # zoned, changed, dirty, out of the box
    wp.launch(collide.zone_move, dim=n, inputs=[ids, root, a["x0"], wv, mass, mx, mv, members, fixed, ang, inertia,
                                                fmove, a["x1"], wp.vec3d(*box), 0], outputs=[out, *flags],
              device=d)
    wp.launch(collide.zone_inside, dim=n, inputs=[ids, root, members, flags[3], a["x0"], wv, 0], outputs=[out],
              device=d)
    assert root.numpy().tolist() == [0] * n
    return out.numpy()


def test_an_impact_zone_moves_rigidly_and_keeps_its_momentum():
    rng = np.random.default_rng(3)
    x0 = rng.uniform(0.4, 0.6, (4, 3))
    x1 = x0 + rng.uniform(-0.01, 0.01, (4, 3))
    w = np.array([1.0, 2.0, 0.5, 4.0])
    out = _zone_motion(x0, x1, w)
    m = 1.0 / w
    dist = lambda x: np.linalg.norm(x[:, None] - x[None], axis=-1)  # noqa: E731
    assert np.allclose(dist(out), dist(x0), atol=1e-12)  # rigid
    assert np.allclose(m @ (out - x0), m @ (x1 - x0), atol=1e-12)  # the zone's momentum
    # a zone held by a pinned particle goes with it: here, it stays
    w[2] = 0.0
    x1[2] = x0[2]
    out = _zone_motion(x0, x1, w)
    assert np.allclose(out, x0, atol=1e-15)


def test_an_impact_zone_that_its_motion_takes_out_of_the_board_stays():
    """A rigid zone moving through the glass (z = 0.5 here) is not clamped particle by particle,
    which would bend it (and could fold it through itself): it stays where it started."""
    rng = np.random.default_rng(4)
    x0 = rng.uniform(0.4, 0.48, (4, 3))
    x1 = x0 + np.array([0.0, 0.0, 0.05])  # the two highest particles end beyond the glass
    w = np.ones(4)
    assert np.allclose(_zone_motion(x0, x1, w, box=(1.0, 1.0, 2.0)), x1, atol=1e-12)  # inside: moves on
    assert (x1[:, 2] > 0.5).any()
    assert np.allclose(_zone_motion(x0, x1, w, box=(1.0, 1.0, 0.5)), x0, atol=1e-15)


@pytest.mark.parametrize("scene", ["pull_out", "gust_overlap"])
def test_paper_meeting_paper_neither_passes_through_nor_freezes(scene):
    """The bottom of a stack of three pulled out from under a pinned top sheet, and four
    overlapping fliers in a gust: no crossing in any frame; the fail-safe settles every frame with
    impact zones, never with the last resort that sends whole fliers back (before impact zones
    stayed in the board's box, the gust's fliers pressed on the glass took it in 66 frames of 120);
    and the worst stretch stays within 3.5 and 1.5 times that of the run without collisions, where
    paper passes through paper (2.5 and 1.1 times, 2026-12-21; 2.5 and 2.0 times before a
    particle in contact kept the side of a face it is on at the substep's start; 10.9 and 2.9
    times before the stretch repair after the impact zones; 160 and 140 times when particles
    stopped short one by one over the frame; issue 33 asks for 1.25 times). That run sweeps no more than
    the sweeps in contact do (``sweep_tight``: past it a flier that no finger holds sweeps on
    while a sweep corrects by more than twice the tolerance, which took the gust's worst from
    2.97 % to 0.92 %)."""
    from warpboard.collisions import MAX_ROUNDS

    worst = {}
    tight = wb.SimConfig().sweep_tight
    for coll in (False, True):
        cfg = wb.SimConfig(collisions=True) if coll else wb.SimConfig(max_iterations=tight)
        board, script = scenes.SCENES[scene](cfg, device="cpu")
        player = gestures.Player(board, script) if script else None
        worst[coll] = 0.0
        for _ in range(120):
            if player is not None:
                player.apply_due()
            board.step()
            worst[coll] = max(worst[coll], wb.stretch(board)["max"])
            if coll:
                assert wb.penetrations(board) == {"self": 0, "between": 0}
                assert board.collision_stats["rounds"] < MAX_ROUNDS
    assert worst[True] < {"pull_out": 3.5, "gust_overlap": 1.5}[scene] * worst[False], worst


def test_a_frame_whose_motion_collides_unforeseen_is_stepped_again_with_contacts():
    """A strip pulled down onto the ledge by its top buckles and folds onto itself in a frame
    that the candidates did not foresee (its folds were not there at the frame's start). That
    frame is stepped again from its start, with the contacts its motion met and the fail-safe
    after every substep: the worst stretch stays within twice the collision-free run's (1.35
    times on 2026-12-21; impact zones over the whole frame's motion took it to 7.5 times)."""
    from warpboard import collisions

    worst, retried = {}, 0
    step = collisions.Collider.finish

    def finish(self):
        nonlocal retried
        step(self)
        retried += int(self.retry)

    for coll in (False, True):
        board, script = scenes.crumple(wb.SimConfig(collisions=coll), device="cpu")
        player = gestures.Player(board, script)
        worst[coll] = 0.0
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(collisions.Collider, "finish", finish)
            for _ in range(60):
                player.apply_due()
                board.step()
                worst[coll] = max(worst[coll], wb.stretch(board)["max"])
                if coll:
                    assert wb.penetrations(board) == {"self": 0, "between": 0}
    assert retried > 0
    assert worst[True] < 2.0 * worst[False], worst


def test_a_sheet_dropped_on_another_rests_a_thickness_above_it_and_both_sleep():
    """Resting paper on resting paper costs nothing: the contacts wake only paper that moving
    paper touches (faster than the sleep speed), so a stack falls asleep and the collision stage
    then has no flier to check."""
    board, low, top = _flat_board(pinned=False)
    x = board.positions(top).astype(np.float64)
    x[..., 0] += 0.05  # over three quarters of the lower sheet, 5 mm above it
    x[..., 2] += 0.005
    board.set_positions(top, x)
    for _ in range(240):
        board.step()
        assert wb.penetrations(board) == {"self": 0, "between": 0}
    assert board.is_asleep(low) and board.is_asleep(top)
    assert board.collision_stats["active"] == 0
    z_low, z_top = board.positions(low)[..., 2], board.positions(top)[..., 2]
    assert np.allclose(z_low, 0.0, atol=1e-7)
    assert np.allclose(z_top, board.config.thickness, atol=1e-7)


def test_the_stretch_repair_moves_only_free_paper_back_to_its_lengths():
    """collide.repair_accumulate/repair_apply, the repair after the impact zones: a chain of four
    particles stretched 20 % a pair from a particle that moved with its zone, and a pair
    stretched as much from a particle sent back, take their lengths back by their free particles
    alone; a pair that resists stretch only (the paper's shear diagonals) is left short."""
    x = np.array([[0.0, 0, 0], [1.2, 0, 0], [2.4, 0, 0], [3.6, 0, 0], [0, 1, 0], [1.2, 1, 0], [0, 2, 0], [0.5, 2, 0]])
    pairs = np.array([[0, 1], [1, 2], [2, 3], [4, 5], [6, 7]], dtype=np.int32)
    zoned = np.array([1, 0, 0, 0, 0, 0, 0, 0], dtype=np.int32)
    stopped = np.array([0, 0, 0, 0, 1, 0, 0, 0], dtype=np.int32)
    d = "cpu"
    x1 = wp.array(x, dtype=wp.vec3d, device=d)
    ids = wp.array(np.arange(8, dtype=np.int32), dtype=int, device=d)
    dx, count = wp.zeros(8, dtype=wp.vec3d, device=d), wp.zeros(8, dtype=int, device=d)
    changed, dirty = wp.zeros(8, dtype=int, device=d), wp.zeros(8, dtype=int, device=d)
    args = [wp.array(np.arange(5, dtype=np.int32), dtype=int, device=d), wp.array(pairs, dtype=wp.vec2i, device=d),
            wp.array(np.ones(5), dtype=wp.float64, device=d), wp.array([0, 0, 0, 0, 1], dtype=int, device=d), x1,
            wp.array(np.ones(8), dtype=wp.float64, device=d), wp.array(stopped, dtype=int, device=d),
            wp.array(zoned, dtype=int, device=d)]
    for _ in range(30):
        wp.launch(collide.repair_accumulate, dim=5, device=d, inputs=args, outputs=[dx, count])
        wp.launch(collide.repair_apply, dim=8, device=d, inputs=[ids, dx, count, wp.vec3d(9.0, 9.0, 9.0), 0],
                  outputs=[x1, changed, dirty])
    y = x1.numpy()
    assert y[0].tobytes() == x[0].tobytes() and y[4].tobytes() == x[4].tobytes()  # the zone's, the sent back
    assert np.array_equal(y[6:], x[6:])  # short, and resisting stretch only
    lengths = np.linalg.norm(y[pairs[:4, 1]] - y[pairs[:4, 0]], axis=1)
    assert np.abs(lengths - 1.0).max() < 0.02, lengths  # from 0.2 (Jacobi: 1.35 % after 30 passes)
    assert np.allclose(y[:6, 1:], x[:6, 1:], atol=0.0)  # along their lines
    assert changed.numpy().tolist() == [0, 1, 1, 1, 0, 1, 0, 0]


def test_a_zone_whose_pins_and_holds_move_apart_goes_back():
    """collide.zone_fixed_apart flags the zone of a pinned particle and a held one that moves (no
    rigid motion keeps both where they go), and not a zone whose two held particles move
    together (its free particles then translate with them)."""
    d = "cpu"
    # zone 0: particles 0 (pinned, still), 1 (held, moves 1 cm), 2 (free); zone 3: 3 and 4 held, moving
    # together, 5 free
    x0 = np.zeros((6, 3))
    xs = x0.copy()
    xs[1] = [0.01, 0.0, 0.0]
    xs[3] = xs[4] = [0.0, 0.02, 0.0]
    xs[2] = xs[5] = [0.005, 0.005, 0.0]
    w = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 1.0])
    root = np.array([0, 0, 0, 3, 3, 3], dtype=np.int32)
    members = np.zeros(6, dtype=np.int32)
    fixed = np.zeros(6, dtype=np.int32)
    fixed_move = np.zeros((6, 3))
    for v in range(6):
        members[root[v]] += 1
        if w[v] == 0.0:
            fixed[root[v]] += 1
            fixed_move[root[v]] += xs[v] - x0[v]
    back = wp.zeros(6, dtype=int, device=d)
    wp.launch(collide.zone_fixed_apart, dim=6, device=d,
              inputs=[wp.array(np.arange(6, dtype=np.int32), dtype=int, device=d), wp.array(root, dtype=int, device=d),
                      wp.array(x0, dtype=wp.vec3d, device=d), wp.array(xs, dtype=wp.vec3d, device=d),
                      wp.array(w, dtype=wp.float64, device=d), wp.array(members, dtype=int, device=d),
                      wp.array(fixed, dtype=int, device=d), wp.array(fixed_move, dtype=wp.vec3d, device=d), 1e-6],
              outputs=[back])
    assert back.numpy().tolist() == [1, 0, 0, 0, 0, 0]


def test_the_collider_s_recorded_launches_give_the_bits_of_plain_ones(monkeypatch):
    """collisions._Launches replays a recorded launch while its kernel, dimensions and arguments
    are the same: four overlapping fliers in a gust (contacts and the fail-safe in most frames)
    end with the same bits as with every launch a plain one, and the recorded run recorded far
    fewer launches than it made."""
    from warpboard import collisions

    calls = {"made": 0}
    made = collisions._Launches.__call__

    def counted(self, *args, **kwargs):
        calls["made"] += 1
        return made(self, *args, **kwargs)

    monkeypatch.setattr(collisions._Launches, "__call__", counted)

    def run(record):
        monkeypatch.setattr(collisions._Launches, "RECORD", record)
        board, _ = scenes.SCENES["gust_overlap"](wb.SimConfig(collisions=True), device="cpu")
        active = 0
        for _ in range(24):
            board.step()
            active = max(active, board.collision_stats["active"])
        return np.concatenate([board.positions(f).reshape(-1, 3) for f in board.fliers]), board, active

    recorded, board, active = run(True)
    made_recorded, calls["made"] = calls["made"], 0
    plain, _, _ = run(False)
    assert active > 0  # the frames had contacts
    assert 0 < len(board._collider.launch._cmds) < made_recorded / 10
    assert recorded.tobytes() == plain.tobytes()


@pytest.mark.parametrize("n", [7, 11, 18])
def test_the_tiled_contact_rows_hold_every_triangle_and_edge_once_in_the_generic_order(n):
    """step_tiled.contact_table: each triangle and edge of the grid in exactly one row of at most
    a block's lanes, no two items of a row sharing a particle, and each item in a row after those
    of the items before it (triangles, then edges) that share a particle with it: the rows in
    turn, each in parallel, are the generic loop's order for every particle."""
    from warpboard.families import families_for
    from warpboard.kernels import step_tiled
    from warpboard.model import topology

    topo = topology(n, n, tuple(families_for(wb.SimConfig())), False)
    table = step_tiled.contact_table(topo, topo.lanes, "cpu").numpy()
    items = [set(t) for t in np.asarray(topo.triangles).tolist()] + [set(e) for e in np.asarray(topo.edges).tolist()]
    assert table.shape[1] == topo.lanes
    row_of = {}
    for r, row in enumerate(table):
        members = [int(i) for i in row if i >= 0]
        for a in range(len(members)):
            for b in range(a + 1, len(members)):
                assert not (items[members[a]] & items[members[b]])
        for i in members:
            assert i not in row_of
            row_of[i] = r
    assert sorted(row_of) == list(range(len(items)))
    for i in range(len(items)):
        for j in range(i):
            if items[i] & items[j]:
                assert row_of[j] < row_of[i]


@pytest.mark.parametrize("scene,frames", [("gust_overlap", 24), ("crumple", 60)])
def test_contact_frames_on_the_tiled_design_give_the_generic_design_s_bits(scene, frames):
    """A frame with paper-paper contacts on the tiled design (step_tiled.tiled_step_kernel's
    split kernels, a lane per slot as CUDA runs them: fibers that switch at each barrier on the
    CPU) ends with the bits of the generic design's split kernels: the contacts' stage runs its
    particles, triangles and edges in the generic design's order (step_tiled.contact_table), a
    lane each where the flier's paper is not folded onto itself and on one lane where it is (the
    crumpled strip's frames with candidates of its own paper)."""
    def run(kernel):
        board, script = scenes.SCENES[scene](wb.SimConfig(collisions=True, kernel=kernel), device="cpu")
        player = gestures.Player(board, script) if script else None
        folded = 0
        for _ in range(frames):
            if player is not None:
                player.apply_due()
            board.step()
            folded += int(board._collider.self_cand.numpy().any())
        designs = {plan.design for plan in board.solver._contact_plans.values()}
        return np.concatenate([board.positions(f).reshape(-1, 3) for f in board.fliers]), designs, folded

    generic, generic_designs, folded = run("generic")
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    try:
        tiled, tiled_designs, _ = run("tiled")
    finally:
        wp.config.enable_cpu_blocks = saved
    assert generic_designs == {"generic"} and tiled_designs == {"tiled"}  # both ran contact frames
    assert (folded > 0) == (scene == "crumple")
    assert tiled.tobytes() == generic.tobytes()


@wp.kernel
def _add_into(a: wp.array(dtype=float), v: float, out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = out[i] + a[i] + v


def test_a_recorded_launch_replays_while_its_arguments_stay_and_is_forgotten_with_its_arrays():
    """collisions._Launches keys a launch by its kernel, dims, arrays (by identity) and numbers (by
    value): the same call replays one record, a new number or array records another, and
    forget() drops exactly the records of the arrays it names."""
    from warpboard import collisions

    launches = collisions._Launches("cpu")
    a, b = wp.array([1.0, 2.0], dtype=float, device="cpu"), wp.array([10.0, 20.0], dtype=float, device="cpu")
    out = wp.zeros(2, dtype=float, device="cpu")
    launches(_add_into, 2, [a, 0.5], [out])
    launches(_add_into, 2, [a, 0.5], [out])
    assert len(launches._cmds) == 1
    launches(_add_into, 2, [a, 0.25], [out])
    launches(_add_into, 2, [b, 0.5], [out])
    assert len(launches._cmds) == 3
    np.testing.assert_allclose(out.numpy(), [1.5 + 1.5 + 1.25 + 10.5, 2.5 + 2.5 + 2.25 + 20.5])
    launches.forget({id(a)})
    assert len(launches._cmds) == 1
    launches.forget({id(b)})
    assert not launches._cmds
