"""Physical behaviour of the core solver: rest, swing, release, fall, wind, determinism."""

import math

import numpy as np
import warp as wp
import pytest

import warpboard as wb
from conftest import A4, assert_finite, carried, hanging_board, previous_positions
from warpboard.kernels.wind import vertex_triangles


def centre_of_mass(board, f):
    m = board.masses(f).ravel()
    p = board.positions(f).reshape(-1, 3).astype(np.float64)
    return (m[:, None] * p).sum(axis=0) / m.sum()


def test_pinned_flier_rests_flat_with_small_stretch(device):
    board, f = hanging_board(device, model="chords")
    board.step(240)  # 4 s
    p = board.positions(f)
    assert np.abs(p[..., 2]).max() < 1e-3
    s = wb.stretch(board)
    # measured 2026-12-13 on cpu with the defaults (3 substeps x 4 sweeps, approximate sqrt):
    # max 0.0129, rms 0.0033 (the seed's 1 x 15: max 0.0178, rms 0.0046) -- a flier hanging from
    # two corners stretches most next to the pins.
    assert s["max"] < 0.016
    assert s["rms"] < 0.004
    # at rest: nothing moves any more
    assert np.abs(board.velocities(f)).max() < 1e-3
    assert_finite(board)


@pytest.mark.parametrize("sqrt", ["approx", "exact"])
def test_in_plane_swing_period_matches_compound_pendulum(sqrt):
    from warpboard.accuracy import swing_error

    r = swing_error(wb.SimConfig(model="chords", sqrt=sqrt), periods=8)  # zero damping and push, released at 10 degrees
    # finite amplitude (10 deg) lengthens the period by ~0.2 %; 3 % is the bound
    assert abs(r["period_error"]) < 0.03
    assert r["rigid_period"] == pytest.approx(0.99, abs=0.02)  # A4 from a corner: 2 pi sqrt(2 sqrt(w^2+h^2) / 3g)
    assert 0.05 < r["amplitude_kept"] <= 1.01  # it still swings after 8 periods, and gains nothing


def test_release_after_grab_swings_back_under_the_pins(device):
    board, f = hanging_board(device, model="chords")
    board.step(60)
    rest = centre_of_mass(board, f)
    p = board.positions(f)
    bottom_mid = p[0, 3, :2]
    g = board.grab(tuple(bottom_mid))
    assert g is not None and g.flier is f
    for k in range(30):  # drag the bottom edge 15 cm to the right and a little up
        board.move_grab(g, (bottom_mid[0] + 0.005 * (k + 1), bottom_mid[1] + 0.002 * (k + 1)))
        board.step()
    lifted = board.positions(f)[0, 3]
    assert lifted[2] == pytest.approx(board.config.lift, abs=1e-6)  # the finger lifts it
    displaced = centre_of_mass(board, f)
    assert displaced[0] - rest[0] > 0.03
    board.release(g)
    xs = []
    for _ in range(360):
        board.step()
        xs.append(centre_of_mass(board, f)[0])
    xs = np.array(xs) - rest[0]
    assert xs.min() < -0.005  # it swings through to the other side
    assert abs(xs[-1]) < 2e-3  # and settles back under its pins
    assert np.abs(board.positions(f)[..., 2]).max() < 1e-3
    assert_finite(board)


@pytest.mark.parametrize("kernel", ["generic", "unrolled", "tiled"])
@pytest.mark.parametrize("dt, iterations", [(1 / 75, 30), (1 / 29, 21)])
def test_a_small_flier_landing_fast_on_the_ledge_stops_whole_instead_of_crushing(kernel, dt, iterations):
    """A 1 cm flier falls 0.6 m and lands on the ledge at 3.4 m/s: 4.5 cm in a substep of 1/75 s,
    four times its size. Stopped particle by particle, all its rows would end on the ledge's line
    (a flier squashed 45 % short, with no direction left to open along; it then stood out of the
    board, on its edge); at 1/29 s gravity alone moves it 1.2 cm a substep, so it was crushed
    again on every step of its rest. It stops whole, its rows apart, and rests on the ledge in
    shape (with the shape restore off: this is the contact's work)."""
    solver = "colored" if kernel == "tiled" else "gauss-seidel"
    board = wb.Board(config=wb.SimConfig(model="chords", dt=dt, substeps=1, iterations=iterations, kernel=kernel, solver=solver,
                                         restore_strain=0.0), device="cpu")
    f = board.add_flier((0.01, 0.01), (1, 1), center=(1.0, 0.6), angle=0.3)
    worst, fastest = 0.0, 0.0
    for _ in range(round(1.0 / dt)):
        board.step()
        worst = max(worst, wb.flier_stretch(board, f)["rms"])
        fastest = max(fastest, float(np.abs(board.velocities(f)[..., 1]).max()))
    assert fastest * dt > 0.02  # it did land fast: more than twice its size in a substep
    assert board.positions(f)[..., 1].min() == 0.0  # on the ledge
    assert worst < 0.05, worst
    assert wb.flier_stretch(board, f)["rms"] < 0.01


@pytest.mark.parametrize("angle", [0.0, 0.3])
def test_a_sheet_dropped_on_the_ledge_keeps_its_shape_and_lies_down(angle):
    """An A4 sheet dropped 0.3 m onto the ledge, flat or landing on a corner (0.3 rad): the rows
    still falling do not run into those stopped (its worst strain stays under 5 %; with half a
    cell of reach allowed before the flier stopped whole, the corner cell was squashed by 22 %),
    and the tilted one still topples and comes to rest lying on the ledge, asleep."""
    board = wb.Board(config=wb.SimConfig(), device="cpu")
    f = board.add_flier(A4, (512, 512), center=(1.0, A4[1] / 2 + 0.01 + 0.3), angle=angle)
    worst = 0.0
    for _ in range(240):
        board.step()
        worst = max(worst, wb.flier_stretch(board, f)["max"])
    assert worst < 0.05, worst
    assert np.abs(board.positions(f)[0, :, 1]).max() < 1e-3  # its bottom row along the ledge
    assert board.is_asleep(f)


def test_a_sheet_swinging_flat_into_the_frame_stops_as_a_body():
    """An A5 sheet on one pin at its top centre, flat on the board, turns about the pin at 12 rad/s:
    its bottom corner strikes the frame's left side at 2.6 m/s, 6 mm a substep, a quarter of a
    cell. The whole sheet stops at the impact and keeps its shape (its worst strain stays under
    0.2 %). Stopped by moving each particle back out of the side by the corner's depth, which
    stops a translation but not a turn, its bottom row was pressed 5.6 % short (2.3 % at 8 rad/s;
    the demo's breeze showed 21 %)."""
    board = wb.Board(device="cpu")
    f = board.add_flier((0.148, 0.210), (1024, 1024), center=(0.12, 0.6), pins=[(0.5, 1.0)])
    x = board.positions(f).astype(np.float64)
    r = x - x[-1, x.shape[1] // 2]  # from the pin
    omega, h = -12.0, board.model.groups[f.key].h
    v = np.stack([-omega * r[..., 1], omega * r[..., 0], np.zeros_like(r[..., 0])], axis=-1)
    board.set_positions(f, x.astype(np.float32), (x - v * h).astype(np.float32))
    worst, nearest = 0.0, 1.0
    for _ in range(30):
        board.step()
        worst = max(worst, wb.flier_stretch(board, f)["max"])
        nearest = min(nearest, float(board.positions(f)[..., 0].min()))
    assert np.abs(v[..., 0]).max() > 2.5
    assert nearest < 1e-3  # it reached the side
    assert worst < 0.002, worst
    assert np.abs(board.positions(f)[..., 2]).max() < 1e-3  # flat on the board all along
    assert_finite(board)


@pytest.mark.parametrize("kernel", ["generic", "unrolled", "tiled"])
def test_paper_far_from_the_origin_falls_and_slows_at_any_substep(kernel):
    """At 1/240 s in 50 substeps gravity moves paper 6.8e-8 m a substep, under half the float32
    spacing at 3.5 m (2.4e-7 m), and the damping (2/s) takes 0.06 of a spacing a substep off a
    flier sliding at 1 m/s: each move rounded alone, paper there hung in the air and kept its
    speed. The group carries each move's rounding to the next (kernels/integrate.py): the flier
    falls as g/d (t - (1 - e^-dt)/d), to 0.5 %, and slows as e^-dt."""
    d, t = 2.0, 0.25
    solver = "colored" if kernel == "tiled" else "gauss-seidel"
    cfg = wb.SimConfig(model="chords", dt=1 / 240, substeps=50, iterations=2, damping=d, kernel=kernel, solver=solver)
    board = wb.Board(size=(4.2, 4.2), config=cfg, device="cpu")
    f = board.add_flier(A4, (64, 64), center=(1.0, 3.5))
    fresh = wb.Board(device="cpu")
    assert carried(board, f) and not carried(fresh, fresh.add_flier(A4, (512, 512), (1.0, 0.6)))
    prev = previous_positions(board, f).copy()
    prev[..., 0] -= 1.0 * board.model.groups[f.key].h  # flung along the board at 1 m/s
    board.set_positions(f, board.positions(f), prev)
    start = centre_of_mass(board, f)
    board.step(round(t / cfg.dt))
    g = 9.81
    drop = start[1] - centre_of_mass(board, f)[1]
    v = board.velocities(f).reshape(-1, 3).mean(axis=0)
    assert drop == pytest.approx(g / d * (t - (1.0 - math.exp(-d * t)) / d), rel=5e-3)
    assert -v[1] == pytest.approx(g / d * (1.0 - math.exp(-d * t)), rel=5e-3)
    assert v[0] == pytest.approx(math.exp(-d * t), rel=1e-2)


def test_a_carried_flier_in_a_reused_slot_moves_as_on_a_fresh_board():
    """A flier added in the slot of a removed one starts with no carry (kernels/integrate.py): it
    moves to the same bits as the same flier on a fresh board."""
    cfg = wb.SimConfig(model="chords", dt=1 / 240, substeps=50, iterations=2)

    def run(reuse):
        board = wb.Board(size=(4.2, 4.2), config=cfg, device="cpu")
        if reuse:
            old = board.add_flier(A4, (64, 64), center=(3.0, 3.9), angle=0.7)
            board.step(30)
            board.remove_flier(old)
        f = board.add_flier(A4, (64, 64), center=(1.0, 3.5))
        assert carried(board, f) and f.slot == 0
        board.step(30)
        return board.positions(f)

    assert run(True).tobytes() == run(False).tobytes()


def test_a_finger_dragged_off_the_board_stops_the_paper_at_the_edge_in_shape():
    """A 1 cm flier is smaller than a finger's reach (grab_radius, 2 cm): the grab holds all of
    it. Dragged past the ledge and the side, it stops at the corner with its shape kept (each held
    particle clipped to the frame would squash it into a line along the ledge, 45 % short, where
    nothing could open it again); let go, it rests as a twin standing on the ledge from the start
    does (at 1/180 s substeps gravity moves paper 0.3 mm a substep, a tenth of this flier's cell:
    the solver leaves it 3.7 % short standing on the ledge)."""
    board = wb.Board(device="cpu")
    f = board.add_flier((0.01, 0.01), (1, 1), center=(0.5, 0.5))
    twin = board.add_flier((0.01, 0.01), (1, 1), center=(1.5, 0.005))  # standing on the ledge
    grab = board.grab((0.5, 0.5))
    assert len(grab.particles) == 16
    start = board.positions(f)[..., :2].reshape(-1, 2).astype(np.float64)
    for point in ((0.3, -1.0), (-1.0, -1.0)):
        board.move_grab(grab, point)
        board.step()
        held = board.positions(f)[..., :2].reshape(-1, 2).astype(np.float64)
        np.testing.assert_allclose(held - held[0], start - start[0], atol=1e-6)  # moved as one piece
        assert held.min() == pytest.approx(0.0, abs=1e-7)  # against the ledge (and then the side too)
    assert board.positions(f)[..., :2].min(axis=(0, 1)) == pytest.approx((0.0, 0.0), abs=1e-7)
    board.release(grab)
    board.step(60)
    # on the ledge: exactly, or (the paper model's bending step moves the whole stiff 1 cm card
    # within a substep's balance of load and bending) within a tenth of its thickness
    assert 0.0 <= board.positions(twin)[..., 1].min() <= 0.1 * board.config.thickness
    resting = wb.flier_stretch(board, twin)["rms"]
    assert wb.flier_stretch(board, f)["rms"] <= 1.1 * resting + 1e-4, resting


def test_unpinning_every_pin_makes_it_fall_onto_the_ledge(device):
    board, f = hanging_board(device, model="chords")
    board.step(30)
    y0 = centre_of_mass(board, f)[1]
    for pin in board.pins:
        board.unpin(pin)
    assert board.pins == []
    board.step(10)
    assert centre_of_mass(board, f)[1] < y0 - 0.01
    board.step(600)
    p = board.positions(f)
    assert p[..., 1].min() == pytest.approx(0.0, abs=1e-4)  # resting on the ledge
    assert p[..., 1].max() < y0  # nothing bounced back up
    assert (p[..., 2] >= 0).all()
    assert np.abs(board.velocities(f)).max() < 0.05
    assert_finite(board)


def test_wind_riffles_a_pinned_flier_and_no_wind_keeps_it_flat():
    cfg = wb.SimConfig(model="chords", wind=wb.Wind(velocity=(3.0, 0.0, 0.5), gust=0.8, seed=3))
    windy, f = hanging_board(config=cfg)
    calm, g = hanging_board(model="chords")
    zs = []
    for _ in range(120):
        windy.step()
        calm.step()
        zs.append(np.abs(windy.positions(f)[..., 2]).max())
    assert max(zs) > 0.005  # lifted off the board by the gusts
    assert np.std(zs[60:]) > 1e-4  # and it keeps moving
    assert np.abs(calm.positions(g)[..., 2]).max() == 0.0
    assert_finite(windy)


def test_set_wind_none_stops_wind_work():
    board, f = hanging_board(config=wb.SimConfig(model="chords", wind=wb.Wind(velocity=(2.0, 0.0, 1.0))))
    board.step(30)
    board.set_wind(None)
    assert board.config.wind is None
    board.step(400)
    assert np.abs(board.positions(f)[..., 2]).max() < 1e-3


def _scripted_scene(device):
    board = wb.Board(config=wb.SimConfig(model="chords", wind=wb.Wind(velocity=(2.0, 0.5, 0.3), seed=7)), device=device)
    board.add_flier(A4, (512, 512), center=(0.5, 0.6), angle=0.1, pins=[(0.5, 1.0)])
    board.add_flier((0.3, 0.2), (1024, 700), center=(1.2, 0.5), pins=[(0, 1), (1, 1)])
    board.step(20)
    g = board.grab((0.5, 0.5))
    for k in range(20):
        board.move_grab(g, (0.5 + 0.01 * k, 0.5 + 0.005 * k))
        board.step()
    board.release(g)
    board.step(40)
    return np.concatenate([board.positions(f).ravel() for f in board.fliers])


def test_same_scene_gives_identical_bits(device):
    first = _scripted_scene(device)
    second = _scripted_scene(device)
    assert first.tobytes() == second.tobytes()


def test_grammage_sets_particle_mass():
    board = wb.Board(config=wb.SimConfig(model="chords", grammage=0.2), device="cpu")
    f = board.add_flier((0.5, 0.4), (512, 512), center=(1.0, 0.5))
    m = board.masses(f)
    assert m.sum() == pytest.approx(0.2 * 0.5 * 0.4, rel=1e-6)
    assert m[0, 0] == pytest.approx(m[3, 3] / 4, rel=1e-6)  # corners own a quarter cell


def test_damping_is_per_second_not_per_step():
    """A flier falling under damping alone reaches nearly the same speed with 1 or 4 substeps."""
    speeds = []
    for substeps in (1, 4):
        cfg = wb.SimConfig(model="chords", damping=2.0, push=0.0, substeps=substeps)
        board = wb.Board(size=(2.0, 30.0), config=cfg, device="cpu")
        f = board.add_flier((0.2, 0.2), (0, 0), center=(1.0, 29.0))
        board.step(30)
        speeds.append(np.linalg.norm(board.velocities(f), axis=-1).mean())
    # terminal speed g / damping = 4.9 m/s; after 0.5 s: 4.9 * (1 - e^-1) = 3.10 m/s
    assert speeds[0] == pytest.approx(speeds[1], rel=0.03)
    assert speeds[1] == pytest.approx(9.81 / 2.0 * (1 - math.exp(-1.0)), rel=0.03)


def test_nothing_goes_behind_the_board_or_off_it():
    cfg = wb.SimConfig(model="chords", wind=wb.Wind(velocity=(8.0, -3.0, -4.0), gust=1.0))
    board = wb.Board(config=cfg, device="cpu")
    f = board.add_flier(A4, (512, 512), center=(1.8, 0.3))
    board.step(300)
    p = board.positions(f)
    assert (p[..., 2] >= 0).all()
    assert (p[..., 0] >= 0).all() and (p[..., 0] <= 2.0).all()
    assert (p[..., 1] >= 0).all() and (p[..., 1] <= 1.2).all()


@pytest.mark.parametrize("sqrt", ["approx", "exact"])
def test_warp_kernel_matches_numpy_reference(sqrt):
    """The fused Warp kernel (float32) against the plain NumPy scheme (float64), same settings."""
    from warpboard.reference import NumpyFliers

    cfg = wb.SimConfig(model="chords", sqrt=sqrt, substeps=2, iterations=6)
    board = wb.Board(config=cfg, device="cpu")
    board.add_flier(A4, (512, 512), center=(0.6, 0.7), angle=0.3, pins=[(0.0, 1.0)])
    board.add_flier(A4, (512, 512), center=(1.3, 0.6), angle=-0.2, pins=[(0.0, 1.0), (1.0, 1.0)])
    ref = NumpyFliers.from_board(board)
    start = ref.pos.copy()
    board.step(30)
    ref.step(30)
    warp_pos = np.stack([board.positions(f).reshape(-1, 3) for f in board.fliers], axis=1)
    assert np.abs(ref.pos - start).max() > 0.02  # the fliers swung by centimetres
    np.testing.assert_allclose(warp_pos, ref.pos, atol=2e-5)


def test_captured_frame_replays_the_same_bits():
    """The graph-replay path of Board.step (used on CUDA) against plain launches, on the CPU."""

    def run(use_graph):
        board = wb.Board(config=wb.SimConfig(model="chords", wind=wb.Wind(velocity=(2.0, 0.0, 0.5))), device="cpu")
        board.use_graph = use_graph
        f = board.add_flier(A4, (512, 512), center=(0.5, 0.6), pins=[(0.0, 1.0)])
        board.step(10)
        p = board.positions(f)[3, 3, :2]
        g = board.grab(tuple(p))
        for k in range(5):
            board.move_grab(g, (p[0] + 0.01 * k, p[1]))
            board.step(2)
        board.release(g)
        board.step(20)
        return board.positions(f), board.state.time()

    plain, clock_plain = run(False)
    graph, clock_graph = run(True)
    assert plain.tobytes() == graph.tobytes()
    assert clock_plain == clock_graph == pytest.approx(40 / 60, rel=1e-6)


@pytest.mark.parametrize("tex, wind, sqrt, compliance, substeps", [((0, 0), True, "approx", (0.0, 0.0), 3),
                                                                  ((512, 512), False, "exact", (0.0, 0.0), 3),
                                                                  ((512, 512), True, "approx", (0.0, 0.1), 3),
                                                                  ((256, 256), False, "approx", (0.02, 0.1), 3),
                                                                  ((512, 512), True, "approx", (0.0, 0.0), 21)])
def test_unrolled_kernel_matches_generic_kernel(tex, wind, sqrt, compliance, substeps):
    """The register-resident kernel generated per grid shape against the generic fused kernel,
    XPBD compliance (soft bending; soft stretch and bending) and the compensated Verlet step of
    short substeps (21 a frame, kernels/integrate.py) included."""

    def run(kernel):
        cfg = wb.SimConfig(model="chords", kernel=kernel, sqrt=sqrt, substeps=substeps, iterations=5,  # 3: h * 3 rounds
                           compliance=compliance[0], bending_compliance=compliance[1],
                           wind=wb.Wind(velocity=(2.0, 0.0, 0.6), seed=2) if wind else None)
        board = wb.Board(config=cfg, device="cpu")
        f = board.add_flier(A4, tex, center=(0.6, 0.7), angle=0.2, pins=[(0.0, 1.0)])
        board.add_flier(A4, tex, center=(1.3, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
        board.step(10)
        g = board.grab(tuple(board.positions(f)[0, -1, :2]))
        board.move_grab(g, (0.9, 0.6))
        board.step(20)
        board.release(g)
        board.step(10)
        assert (board.solver.design_of(f.key) == "unrolled") == (kernel == "unrolled")
        assert carried(board, f) == (substeps > 3)
        return np.stack([board.positions(x) for x in board.fliers])

    generic, unrolled = run("generic"), run("unrolled")
    assert unrolled.tobytes() == generic.tobytes()  # same operations in the same order, on the CPU


def _colour_order_scene(kernel, sqrt, device, settle=200, compliance=(0.0, 0.0), substeps=3, solver="colored"):
    """Three fliers (7x7 and 11x11, pinned and loose) in colour order (or ``solver``'s): a grab,
    a gust, then ``settle`` calm frames; the positions of the first and last flier and the
    sleeping count."""
    cfg = wb.SimConfig(model="chords", kernel=kernel, solver=solver, sqrt=sqrt, substeps=substeps, iterations=5,
                       compliance=compliance[0], bending_compliance=compliance[1])
    board = wb.Board(config=cfg, device=device)
    f = board.add_flier(A4, (512, 512), center=(0.6, 0.7), angle=0.2, pins=[(0.0, 1.0)])
    board.add_flier(A4, (1024, 1024), center=(1.3, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
    board.add_flier(A4, (512, 512), center=(1.6, 0.3))
    board.step(10)
    g = board.grab(tuple(board.positions(f)[0, -1, :2]))
    board.move_grab(g, (0.9, 0.6))
    board.step(20)
    board.release(g)
    board.set_wind(wb.Wind(velocity=(2.0, 0.0, 0.6), seed=2))
    board.step(5)
    board.set_wind(None)
    board.step(settle)
    assert (board.solver.design_of(f.key) == "tiled") == (kernel == "tiled")
    assert all(carried(board, x) == (substeps > 3) for x in board.fliers)
    return np.stack([board.positions(x).reshape(-1, 3) for x in board.fliers[::2]]), board.asleep_count


@pytest.mark.parametrize("design", ["tiled"])
@pytest.mark.parametrize("sqrt", ["approx", "exact"])
def test_colour_order_designs_match_generic_kernel(device, sqrt, design):
    """The block-per-flier kernel (shared memory, a colour group's constraints in parallel) gives
    the generic kernel's Gauss-Seidel in colour order, bit for bit on the CPU, windy frames (the
    wind's own launch first) included; they put the same fliers to sleep."""
    (generic, asleep_g), (tiled, asleep_t) = (_colour_order_scene(k, sqrt, device) for k in ("generic", design))
    if device == "cpu":
        assert tiled.tobytes() == generic.tobytes()
    np.testing.assert_allclose(tiled, generic, atol=1e-5)
    assert asleep_t == asleep_g >= 1


@pytest.fixture
def cpu_blocks():
    """Warp's CPU blocks of many lanes (fibers that switch at every barrier), as CUDA runs them."""
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    yield
    wp.config.enable_cpu_blocks = saved


def test_tiled_kernel_with_a_thread_per_slot_matches_generic_kernel(cpu_blocks):
    """The tiled kernel as CUDA runs it, one lane per slot of a row, its lanes sharing the flier
    through shared memory and meeting at one barrier per row and phase: on the CPU's fiber blocks
    (a lane runs until the barrier, then the next one) a lane that reads a particle before
    another lane's store to it is fenced would read the old value, so bit equality with the
    generic kernel proves the barriers are where they must be."""
    (generic, asleep_g), (tiled, asleep_t) = (_colour_order_scene(k, "approx", "cpu", settle=40)
                                              for k in ("generic", "tiled"))
    assert tiled.tobytes() == generic.tobytes()
    assert asleep_t == asleep_g


@pytest.mark.parametrize("sqrt, compliance, substeps", [("approx", (0.0, 0.0), 3), ("exact", (0.0, 0.0), 3),
                                                        ("approx", (0.02, 0.1), 3), ("approx", (0.0, 0.0), 21)])
def test_tiled_kernel_in_grid_order_matches_generic_kernel(cpu_blocks, sqrt, compliance, substeps):
    """In grid order (the default solver) the tiled kernel's rows are the order's dependency
    levels (model.dependency_levels): each constraint in the row after the last one before
    it that shares a particle. A lane per slot as CUDA runs it gives the generic kernel's grid
    order bit for bit, windy frames, XPBD compliance and the compensated Verlet step of 21
    substeps included, and the same fliers asleep; the levels are rows no two of whose
    constraints share a particle, 22 of them for a 7x7 grid."""
    from warpboard.kernels import step_tiled

    (generic, asleep_g), (tiled, asleep_t) = (_colour_order_scene(k, sqrt, "cpu", settle=40, solver="gauss-seidel",
                                                                  compliance=compliance, substeps=substeps)
                                              for k in ("generic", "tiled"))
    assert tiled.tobytes() == generic.tobytes()
    assert asleep_t == asleep_g
    from warpboard.families import chord_families
    from warpboard.model import topology

    rows, _ = step_tiled.slot_table(topology(7, 7, chord_families(), False))
    assert rows.shape[0] == 22 and (rows >= 0).sum() == 226
    for row in rows:
        live = row[row >= 0]
        ends = np.concatenate([live & 1023, (live >> 10) & 1023])
        assert len(np.unique(ends)) == len(ends)  # no particle twice in a row


@pytest.mark.parametrize("design", ["tiled"])
@pytest.mark.parametrize("compliance", [(0.0, 0.1), (0.02, 0.1)])
def test_colour_order_designs_run_xpbd_as_the_generic_kernel(cpu_blocks, compliance, design):
    """With XPBD compliance (soft bending; soft stretch and bending) the tiled kernel (each slot's
    multiplier in shared memory, a lane per slot as CUDA runs it) gives the generic kernel's
    colour order bit for bit."""
    (generic, asleep_g), (tiled, asleep_t) = (_colour_order_scene(k, "approx", "cpu", settle=40, compliance=compliance)
                                              for k in ("generic", design))
    assert tiled.tobytes() == generic.tobytes()
    assert asleep_t == asleep_g


@pytest.mark.parametrize("design", ["tiled"])
def test_colour_order_designs_carry_the_rounding_as_the_generic_kernel(cpu_blocks, design):
    """At 21 substeps a frame every group takes the compensated Verlet step (kernels/integrate.py):
    the tiled kernel (the carries in shared memory, a lane per slot) gives the generic kernel's
    positions bit for bit."""
    (generic, asleep_g), (other, asleep_o) = (_colour_order_scene(k, "approx", "cpu", settle=20, substeps=21)
                                              for k in ("generic", design))
    assert other.tobytes() == generic.tobytes()
    assert asleep_o == asleep_g


def test_auto_kernel_picks_the_fastest_design_for_the_solver_and_board(monkeypatch):
    """kernel="auto" on CUDA: for the chords, the tiled kernel for colour-ordered boards of few
    fliers (and for any number where the unrolled kernel does not apply, XPBD compliance included
    where its multipliers fit in shared memory), the unrolled one above and for grid order; for the
    paper model the tiled kernel at every count, in either order; on the CPU the generic kernel.
    The pick follows the group's flier count."""
    from warpboard import solver

    def pick(nx, cuda, **kw):
        return solver.designs(nx, nx, wb.SimConfig(model="chords", **kw), cuda)

    assert pick(7, True, solver="colored") == (True, True, False)  # tiled while few, then unrolled
    assert pick(7, True) == (True, False, False)  # grid-order Gauss-Seidel: unrolled only
    assert pick(11, True, solver="colored") == (False, True, True)  # 121 particles: tiled at any count
    assert pick(11, True) == (False, False, False)  # generic (grid order tiles when asked for)
    assert pick(11, True, kernel="tiled") == (False, True, True)
    assert pick(7, True, solver="colored", long_range=True) == (True, True, False)  # long-range attachments too
    assert pick(7, True, bending_compliance=0.1) == (True, False, False)  # XPBD: unrolled in grid order
    assert pick(7, True, solver="colored", compliance=0.01) == (True, True, False)  # and in colour order
    assert pick(18, True, solver="colored", compliance=0.01) == (False, True, True)  # 324 particles: tiled
    assert pick(32, True, solver="colored", compliance=0.01) == (False, False, False)  # over 48 KB: generic
    assert pick(7, False, solver="colored") == (False, False, False)  # CPU: generic
    assert pick(7, False, solver="colored", kernel="tiled") == (False, True, True)
    assert pick(7, False, kernel="tiled") == (False, True, True)  # grid order, asked for
    assert pick(7, True, solver="colored", kernel="unrolled") == (True, False, False)
    paper = wb.SimConfig()  # the paper model: tiled at every count and in either order
    assert solver.designs(7, 7, paper, True) == (True, True, True)
    assert solver.designs(11, 11, paper, True) == (False, True, True)
    assert solver.designs(7, 7, wb.SimConfig(solver="colored"), True) == (True, True, True)
    assert solver.designs(7, 7, paper, False) == (False, False, False)  # CPU: generic
    assert solver.designs(7, 7, wb.SimConfig(kernel="unrolled"), True) == (True, False, False)
    assert solver.designs(11, 11, wb.SimConfig(long_range=False, kernel="tiled"), True) == (False, True, True)

    monkeypatch.setattr(solver, "AUTO_TILED_MAX_FLIERS", 2)
    monkeypatch.setattr(solver, "designs", lambda nx, ny, config, cuda, carried=False, families=None: (True, True, False))
    board = wb.Board(config=wb.SimConfig(model="chords", solver="colored"), device="cpu")
    fs = board.add_fliers([A4] * 2, (512, 512), [(0.3, 0.6), (0.8, 0.6)])
    board.step()
    assert board.solver.design_of(fs[0].key) == "tiled"
    board.add_flier(A4, (512, 512), center=(1.3, 0.6))
    board.step()
    assert board.solver.design_of(fs[0].key) == "unrolled"


def test_default_solver_stretches_less_than_the_seeds_at_rest():
    """The defaults were chosen to beat the seed's 15 iterations: check it on a resting flier."""
    default, f = hanging_board(model="chords")
    seed, g = hanging_board(solver="seed")
    default.step(240)
    seed.step(240)
    assert wb.flier_stretch(default, f)["rms"] < 0.85 * wb.flier_stretch(seed, g)["rms"]


def elastic_strain(x0, ci, cj, alpha, masses, pinned, gravity):
    """Strain of each constraint at the static equilibrium of the sheet as a plane truss of bars of
    stiffness 1/alpha (N/m) under ``gravity``, linearised about its rest layout ``x0`` (m): the
    solution that XPBD's sweeps converge to (Macklin et al. 2016)."""
    n = x0.shape[0]
    rest = np.linalg.norm(x0[cj] - x0[ci], axis=1)
    e = (x0[cj, :2] - x0[ci, :2]) / rest[:, None]
    b = np.zeros((ci.size, 2 * n))  # bar extensions from particle displacements
    rows = np.arange(ci.size)
    for k in range(2):
        b[rows, 2 * ci + k] = -e[:, k]
        b[rows, 2 * cj + k] = e[:, k]
    stiffness = b.T @ (b / alpha[:, None])
    force = np.zeros((n, 2))
    force[:] = masses[:, None] * np.asarray(gravity[:2])
    free = np.repeat(~pinned, 2)
    u = np.zeros(2 * n)
    u[free] = np.linalg.solve(stiffness[np.ix_(free, free)], force.ravel()[free])
    return (b @ u) / rest


def test_xpbd_compliance_converges_to_the_elastic_equilibrium_of_the_sheet():
    """With compliance on its constraints (0.02 m/N on stretch and shear, 0.1 m/N on bending) a
    sheet hanging from its top row stretches as a truss of springs of stiffness 1/compliance under
    its weight: with 40 sweeps a substep every constraint's strain matches the linear elastic
    solution within 3 % of the largest, and the sweeps are what converge to it (10 sweeps miss by
    over four times as much). Rigid constraints hold the same sheet within 10^-5."""
    from warpboard import grid

    def hang(**solver):
        cfg = wb.SimConfig(model="chords", sleep_speed=0.0, damping=5.0, **solver)
        board = wb.Board(config=cfg, device="cpu")
        f = board.add_flier((0.2, 0.3), (256, 384), center=(1.0, 1.0), pins=[(u, 1.0) for u in (0, 0.25, 0.5, 0.75, 1)])
        x0 = board.positions(f).reshape(-1, 3).astype(np.float64)
        board.step(240)
        ny, nx = board.masses(f).shape
        ci, cj, kind = grid.build_constraints(nx, ny)
        x = board.positions(f).reshape(-1, 3).astype(np.float64)
        strain = np.linalg.norm(x[cj] - x[ci], axis=1) / np.linalg.norm(x0[cj] - x0[ci], axis=1) - 1.0
        pinned = np.zeros(nx * ny, dtype=bool)
        pinned[[r * nx + c for r, c in (p.particle for p in board.pins)]] = True
        return board, x0, ci, cj, kind, strain, pinned

    board, x0, ci, cj, kind, strain, pinned = hang(compliance=0.02, bending_compliance=0.1, iterations=40)
    assert pinned.sum() == 5 and kind.size > 100  # the whole top row of a 5 x 6 grid
    alpha = np.where(np.isin(kind, grid.BENDING_KINDS), 0.1, 0.02)
    ref = elastic_strain(x0, ci, cj, alpha, board.masses(board.fliers[0]).ravel(), pinned, board.config.gravity)
    assert ref.max() > 5e-4  # the springs do stretch: the bars next to the pins by 0.1 %
    err = np.abs(strain - ref).max()
    assert err < 0.03 * np.abs(ref).max(), (err, np.abs(ref).max())
    *_, strain10, _ = hang(compliance=0.02, bending_compliance=0.1, iterations=10)
    assert np.abs(strain10 - ref).max() > 4 * err
    *_, rigid, _ = hang(iterations=40)
    assert np.abs(rigid).max() < 1e-5


def folded_sheet_stretch(bending_compliance, seconds=3.0, restore_strain=0.0):
    """The RMS stretch, ``seconds`` on, of the sheet of ``tests/data/folded_pinned_sheet.npz``
    (a board kept by benchmarks/stress_probe.py: its solver settings, three fliers and their
    state), with ``bending_compliance`` on its bending constraints (and the shape restore off,
    unless ``restore_strain`` says)."""
    import os

    from test_stress import frames_for, kept_board

    board = kept_board(os.path.join(os.path.dirname(__file__), "data", "folded_pinned_sheet.npz"),
                       bending_compliance=bending_compliance, restore_strain=restore_strain)
    sheet = board.fliers[2]
    assert sheet.shape == (29, 4) and sum(1 for p in board.pins if p.flier is sheet) == 2
    board.step(frames_for(board, seconds))
    assert np.isfinite(board.positions(sheet)).all()
    return wb.flier_stretch(board, sheet)["rms"]


def test_compliant_bending_lets_a_folded_sheet_keep_its_length():
    """A 1.2 m x 18 cm sheet folded over its two pins, its lower 90 cm hanging twisted in front
    of the board (the strict recovery property's worst board at seed 4): with rigid bending
    constraints its fold fights the structural ones and it keeps 3.4 % RMS stretch, at 8 x 25
    sweeps of 1/15 s; with XPBD compliance of 1 m/N on the bending constraints it bends instead
    and keeps under 1 % (benchmarks/RESULTS.md, section 4)."""
    rigid, soft = folded_sheet_stretch(0.0), folded_sheet_stretch(1.0)
    assert rigid > 0.03, rigid
    assert soft < 0.01, soft


def test_a_fold_strained_at_one_constraint_is_put_back_into_shape():
    """The same sheet with the shape restore on (the default) and rigid bending: its RMS stretch
    (3.4 %) is under the restore's 5 % limit, but one constraint at the fold is stretched by 19 %,
    over RESTORE_PEAK times the limit (kernels/restore.py): it is put back into its shape and
    keeps under 0.2 % one second on."""
    assert folded_sheet_stretch(0.0, seconds=1.0, restore_strain=wb.SimConfig(model="chords").restore_strain) < 0.002


def test_a_small_flier_at_a_long_substep_takes_the_substeps_that_hold_it():
    """At one substep of 1/24 s gravity moves paper 1.7 cm a substep: more than a whole 1 cm
    flier, five of its 3.3 mm cells. Hanging from one pin it was stretched to 11 % RMS (48 % at
    one constraint) for good, whatever the sweeps (25). Its cells ask for ceil(sqrt(17 mm /
    (0.006 x 25 x 3.3 mm))) = 6 substeps (SimConfig.fall_share), which hold it in shape; an A4
    flier beside it takes 2."""

    def hang(fall_share):
        cfg = wb.SimConfig(model="chords", dt=1 / 24, substeps=1, iterations=25, fall_share=fall_share)
        board = wb.Board(config=cfg, device="cpu")
        f = board.add_flier((0.01, 0.01), (1, 1), center=(1.2, 0.8), pins=[(0.5, 1.0)])
        a4 = board.add_flier(A4, (512, 512), center=(0.5, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
        board.step(48)
        return f.key[2], a4.key[2], wb.flier_stretch(board, f)["rms"]

    substeps, a4_substeps, rms = hang(wb.SimConfig(model="chords").fall_share)
    assert (substeps, a4_substeps) == (6, 2)
    assert rms < 1e-3, rms
    substeps, _, rms = hang(0.0)
    assert substeps == 1 and rms > 0.05, rms


def resting_small_fliers(fall_share):
    """Small fliers at the default settings, two seconds after they were put on the board: a 2 cm
    one of 7 x 7 (512 px) on the ledge and another on a pin, and a 1 cm one of 4 x 4 on the
    ledge. Returns each one's substeps, RMS stretch and whether the shape restore ever ran on it."""
    from warpboard.kernels.sleep import RESTORING

    board = wb.Board(config=wb.SimConfig(model="chords", fall_share=fall_share), device="cpu")
    fliers = [board.add_flier((0.02, 0.02), (512, 512), center=(0.5, 0.011)),
              board.add_flier((0.02, 0.02), (512, 512), center=(1.0, 0.6), pins=[(0.5, 1.0)]),
              board.add_flier((0.01, 0.01), (0, 0), center=(1.5, 0.006))]
    restored = [False] * len(fliers)
    for _ in range(120):
        board.step()
        for k, f in enumerate(fliers):
            restored[k] |= board.status(f) == "restoring"
    return [(f.key[2], wb.flier_stretch(board, f)["rms"], r) for f, r in zip(fliers, restored)]


def test_small_fliers_rest_in_their_shape_at_the_default_settings():
    """Each substep gravity moves paper |g| h^2 (0.3 mm at the default 3 substeps of 1/60 s)
    against what holds it, and the 4 sweeps leave a share of that move over a cell as the stretch
    a resting flier keeps. At a 2 cm flier's 3.3 mm cells that was 6.3 % RMS on the ledge and
    3.7 % on a pin, over the shape restore's peak limit: it was put back into its shape after it
    landed, and strained again. Their cells ask for twice the substeps (SimConfig.fall_share): they rest
    under 2 %, as an A4 flier does (0.6 %), and are never restored."""
    kept = resting_small_fliers(wb.SimConfig(model="chords").fall_share)
    assert [s for s, _, _ in kept] == [6, 6, 6]
    for substeps, rms, restored in kept:
        assert rms < 0.02 and not restored, kept
    loose = resting_small_fliers(0.0)
    assert [s for s, _, _ in loose] == [3, 3, 3]
    assert loose[0][1] > 0.04 and loose[0][2] and loose[1][2], loose


def clamped_strip_drop(**config):
    """How far the far end of a 40 cm x 1.2 cm strip, held level at its left end by three pins
    (benchmarks/clamped_strip.py), drops in 3 s, m, and its RMS stretch then."""
    board = wb.Board(size=(3.0, 2.0), config=wb.SimConfig(model="chords", **config), device="cpu")
    f = board.add_flier((0.40, 0.0123), (58, 1), center=(1.5, 1.2), pins=[(0, 1), (0, 0), (0.15, 1)])
    tip = float(board.positions(f)[0, -1, 1])
    board.step(180)
    return tip - float(board.positions(f)[0, -1, 1]), wb.flier_stretch(board, f)["rms"]


def test_a_slender_strip_takes_the_substeps_that_hold_it_level():
    """The sweeps leave a strip's bending in its own plane an error that grows as (aspect /
    substeps)^2: at the default 3 x 4 a 40 cm x 1.2 cm strip clamped at one end swings down 31 cm
    (13.6 % RMS, and the shape restore runs). Its aspect of 33 gives it 3 x 9 substeps, which hold
    it within 1 cm (0.7 cm measured, 0.1 % RMS); real paper holds it within a millimetre."""
    assert wb.SimConfig(model="chords").substeps_for(0.40, 0.0123) == 27
    drop, rms = clamped_strip_drop()
    assert drop < 0.015, drop
    assert rms < 0.003, rms
    drop_off, rms_off = clamped_strip_drop(slender_aspect=0.0, fine_cells=0, fall_share=0.0)
    assert drop_off > 0.2, drop_off
    assert rms_off > 0.05, rms_off


def fine_flier_stretch(**config):
    """The largest stretch over 2 s of an 18x18 flier (2048 px) on four pins in the demo's breeze."""
    cfg = wb.SimConfig(model="chords", wind=wb.Wind(velocity=(1.5, 0.0, 0.3), gust=0.8, seed=1), **config)
    board = wb.Board(config=cfg, device="cpu")
    f = board.add_flier((0.2, 0.2), (2048, 2048), center=(1.0, 0.7), pins=[(0, 0), (0, 1), (1, 0), (1, 1)])
    assert f.shape == (18, 18)
    worst = 0.0
    for _ in range(120):
        board.step()
        worst = max(worst, wb.flier_stretch(board, f)["max"])
    return worst, f.key[2]


def test_a_fine_flier_takes_the_substeps_that_keep_it_paper():
    """The sweeps carry a correction along a row of n cells in about n^2 of them: at the board's
    3 substeps an 18x18 flier on four pins in a breeze stretches by up to 125 % (its corners, at
    the pins). Its 17 cells give it 3 x 3 substeps: 27 % at most."""
    coarse, coarse_substeps = fine_flier_stretch(fine_cells=0, fall_share=0.0)
    fine, fine_substeps = fine_flier_stretch()
    assert (coarse_substeps, fine_substeps) == (3, 9)
    assert coarse > 0.8, coarse
    assert fine < 0.4, fine


def test_a_slender_flier_steps_in_a_group_of_its_own():
    """A strip's substeps are its own: a strip of the same grid shape but a lower aspect takes
    fewer, in a launch of its own, and the first strip moves to the same bits whatever shares
    the board."""
    def strip_board(with_other):
        board = wb.Board(size=(3.0, 2.0), config=wb.SimConfig(model="chords"), device="cpu")
        strip = board.add_flier((0.40, 0.0123), (58, 1), center=(1.5, 1.2), pins=[(0, 1)])
        other = board.add_flier((0.40, 0.0132), (58, 1), center=(1.5, 0.6), pins=[(0, 1)]) if with_other else None
        board.step(30)
        return board, strip, other

    board, strip, other = strip_board(True)
    assert other.shape == strip.shape == (2, 12)
    assert sorted(g.substeps for g in board.model.groups.values()) == [24, 27]
    alone, alone_strip, _ = strip_board(False)
    assert board.positions(strip).tobytes() == alone.positions(alone_strip).tobytes()
    assert board.velocities(strip).tobytes() == alone.velocities(alone_strip).tobytes()
    assert np.abs(board.velocities(strip)).max() > 0.01  # it swung: the bits compared a motion


def flung_sheet_speed(wind, seconds, v0=5.0):
    """The mean speed along its normal of a loose A4 sheet flung face-on from the board at ``v0``
    m/s, ``seconds`` later, with no gravity, push or damping (the glass 2 m away), and how far
    it went, m."""
    cfg = wb.SimConfig(model="chords", depth=2.0, push=0.0, damping=0.0, gravity=(0.0, 0.0, 0.0), wind=wind)
    board = wb.Board(config=cfg, device="cpu")
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.7))
    prev = previous_positions(board, f).copy()
    prev[..., 2] -= v0 * board.model.groups[f.key].h  # Verlet: the velocity is (x - x_prev) / h
    board.set_positions(f, board.positions(f), prev)
    board.step(round(seconds / cfg.dt))
    return float(board.velocities(f)[..., 2].mean()), float(board.positions(f)[..., 2].mean())


def test_still_air_slows_a_flung_sheet_as_quadratic_drag():
    """Still air (``Wind(velocity=(0, 0, 0))``) drags paper that moves through it: flung face-on
    at 5 m/s, a sheet of 80 g/m^2 slows as v0 / (1 + k v0 t), k = 0.5 rho C_d / grammage = 7.5/m,
    to 0.25 m/s in half a second, 0.40 m from the board (within 10 %: a sheet's edge vertices
    carry less area than their mass; 0.27 m/s and 0.37 m measured); with no air
    (``wind=None``) it keeps its 5 m/s, 0.5 m in 0.1 s."""
    k = 0.5 * 1.2 * 1.0 / 0.080
    exact = 5.0 / (1.0 + k * 5.0 * 0.5)
    v, z = flung_sheet_speed(wb.Wind(velocity=(0.0, 0.0, 0.0)), 0.5)
    assert v == pytest.approx(exact, rel=0.10), (v, exact)
    assert z == pytest.approx(math.log(1.0 + k * 5.0 * 0.5) / k, rel=0.10), z
    v_none, z_none = flung_sheet_speed(None, 0.1)
    assert v_none == pytest.approx(5.0, rel=1e-3) and z_none == pytest.approx(0.5, rel=1e-2)


@pytest.mark.parametrize("kernel", ["generic", "unrolled", "tiled"])
def test_wind_on_a_flat_flier_gives_the_plate_drag_impulse(kernel):
    """A loose flat flier at rest, no gravity or push, in a steady wind: along its normal each
    vertex ends the frame at the exact solution of quadratic drag over it, U a / (1 + a) with
    a = 0.5 rho C_d A_v U dt / m_v (A_v a third of its triangles' area), so the frame's momentum
    is the flat plate's 0.5 rho C_d A U^2 dt to first order in a (a = 0.19 inside an A4 sheet in
    1.5 m/s at 1/60 s); along the sheet, none."""
    size, u = (0.21, 0.297), 1.5
    momentum = {}
    for name, velocity in (("normal", (0.0, 0.0, u)), ("along", (u, 0.0, 0.0))):
        cfg = wb.SimConfig(model="chords", kernel=kernel, solver="colored" if kernel == "tiled" else "gauss-seidel",
                           gravity=(0.0, 0.0, 0.0), push=0.0, damping=0.0,
                           wind=wb.Wind(velocity=velocity, gust=0.0))
        board = wb.Board(config=cfg, device="cpu")
        f = board.add_flier(size, (512, 512), center=(1.0, 0.7))
        board.step()
        momentum[name] = (board.masses(f)[..., None] * board.velocities(f)).reshape(-1, 3).sum(axis=0)
    w = wb.Wind()
    ny, nx = f.shape
    cell = size[0] / (nx - 1) * size[1] / (ny - 1)
    area = np.array([[len(vertex_triangles(r, c, nx, ny)) * cell / 6.0 for c in range(nx)] for r in range(ny)])
    assert area.sum() == pytest.approx(size[0] * size[1])
    mass = board.masses(f).reshape(ny, nx).astype(np.float64)
    a = 0.5 * w.air_density * w.drag * area * u * board.config.dt / mass
    exact = (mass * u * a / (1.0 + a)).sum()
    plate = 0.5 * w.air_density * w.drag * size[0] * size[1] * u * u * board.config.dt
    assert momentum["normal"][2] == pytest.approx(exact, rel=2e-3)
    assert (1.0 - a.max()) * plate < momentum["normal"][2] < plate
    assert np.abs(momentum["normal"][:2]).max() < 1e-4 * plate
    # along the sheet only float32 rounding of the sweeps moves it: a spacing (1.2e-7 m near 1 m)
    # a substep is 2e-5 m/s, so 1e-5 of the plate's impulse is a few spacings' worth
    assert np.abs(momentum["along"]).max() < 1e-5 * plate
