"""The paper model (``SimConfig.model="paper"``, the default): stretch solved along the substep's
start directions, shear that resists stretch only, curvature and twist bending of the paper's
stiffness solved in primal form (kernels/bending.py), long-range attachments with slack and fingers that lead the paper over the substeps and hold it
where it is taut. Each test is a property of the physics that the seed's chords miss."""

import math

import numpy as np
import pytest
import warp as wp

import warpboard as wb
from warpboard import accuracy
from warpboard.config import PAPER_BENDING_STIFFNESS
from warpboard.families import curvature_rest, curvature_rows, curvature_stencils, paper_families
from warpboard.kernels.constraints import shake_projection

A4 = accuracy.A4
#: issue 32's bound on a pulled corner's worst stretch (0.46 % at the defaults on 2026-12-21)
PULL_MAX = 0.02


def test_the_paper_model_is_the_default_and_the_seed_is_a_named_variant():
    cfg = wb.SimConfig()
    assert (cfg.model, cfg.substeps, cfg.iterations, cfg.long_range) == ("paper", 7, 2, True)
    seed = wb.SimConfig(solver="seed")
    assert (seed.model, seed.substeps, seed.iterations, seed.sqrt, seed.long_range) == ("chords", 1, 15, "approx", False)
    assert wb.SimConfig(model="chords").substeps == 3
    # D = E t^3 / (12 (1 - nu^2)) of printing paper: E = 2.92 GPa, t = 110 um, nu = 0.3
    assert PAPER_BENDING_STIFFNESS == pytest.approx(3.56e-4, rel=1e-3)
    names = [f.name for f in wb.Board(config=cfg, device="cpu").model.families]
    assert names == ["structural", "shear", "curvature", "twist"]
    assert [f.name for f in wb.Board(config=wb.SimConfig(bending_stiffness=0.0), device="cpu").model.families] == [
        "structural", "shear"]  # no bending: no bending work


@pytest.mark.parametrize("kwargs, name", [({"compliance": 0.01}, "compliance"), ({"bending_compliance": 0.1},
                                          "bending_compliance"), ({"sqrt": "exact"}, "sqrt"),
                                          ({"bending_stiffness": -1.0}, "bending_stiffness"),
                                          ({"model": "rubber"}, "model"), ({"solver": "seed", "sqrt": "exact"}, "sqrt")])
def test_settings_of_the_other_model_are_refused_by_name(kwargs, name):
    with pytest.raises(ValueError, match=name):
        wb.SimConfig(**kwargs)


def _project(func, *args):
    """Run a value-level projection of a pair that reads the start positions once on the CPU;
    returns its moves as NumPy."""
    out = [wp.zeros(1, dtype=wp.vec3, device="cpu") for _ in range(2)]
    vec = [wp.vec3(*a) if isinstance(a, (tuple, list, np.ndarray)) else float(a) for a in args]

    @wp.kernel
    def run2(o0: wp.array(dtype=wp.vec3), o1: wp.array(dtype=wp.vec3), xi: wp.vec3, xj: wp.vec3, qi: wp.vec3,
             qj: wp.vec3, wi: float, wj: float, rest: float, alpha: float, lam: float):
        d0, d1, _ = func(xi, xj, qi, qj, wi, wj, rest, alpha, lam)
        o0[0] = d0
        o1[0] = d1

    wp.launch(run2, dim=1, inputs=[*out, *vec], device="cpu")
    return [o.numpy()[0].astype(np.float64) for o in out]


def test_shake_meets_the_rest_length_along_the_start_direction_and_the_shear_only_resists_stretch():
    plain = shake_projection(wp.float32, False, False)
    xi, xj = np.array([0.0, 0.0, 0.0]), np.array([0.012, 0.003, 0.001])  # stretched past 1 cm, turned
    qi, qj = np.array([0.0, 0.0, 0.0]), np.array([0.01, 0.0, 0.0])  # at the substep's start: along x
    d0, d1 = _project(plain, xi, xj, qi, qj, 2.0, 1.0, 0.01, 0.0, 0.0)
    yi, yj = xi + d0, xj + d1
    assert np.linalg.norm(yj - yi) == pytest.approx(0.01, rel=1e-5)  # the exact root, not a first-order step
    assert np.allclose(np.cross(d0, [1.0, 0.0, 0.0]), 0.0) and np.allclose(np.cross(d1, [1.0, 0.0, 0.0]), 0.0)
    assert np.linalg.norm(d0) == pytest.approx(2.0 * np.linalg.norm(d1), rel=1e-5)  # by inverse mass
    relaxed = shake_projection(wp.float32, False)
    r0, _ = _project(relaxed, xi, xj, qi, qj, 2.0, 1.0, 0.01, 0.0, 0.0)
    assert np.allclose(r0, 1.5 * d0, rtol=1e-5)  # over-relaxed
    one_way = shake_projection(wp.float32, True)
    short = np.array([0.008, 0.0, 0.0])
    assert all(np.all(d == 0.0) for d in _project(one_way, xi, short, qi, qj, 1.0, 1.0, 0.01, 0.0, 0.0))
    assert np.linalg.norm(_project(one_way, xi, xj, qi, qj, 1.0, 1.0, 0.01, 0.0, 0.0)[0]) > 0.0


def test_the_bending_families_are_linear_with_the_paper_s_stiffness_and_follow_the_cells():
    nx, ny = 5, 4
    stencils, rows = curvature_stencils(nx, ny), curvature_rows(nx, ny)
    assert len(stencils) == ny * (nx - 2) + nx * (ny - 2) == len(rows)
    assert np.all(stencils[:, 1] - stencils[:, 0] == stencils[:, 2] - stencils[:, 1])
    rest = curvature_rest(np.array([0.01]), np.array([0.02]))[:, 0]
    assert rest == pytest.approx([0.01 ** 3 / 0.02, 2 * 0.01 ** 3 / 0.02, 0.02 ** 3 / 0.01, 2 * 0.02 ** 3 / 0.01])
    curvature, twist = paper_families(1e-3, 2)[2:]
    assert curvature.coefficients == (1.0, -2.0, 1.0) and twist.coefficients == (1.0, -1.0, -1.0, 1.0)
    # k = 1 / (rest compliance) = D w / s^3 whatever the sweeps
    assert curvature.compliance == twist.compliance == pytest.approx(1 / 1e-3) == paper_families(1e-3, 5)[2].compliance


def test_bending_leaves_free_fall_exact_and_a_bent_sheet_straightens():
    """The bending stage's steepest-descent step is exact for a load in the rigid modes: a flat
    sheet falls as one without bending does; a bent one straightens, with its centre of mass
    falling as the flat one's."""
    def fall(stiffness, bent):
        board = wb.Board(size=(2.0, 2.0), config=wb.SimConfig(bending_stiffness=stiffness, gravity=(0.0, 0.0, 9.81),
                                                              push=0.0, depth=1.5, damping=0.0), device="cpu")
        f = board.add_flier((0.2, 0.2), (512, 512), center=(1.0, 1.0))
        x = board.positions(f).astype(np.float64)
        x[..., 2] = 0.1 + (0.02 * np.sin(np.linspace(0.0, np.pi, x.shape[1]))[None, :] if bent else 0.0)
        board.set_positions(f, x)
        board.step(10)
        return board.positions(f).astype(np.float64)

    flat, bare = fall(PAPER_BENDING_STIFFNESS, False), fall(0.0, False)
    # falling 14 cm in 10 frames: the same fall, the sheet's plane within 50 um (the two drift
    # apart in their plane by 20 um: both drift, 23 and 32 um in these frames, and the bent one's
    # rounding grows into its plane's rough modes, 7 um; CPU, 2026-12-21)
    np.testing.assert_allclose(flat, bare, atol=5e-5)
    assert np.array_equal(flat[..., 2], bare[..., 2])
    bent = fall(PAPER_BENDING_STIFFNESS, True)
    sag = bent[..., 2].max(axis=1) - bent[..., 2].min(axis=1)
    assert sag.max() < 0.6 * 0.02  # a 2 cm arch flattens to 1.1 cm within 10 frames
    assert bent[..., 2].mean() == pytest.approx(flat[..., 2].mean() + 0.02 * 2 / np.pi, abs=2e-3)


def test_the_demos_breeze_keeps_its_paper_within_two_percent():
    """The demo's 20 fliers in its gusty breeze for 5 s (issue "paper that stays paper": worst
    constraint 2 %, RMS 0.2 %). Sheets flapping on one pin strike the board edge-on; with at most
    8 sweeps a substep (``max_iterations=8``, the rule before config.LOOSE_TOLERANCE) they were
    pressed 3.2 % short there (CPU, 2026-12-21), and now the sweeps go on while one still
    corrects by twice the tolerance."""
    got = accuracy.demo_breeze(1)
    assert got["max"] <= 0.02, got
    assert got["mean_rms"] <= 0.002, got
    assert got["flier_frames_over_2pct"] == 0, got


@pytest.mark.parametrize("size", [A4, (0.2, 0.2)], ids=["a4", "square"])
def test_paper_on_two_top_pins_hangs_without_stretching(size):
    got = accuracy.hang_stretch(wb.SimConfig(), size=size)
    seed = accuracy.hang_stretch(wb.SimConfig(solver="seed"), size=size)
    assert got["max"] <= 0.001  # 0.1 % at its worst constraint
    assert seed["max"] > 10 * got["max"]


def test_a_swinging_sheet_keeps_its_energy_and_the_rigid_pendulum_s_period():
    r = accuracy.swing_error(wb.SimConfig(), periods=10)
    assert r["amplitude_kept"] >= 0.9  # after ten periods at damping 0
    assert abs(r["period_error"]) <= 0.005
    assert accuracy.swing_error(wb.SimConfig(solver="seed"), periods=10)["amplitude_kept"] < 0.5


def test_a_finger_pulled_beyond_the_pins_reach_lags_and_the_paper_does_not_stretch_like_rubber():
    got = accuracy.pull_beyond_reach(wb.SimConfig())
    seed = accuracy.pull_beyond_reach(wb.SimConfig(solver="seed"))
    assert got["lag"] > 0.05  # the finger is 12 cm past the paper's reach: the grab holds the paper where it is taut
    assert seed["lag"] == 0.0 and seed["max"] > 1.0  # the seed's grab goes with the finger and stretches paper 100 %
    assert got["max"] < PULL_MAX  # over every frame, the lift and the pull included
    # the finger holds the corner where it is taut (scene.nearest_in_discs): straight below the
    # corner that is the corner itself, raised only by the lift's share of the reach
    held = np.asarray(got["held"])
    assert abs(held[0] - got["corner"][0]) < 1e-6 and 0.0 <= held[1] - got["corner"][1] < 1e-3


def test_the_nearest_point_within_the_reach_of_several_discs_is_exact():
    """scene.nearest_in_discs against a fine search of the discs' intersection, on random sets of
    two to five discs with a common point, and the corner of two circles that cross at a shallow
    angle (where alternating projections stop short inside)."""
    from warpboard.scene import nearest_in_discs

    rng = np.random.default_rng(3)
    g = np.stack(np.meshgrid(np.linspace(-2.5, 2.5, 401), np.linspace(-2.5, 2.5, 401)), -1).reshape(-1, 2)
    checked = 0
    while checked < 40:
        k = int(rng.integers(2, 6))
        c = rng.uniform(-1.0, 1.0, (k, 2))
        r = rng.uniform(0.5, 1.5, k)
        inside = (np.linalg.norm(g[:, None] - c[None], axis=2) <= r[None]).all(axis=1)
        if not inside.any():
            continue
        p = rng.uniform(-2.5, 2.5, 2)
        q = nearest_in_discs(p, c, r)
        assert (np.linalg.norm(q - c, axis=1) <= r * (1 + 1e-9) + 1e-12).all()
        best = np.linalg.norm(g[inside] - p, axis=1).min()
        assert np.linalg.norm(q - p) <= best + 1e-12  # no point of the grid is nearer
        assert np.linalg.norm(q - p) >= best - 2 * 5.0 / 400  # and the grid has one within its spacing
        checked += 1
    # an A4 sheet's bottom-right corner, with its pins at the top corners: straight below it, the
    # corner itself
    c = np.array([[0.0, 0.297], [0.21, 0.297]])
    r = np.array([math.hypot(0.21, 0.297), 0.297])
    assert np.allclose(nearest_in_discs((0.21, -0.05), c, r), (0.21, 0.0), atol=1e-12)


@pytest.mark.parametrize("kernel", ["generic", "tiled"])
def test_sweeping_on_converges_where_the_start_directions_would_diverge(kernel):
    """An 18x18 sheet on four pins in gusts, without long-range attachments, swept up to 100 times
    a substep: once a sweep past ``iterations`` corrects no less than the one before it, the
    sweeps project along the current directions (frame.py) and hold it within 2 %; along the
    substep's start directions they took it to 258 %."""
    cfg = wb.SimConfig(long_range=False, max_iterations=100, kernel=kernel,
                       wind=wb.Wind(velocity=(1.5, 0.0, 0.3), gust=0.8, seed=1))
    board = wb.Board(config=cfg, device="cpu")
    board.add_flier((0.2, 0.2), (2048, 2048), center=(1.0, 0.6), pins=[(0, 0), (0, 1), (1, 0), (1, 1)])
    worst = 0.0
    for _ in range(120):
        board.step()
        worst = max(worst, wb.stretch(board)["max"])
    assert worst < 0.02


def test_a_dragged_corner_leads_the_paper_without_stretching_it_like_the_seed():
    got = accuracy.drag_stretch(wb.SimConfig())
    assert got["lag"] < 1e-3  # where the paper can follow, the grab follows the finger
    assert got["max"] <= 0.01  # 1 % at its worst constraint away from the finger
    assert accuracy.drag_stretch(wb.SimConfig(solver="seed"))["max"] > 10 * got["max"]


def test_the_breeze_keeps_paper_within_a_fifth_of_a_percent_rms():
    got = accuracy.scene_stretch(wb.SimConfig(), seconds=1.0)  # 7x7, 11x11 and 18x18 fliers on pins in gusts
    assert got["rms"] <= 0.002


def test_the_stretch_solve_sweeps_to_its_tolerance_and_holds_the_breeze_within_two_percent():
    """7x7, 11x11 and 18x18 fliers on pins in gusts for 2 s: at the defaults (a substep sweeps on
    while a sweep corrects a pair by over 0.5 % of its length) the worst constraint of any frame
    keeps within 2 %, as issue 32 asks; a fixed 2 sweeps a substep lets it reach 7 %."""
    got = accuracy.scene_stretch(wb.SimConfig())
    fixed = accuracy.scene_stretch(wb.SimConfig(tolerance=0.0))
    assert got["max"] <= 0.02
    assert fixed["max"] > 2 * got["max"]
    assert wb.SimConfig().tolerance == 0.005 and wb.SimConfig(solver="seed").tolerance == 0.0


@pytest.mark.parametrize("pose", ["arc", "fold", "twist"])
def test_paper_held_bent_folded_or_twisted_keeps_its_length(pose):
    got = accuracy.held_stretch(wb.SimConfig(), pose)
    seed = accuracy.held_stretch(wb.SimConfig(solver="seed"), pose)
    assert got["rms"] < 0.003
    assert got["rms"] < seed["rms"]


@pytest.mark.parametrize("length", [0.2, 0.1, 0.05])
def test_a_clamped_strip_droops_as_the_heavy_elastica(length):
    """A strip of office paper clamped level at one end: its droop is the large-deflection
    cantilever's (the elastica solved by shooting, accuracy.elastica_droop), from a 20 cm strip
    that hangs most of its length down to a 5 cm one that droops 1.5 mm: -0.47, +0.96 and
    -1.22 % (issue 32 asks 3 %; the compliant sweeps of the bending that this replaced gave +2.7,
    +155 and +2160 %, and a step length for each coordinate at rest -2.1, -3.3 and +1.1 %)."""
    got = accuracy.cantilever_droop(wb.SimConfig(), length, seconds=3.0)
    assert abs(got["error"]) <= 0.015, got


def test_the_clamped_strip_s_balance_does_not_depend_on_how_far_the_sweeps_converge():
    """At rest the bending step moves along M^-1 r with one length, as the sweeps' corrections
    move along M^-1 J^T, so the strip at rest is the true balance of load, bending and stretch,
    whatever the tolerance: the 10 cm strip is +0.96 % at the default and +0.80 % converged to
    0.01 % (with a step length for each coordinate it was -3.3 % and -8.7 %)."""
    tight = wb.SimConfig(tolerance=1e-4, max_iterations=60)
    got = accuracy.cantilever_droop(tight, 0.1, seconds=3.0)
    default = accuracy.cantilever_droop(wb.SimConfig(), 0.1, seconds=3.0)
    assert abs(got["error"]) <= 0.015, got
    assert abs(got["droop"] - default["droop"]) <= 0.01 * default["droop"]


def test_a_stiffer_sheet_droops_less():
    soft = accuracy.cantilever_droop(wb.SimConfig(), 0.2, seconds=3.0)
    stiff = accuracy.cantilever_droop(wb.SimConfig(bending_stiffness=4 * PAPER_BENDING_STIFFNESS), 0.2, seconds=3.0)
    assert stiff["droop"] < 0.8 * soft["droop"]
    assert abs(stiff["error"]) <= 0.1 and math.isfinite(stiff["droop"])


@pytest.mark.parametrize("scene", ["paper", "paper_calm"])
def test_the_tiled_kernel_with_a_lane_per_slot_runs_the_paper_model_as_the_generic_one(scene):
    """The paper model's long-range attachments, creases and (in calm air) sleep in the tiled
    kernel as CUDA runs it (a lane per slot, fibers that switch at each barrier on the CPU): the
    golden board's bits, which the generic kernel recorded (tests/golden.py). In calm air the
    sleep stage's lanes once read the rest count after lane 0 had written it, and decided apart."""
    import golden

    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    try:
        got = golden.run(scene, "tiled")
    finally:
        wp.config.enable_cpu_blocks = saved
    assert got.tobytes() == np.load(golden.PATH)[scene].tobytes()


def test_a_pin_s_point_follows_its_paper_when_the_flier_is_placed_again():
    board = wb.Board(config=wb.SimConfig(), device="cpu")
    f = board.add_flier(A4, (512, 512), center=(0.5, 0.6), pins=[(0.0, 1.0)])
    pin = board.pins[0]
    first = pin.point
    assert np.allclose(first, board.positions(f)[pin.particle], atol=0)
    moved = board.positions(f).astype(np.float64) + (0.1, 0.0, 0.0)
    board.set_positions(f, moved)
    assert pin.point[0] == pytest.approx(first[0] + 0.1, abs=1e-6)
