"""Stress: random scenes and gestures at the edges of the allowed ranges must never explode,
freeze or lose a flier. CI runs a small sample; ``WARPBOARD_STRESS=long pytest tests/test_stress.py``
runs 300 examples per property.

Finiteness (positions and velocities), the board's bounds and the flier count are asserted over
the whole range (1 to 50 substeps and sweeps). Energy that never grows without wind or grabs is
asserted (in float64) wherever the solver holds the paper. After random violence the stretch
settles within 1 s to its normal figure (the undisturbed twin's) or to what the pose the paper
ends in keeps at rest; the stricter bound (the twin's figure, whatever the pose) is an expected
failure, with the counterexamples in benchmarks/RESULTS.md, section 4. The default solver's
recovery is asserted in a scripted scene, the states that used to freeze (paper turned over or
crushed flat) in tests/test_sleep.py, and tangles put back into shape in tests/test_restore.py."""

import dataclasses
import json
import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, Phase, assume, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule  # noqa: E402

import warpboard as wb  # noqa: E402
from conftest import kept_rules  # noqa: E402
from warpboard import grid  # noqa: E402

WORK_BUDGET = 2e7  # constraint projections per simulated second, so that a CI example takes about a second


@st.composite
def flier_specs(draw):
    """A flier from 1 cm to 3 m per side, aspect up to 1:64, textures 1 to 8192 px per side."""
    long_side = draw(st.floats(0.01, 3.0))
    aspect = draw(st.floats(1.0, 64.0))
    w, h = (long_side, max(long_side / aspect, 0.01))
    if draw(st.booleans()):
        w, h = h, w
    px_long = draw(st.integers(1, 8192))
    px_short = max(1, px_long // draw(st.integers(1, 64)))
    tex = (px_long, px_short) if w >= h else (px_short, px_long)
    pins = draw(st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), max_size=4))
    angle = draw(st.floats(-math.pi, math.pi))
    return (w, h), tex, pins, angle


@st.composite
def solver_configs(draw, max_steps=50, max_damping=5.0):
    """dt from 1/240 to 1/15 s, 1 to ``max_steps`` substeps and sweeps, either model (the chords
    with either square root), in grid or colour order (the faster on a card)."""
    model = draw(st.sampled_from(["paper", "chords"]))
    return wb.SimConfig(
        dt=draw(st.floats(1 / 240, 1 / 15)),
        model=model,
        substeps=draw(st.integers(1, max_steps)),
        iterations=draw(st.integers(1, max_steps)),
        sqrt=draw(st.sampled_from(["approx", "exact"])) if model == "chords" else "approx",
        damping=draw(st.floats(0.0, max_damping)),
        solver=draw(st.sampled_from(["gauss-seidel", "colored"])),
    )


@st.composite
def scenes(draw):
    cfg = draw(solver_configs())
    fliers = draw(st.lists(flier_specs(), min_size=1, max_size=3))
    wind = wb.Wind(velocity=(draw(st.floats(-30, 30)), draw(st.floats(-30, 30)), draw(st.floats(-10, 10))),
                   gust=draw(st.floats(0, 1)), seed=draw(st.integers(0, 100)))
    return cfg, fliers, wind


def build(cfg, fliers):
    span = max(max(s) for s, _, _, _ in fliers) * 1.5 + 0.1
    board = wb.Board(size=(max(2.0, span), max(1.2, span)), config=cfg, device="cpu")
    for size, tex, pins, angle in fliers:
        # a rotated flier needs room for its diagonal
        board.add_flier(size, tex, center=(board.size[0] / 2, board.size[1] / 2), angle=angle, pins=pins)
    return board


def kept_scene(path, **settings):
    """``(config, fliers, file)`` of the board that benchmarks/stress_probe.py kept in ``path`` (an
    .npz of its solver settings as JSON, its fliers' specs and every flier's state): its settings
    with ``settings`` over them, and its fliers' specs as ``build`` takes them."""
    d = np.load(path)
    kept = json.loads(str(d["config"]))
    kept.update(kept_rules(kept))  # kept before a rule: its previous positions are of the recorded substep
    kept.setdefault("model", "chords")  # kept before the paper model
    if kept.get("wind") is not None:
        kept["wind"] = wb.Wind(**{k: tuple(v) if isinstance(v, list) else v for k, v in kept["wind"].items()})
    cfg = wb.SimConfig(**{**{k: tuple(v) if isinstance(v, list) else v for k, v in kept.items()}, **settings})
    fliers = [(tuple(s), tuple(t), [tuple(p) for p in pins], a) for s, t, pins, a in json.loads(str(d["fliers"]))]
    return cfg, fliers, d


def kept_board(path, **settings):
    """The board that benchmarks/stress_probe.py kept in ``path`` (``kept_scene``), rebuilt by
    ``build``, its state written back and awake."""
    cfg, fliers, d = kept_scene(path, **settings)
    board = build(cfg, fliers)
    for i, f in enumerate(board.fliers):
        board.set_positions(f, d[f"pos_{i}"].reshape(*f.shape, 3), d[f"prev_{i}"].reshape(*f.shape, 3))
    board.wake()
    return board


def affordable(cfg, fliers):
    """``cfg`` with its sweeps, then its substeps, reduced until a simulated second fits the budget
    (the drawn values are kept whenever they fit: most examples keep them)."""
    shapes = [(grid.grid_shape(tex, size), size) for size, tex, _, _ in fliers]
    counts = [(sum(grid.constraint_counts(nx, ny).values()), size, max(nx, ny) - 1,
               min(size[0] / (nx - 1), size[1] / (ny - 1))) for (ny, nx), size in shapes]
    frames = math.ceil(1.0 / cfg.dt)

    def work(it, sub):  # slender, fine and short-celled fliers take more substeps (SimConfig.substeps_for)
        c = dataclasses.replace(cfg, substeps=sub)
        return frames * it * sum(n * c.substeps_for(*size, cells, cell) for n, size, cells, cell in counts)

    it, sub = cfg.iterations, cfg.substeps
    while work(it, sub) > WORK_BUDGET and (it > 1 or sub > 1):
        if it >= sub:
            it = max(1, it // 2)
        else:
            sub = max(1, sub // 2)
    return dataclasses.replace(cfg, iterations=it, substeps=sub)


def frames_for(board, seconds):
    return max(2, math.ceil(seconds / board.config.dt))


def check_sane(board):
    w, h = board.size
    depth = board.config.depth
    for f in board.fliers:
        p = board.positions(f)
        assert np.isfinite(p).all(), f"{f} went non-finite"
        assert np.isfinite(board.velocities(f)).all(), f"{f} has non-finite velocities (previous positions)"
        assert (p[..., 0] >= 0).all() and (p[..., 0] <= w).all()
        assert (p[..., 1] >= 0).all() and (p[..., 1] <= h).all()
        assert (p[..., 2] >= 0).all() and (p[..., 2] <= depth).all(), "a particle went behind the board or past the glass"


@st.composite
def soft_scenes(draw):
    """``scenes()`` with XPBD compliance on the stretch and shear constraints and on the bending
    ones, each 0 or 10^-6 to 10 m/N (log-uniform): from nearly rigid to paper that sags like cloth.
    Run by the generic kernel (the register kernel gives its bits on the CPU:
    test_physics.py::test_unrolled_kernel_matches_generic_kernel)."""
    cfg, fliers, wind = draw(scenes())
    soft = st.one_of(st.just(0.0), st.floats(-6.0, 1.0).map(lambda e: 10.0 ** e))
    return (dataclasses.replace(cfg, model="chords", compliance=draw(soft), bending_compliance=draw(soft), long_range=False),
            fliers, wind)


@given(scenes(), st.data())
def test_violent_gestures_never_break_the_board(scene, data):
    assert_violence_never_breaks(scene, data)


@given(soft_scenes(), st.data())
def test_violent_gestures_never_break_soft_paper(scene, data):
    assert_violence_never_breaks(scene, data)


def assert_violence_never_breaks(scene, data):
    """A second of violent gestures (grabs jumping up to 2 m a frame or off the board, pins added
    and removed every frame, gusts), then a second of calm: nothing goes non-finite, behind the
    board, past the glass or off it, and no flier is lost."""
    cfg, fliers, wind = scene
    cfg = affordable(cfg, fliers)
    board = build(cfg, fliers)
    calm = build(cfg, fliers)
    original_pins = list(board.pins)
    board.set_wind(wind)
    n = frames_for(board, 1.0)
    grab = None
    for _ in range(n):
        action = data.draw(st.sampled_from(["none", "grab", "jump", "release", "pin", "unpin"]))
        point = (data.draw(st.floats(-1.0, board.size[0] + 1.0)), data.draw(st.floats(-1.0, board.size[1] + 1.0)))
        if action == "grab" and grab is None:
            inside = (min(max(point[0], 0.0), board.size[0]), min(max(point[1], 0.0), board.size[1]))
            grab = board.grab(inside)
        elif action == "jump" and grab is not None:  # up to 2 m in a frame, possibly off the board
            step = (data.draw(st.floats(-2, 2)), data.draw(st.floats(-2, 2)))
            board.move_grab(grab, (grab.point[0] + step[0], grab.point[1] + step[1]))
        elif action == "release" and grab is not None:
            board.release(grab)
            grab = None
        elif action == "pin":
            f = board.fliers[data.draw(st.integers(0, board.flier_count - 1))]
            uv = (data.draw(st.floats(0, 1)), data.draw(st.floats(0, 1)))
            try:
                board.pin(f, uv)
            except ValueError as e:  # the particle is held by the grab: refused, and said so
                assert "held by a grab" in str(e)
        elif action == "unpin" and board.pins:
            board.unpin(board.pins[data.draw(st.integers(0, len(board.pins) - 1))])
        board.step()
    check_sane(board)
    assert board.flier_count == len(fliers)

    # violence stops: the pins added during it go, the finger lifts, the wind drops
    if grab is not None:
        board.release(grab)
    for pin in board.pins:
        if pin not in original_pins:
            board.unpin(pin)
    for pin in original_pins:
        if not pin.alive:
            board.pin(pin.flier, pin.uv)
    board.set_wind(None)
    recover = frames_for(board, 1.0)
    board.step(recover)
    calm.step(recover)
    check_sane(board)
    assert board.flier_count == len(fliers)


@st.composite
def calm_scenes(draw):
    return draw(solver_configs(max_steps=20, max_damping=2.0)), draw(st.lists(flier_specs(), min_size=1, max_size=3))


HOLDS = 0.005  # the solver holds the paper: every constraint, bending included, within 0.5 % of its rest length


@settings(suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.large_base_example])
@given(calm_scenes())
# a 1 cm flier landing on a corner at one sweep a substep, deformed by the impact: the frame's
# impact moved its rebounding particles too and it bounced from 0.6 m to the board's top
@example(scene=(wb.SimConfig(dt=1 / 240, substeps=8, iterations=1, damping=0.0), [((0.01, 0.01), (1, 1), [], 1.0)]))
# the bouncing strip above
@example(scene=(wb.SimConfig(dt=1 / 32, substeps=12, iterations=8, damping=1.0), [((2.0, 1 / 22), (1, 1), [(0.0, 0.0)], 0.0)]))
# an undamped pendulum at one substep of 1/32 s, whose sum swings by 0.2 % within a swing
@example(scene=(wb.SimConfig(dt=1 / 32, substeps=1, iterations=12, damping=0.0), [((0.25, 0.25), (1, 1), [(0.0, 0.0)], 0.0)]))
def test_energy_never_grows_without_wind_or_grabs_while_the_solver_holds_the_paper(scene):
    """Kinetic plus potential energy never grows from one second to the next: the sum one second
    in is no larger than at the start, and each later second's largest sum (sampled every frame)
    is no larger than the second's before.

    The largest, not a sample at the second's end: a long strip on a pin bounces on its own
    stretch (a 2 m strip at 12 x 8 sweeps of a 1/32 s frame, with a period of 0.375 s), trading
    3e-4 J with the constraints, which the sum leaves out; samples a second apart land on
    different phases of that bounce (one rose by 2.7e-4 J), while its peaks fall. The first
    second is a sample against the start, which is a single sample: the sum of an undamped
    pendulum at one substep of 1/32 s swings by 0.2 % within a swing (Verlet's energy error,
    of order (omega h)^2), so a peak would stand above the start.

    Asserted where the solver holds the paper (all constraints within ``HOLDS`` at every sample).
    Where it does not (one sweep per frame on a large sheet, say), the under-resolved constraints
    act as springs whose elastic energy the sum leaves out, and the sum swings as they stretch
    and recoil: benchmarks/RESULTS.md, section 4, lists such scenes. Within ``HOLDS`` a long
    sheet still stores some: from one second to the next the sum may grow by what its relaxing
    stretch gives back, at most its weight (gravity and push) times the length its worst strain
    gave up along its diagonal (a 1.28 m strip at rest on one pin rose 3 mm, 1.3e-4 J, as its
    worst strain fell from 0.49 % to 0.28 %).

    The scheme is tested in float64. In float32 the rounding of ``x + (x - x_prev)`` is a random
    walk of the velocity of about ulp(x) / h per substep: with a 3 m sheet at 12 substeps of a
    1/240 s frame, about 1 cm/s per second, which the energy shows. The tolerance is 1e-3 of the
    energy plus a micrometre of height for the mass."""
    cfg, fliers = scene
    cfg = dataclasses.replace(affordable(cfg, fliers), precision="float64")
    board = build(cfg, fliers)
    per_second = frames_for(board, 1.0)
    every = [fam.name for fam in board.model.families if fam.arity == 2]

    def worst_strains():
        return np.array([wb.flier_stretch(board, f, families=every)["max"] for f in board.fliers])

    board.step(1)
    start, strains = wb.energy(board)["total"], [worst_strains()]
    peaks = []
    for _ in range(3):  # each second's largest sum, sampled every frame
        top = -math.inf
        for _ in range(per_second):
            board.step()
            top = max(top, wb.energy(board)["total"])
        peaks.append(top)
        strains.append(worst_strains())
        if len(peaks) == 1:
            after_one = wb.energy(board)["total"]
    check_sane(board)
    assume(max(s.max() for s in strains[1:]) < HOLDS)
    mass = np.array([float(board.masses(f).sum()) for f in board.fliers])
    weight = mass * (float(np.linalg.norm(cfg.gravity)) + cfg.push)  # N
    diagonal = np.array([math.hypot(*f.size) for f in board.fliers])  # m
    tolerance = 1e-3 * max(abs(e) for e in [start] + peaks) + mass.sum() * 9.81 * 1e-6

    def released(k):  # what a flier's relaxing stretch can give back: its weight times the length it gave up
        return float((weight * diagonal * np.maximum(strains[k] - strains[k + 1], 0.0)).sum())

    # the first second against the start (a sample each: the start is one), then each second's peak
    assert after_one <= start + tolerance + released(0), (start, after_one, peaks, strains)
    for k in (1, 2):
        assert peaks[k] <= peaks[k - 1] + tolerance + released(k), (start, peaks, strains)


@pytest.mark.parametrize("kernel", ["generic", "unrolled"])
def test_hurricane_at_a_long_frame_time_stays_finite(kernel):
    """30 m/s toward the viewer at dt = 1/15 s: explicit quadratic drag would overshoot and blow
    up; the drag limiter keeps every particle and velocity finite and under the speed cap."""
    cfg = wb.SimConfig(dt=1 / 15, substeps=1, iterations=15, kernel=kernel,
                       wind=wb.Wind(velocity=(24.0, 0.0, 18.0), gust=0.5, seed=2))
    board = wb.Board(config=cfg, device="cpu")
    board.add_flier((0.21, 0.297), (512, 512), center=(0.5, 0.7), pins=[(0, 1), (1, 1)])
    board.add_flier((0.105, 0.148), (256, 256), center=(1.5, 0.4))
    board.step(30)
    check_sane(board)
    for f in board.fliers:
        assert np.linalg.norm(board.velocities(f), axis=-1).max() <= cfg.max_speed * 1.001


SWEEPS_PER_SECOND = 600  # the default makes 720 (3 substeps x 4 sweeps at 60 frames/s), the seed 900
#: paper at rest carrying its own weight: the seed's 15 sweeps leave 0.46 % RMS in an A4 flier
#: hanging from two pins at dt = 1/60 s, and a 1 m sheet blown against the glass and standing on the
#: ledge at one substep of 1/16 s keeps 0.54 % (the sag per step grows as g dt^2)
RESTING_RMS = 0.01


@st.composite
def recovering_scenes(draw):
    """Scenes whose solver relaxes at least SWEEPS_PER_SECOND times a second (anywhere in the
    allowed dt and substep ranges): the recovery within a second is a property of such solvers;
    one sweep per frame at 24 frames/s can't relax a sheet stretched by metres in 24 sweeps. And
    with at least the default damping (0.5/s, the air's): without any, a sheet flung by the
    violence keeps its energy, flying and ringing, and nothing makes it settle in a second."""
    cfg, fliers, wind = draw(scenes())
    need = math.ceil(SWEEPS_PER_SECOND * cfg.dt / cfg.substeps)
    damping = max(cfg.damping, 0.5)
    return dataclasses.replace(cfg, iterations=max(cfg.iterations, need), damping=damping), fliers, wind


#: paper-like (the stability map's line, benchmarks/stability.py): RMS stretch under 5 %
PAPER_LIKE_RMS = 0.05


def violent_second(board, data):
    """Grabs jumping up to 2 m a frame or off the board, pins added and removed every frame and
    gusts (``board``'s wind) for a second; then the violence stops: the added pins go, the
    finger lifts, the wind drops."""
    added, grab = [], None
    for _ in range(frames_for(board, 1.0)):
        action = data.draw(st.sampled_from(["none", "grab", "jump", "release", "pin", "unpin"]))
        point = (data.draw(st.floats(-1.0, board.size[0] + 1.0)), data.draw(st.floats(-1.0, board.size[1] + 1.0)))
        if action == "grab" and grab is None:
            grab = board.grab((min(max(point[0], 0.0), board.size[0]), min(max(point[1], 0.0), board.size[1])))
        elif action == "jump" and grab is not None:
            board.move_grab(grab, point)
        elif action == "release" and grab is not None:
            board.release(grab)
            grab = None
        elif action == "pin":
            f = board.fliers[data.draw(st.integers(0, board.flier_count - 1))]
            try:
                added.append(board.pin(f, (data.draw(st.floats(0, 1)), data.draw(st.floats(0, 1)))))
            except ValueError as e:
                assert "held by a grab" in str(e)
        elif action == "unpin" and added:
            board.unpin(added.pop(data.draw(st.integers(0, len(added) - 1))))
        board.step()
    if grab is not None:
        board.release(grab)
    for pin in added:
        board.unpin(pin)
    board.set_wind(None)


def violent_scene(scene, data):
    """The board after a violent second, and its undisturbed twin run for as long: the scene's
    solver within the work budget, which must keep SWEEPS_PER_SECOND."""
    cfg, fliers, wind = scene
    cfg = affordable(cfg, fliers)
    assume(cfg.substeps * cfg.iterations / cfg.dt >= SWEEPS_PER_SECOND)  # the work budget kept it
    board, calm = build(cfg, fliers), build(cfg, fliers)
    board.set_wind(wind)
    violent_second(board, data)
    calm.step(frames_for(board, 1.0))
    return board, calm


def normal_figure(calm, frames):
    """The twin's largest RMS stretch over its next ``frames`` frames (a flier of the twin lands on
    the ledge or topples too, at its own time)."""
    worst = wb.stretch(calm)["rms"]
    for _ in range(frames):
        calm.step()
        worst = max(worst, wb.stretch(calm)["rms"])
    return worst


def kept_figure(board, n):
    """The largest RMS stretch ``board`` shows from 1.5 s to 3 s after the violence, ``n`` frames
    a second, stepped on from 1 s after it."""
    board.step(n // 2)
    keeps = 0.0
    for _ in range(2 * n - n // 2):
        board.step()
        keeps = max(keeps, wb.stretch(board)["rms"])
    return keeps


@settings(phases=[Phase.explicit, Phase.reuse, Phase.generate])  # shrinking a 5 s scene takes minutes
@given(recovering_scenes(), st.data())
def test_stretch_settles_within_a_second_after_violence(scene, data):
    """After the violent second, one second of calm brings the stretch down to its normal figure
    (the largest the undisturbed twin shows in that second), or to what the paper keeps from
    then on (the largest it shows from 1.5 s to 3 s after the violence: the pose it ends in, and
    the swing a gust left, which the twin does not have: a 2.6 m strip on a pin blown at 13 m/s
    still swings at 3 m/s two seconds later, at 0.5-1.1 % RMS, with damping at 0.5/s; that swing
    larger by the damping's decay over the half second before), and three
    seconds after the violence the paper is paper-like. Asserted where the solver holds the
    paper at rest: where the undisturbed twin itself goes over the paper-like line in the same
    second and a half (a 1 cm flier on the ledge keeps 7 % RMS under its own weight at one
    substep of 1/75 s and 8 sweeps, as gravity moves it half a cell a substep; large sheets at
    600 sweeps a second keep 9 %), there is no figure to come back to.

    The violence can leave paper in a pose that a sheet of distance constraints keeps strained,
    where real paper would not: a coarse strip bent in an arc between its pin, the ledge and the
    glass (1.6 % RMS: its bending constraints are as stiff as its stretch ones). Poses held only
    by symmetry (paper turned over flat on the board) buckle out when they come to rest
    (kernels/sleep.py); paper tangled through itself or crushed, or folded through at a few cells
    of a long flier, is put back into its shape (kernels/restore.py). benchmarks/RESULTS.md,
    section 4, has the counterexamples; benchmarks/stress_probe.py finds and replays them."""
    board, calm = violent_scene(scene, data)
    n = frames_for(board, 1.0)
    board.step(n)
    normal = normal_figure(calm, n)
    after = wb.stretch(board)
    keeps = kept_figure(board, n)  # what the paper keeps from 1.5 s to 3 s after the violence
    check_sane(board)
    # the solver holds this paper undisturbed: the twin's whole last second and a half, not one
    # frame of it (a strip that the solver cannot hold swings down from its pins, at 1.8 % RMS
    # on its way through its shape, 13 % hanging)
    twin_keeps = kept_figure(calm, n)
    assume(twin_keeps <= PAPER_LIKE_RMS)
    settled = wb.stretch(board)
    assert settled["rms"] <= PAPER_LIKE_RMS, (settled, twin_keeps)
    # a swing's stretch is centripetal, as v^2, which the damping takes down by exp(-2 d t): by
    # exp(-d) over the half second from 1 s to 1.5 s (a 1.9 m x 5 cm strip on a pin, blown at
    # 13 m/s: 1.19 % at 1 s, 0.78 % from 1.5 s, d = 0.5/s; a 2.8 m strip on a pin knocking on
    # the glass: 1.12 % and 0.30 %, d = 1.5/s); at most e^2 (d = 2/s), so that a flier strained
    # at 1 s by anything but a swing cannot hide behind heavy damping
    swing = math.exp(min(board.config.damping, 2.0))
    assert after["rms"] <= max(1.5 * normal + 0.002, RESTING_RMS, swing * keeps + 0.002), (after, keeps, normal)


@st.composite
def paper_recovering_scenes(draw):
    """``recovering_scenes()`` of the paper model (the default): its long-range attachments, and
    none of the chords' settings."""
    cfg, fliers, wind = draw(recovering_scenes())
    return dataclasses.replace(cfg, model="paper", sqrt="approx", compliance=0.0, bending_compliance=0.0,
                               long_range=True), fliers, wind


# probes of 40 examples each (python benchmarks/stress_probe.py --property strict --seed S
# --examples 40, 2026-12-20): seeds 3 to 6 pass 160 of 160
@settings(phases=[Phase.explicit, Phase.reuse, Phase.generate])  # shrinking a 5 s scene takes minutes
@given(paper_recovering_scenes(), st.data())
def test_stretch_recovers_the_undisturbed_figure_within_a_second_after_violence(scene, data):
    """The stricter property, of the paper model: one second after the violence the stretch is
    back under its normal figure (the largest the undisturbed twin shows in that second), or what
    paper carrying its own weight shows at rest (RESTING_RMS), whichever is larger, whatever pose
    the paper ended in. (The seed's chords fail it where pins, the ledge or the glass hold paper
    bent, folded or twisted: their rigid two-cell bending chords stretch it 1.5-3 % RMS there.)"""
    board, calm = violent_scene(scene, data)
    n = frames_for(board, 1.0)
    board.step(n)
    normal = normal_figure(calm, n)
    check_sane(board)
    after = wb.stretch(board)
    assert after["rms"] <= max(1.5 * normal + 0.002, RESTING_RMS), (after, normal)


def test_default_solver_recovers_within_a_second_after_violence():
    """A pinned flier jerked 2 m in one frame, blown by 30 m/s, then let go: one second later its
    stretch is back under what the undisturbed flier shows."""

    def scene():
        board = wb.Board(config=wb.SimConfig(), device="cpu")
        f = board.add_flier((0.21, 0.297), (512, 512), center=(1.0, 0.7), pins=[(0, 1), (1, 1)])
        return board, f

    board, f = scene()
    calm, g = scene()
    board.set_wind(wb.Wind(velocity=(24.0, 0.0, 18.0), gust=1.0, seed=3))
    grab = board.grab(tuple(board.positions(f)[0, 3, :2] + [0.0, 0.005]))
    for k in range(30):
        board.move_grab(grab, (1.0 + 2.0 * (-1) ** k, 0.1 + 0.04 * k))  # 2 m jumps, off the board and back
        board.step()
    board.release(grab)
    board.set_wind(None)
    violent = wb.flier_stretch(board, f)
    board.step(60)
    calm.step(90)
    check_sane(board)
    after, normal = wb.flier_stretch(board, f), wb.flier_stretch(calm, g)
    assert violent["rms"] > 3 * normal["rms"]  # the violence did stretch it
    assert after["rms"] <= 1.5 * normal["rms"] + 0.002, (violent, after, normal)
    assert after["max"] <= 1.5 * normal["max"] + 0.005, (violent, after, normal)


def test_two_hundred_fliers_stacked_at_one_spot():
    board = wb.Board(config=wb.SimConfig(wind=wb.Wind(velocity=(5.0, 0.0, 2.0), gust=1.0)), device="cpu")
    fs = board.add_fliers([(0.21, 0.297)] * 200, (512, 512), [(1.0, 0.6)] * 200, pins=[[(0.5, 1.0)]] * 200)
    assert [f.layer for f in fs] == list(range(200))  # each on top of the last
    g = board.grab((1.0, 0.5))
    assert g.flier is fs[-1]  # the topmost is grabbed
    board.move_grab(g, (3.0, -1.0))
    board.step(30)
    board.release(g)
    board.step(30)
    check_sane(board)
    assert board.flier_count == 200


def test_coincident_particles_and_tiny_fliers_stay_finite():
    board = wb.Board(device="cpu")
    f = board.add_flier((0.2, 0.2), (512, 512), center=(1.0, 0.6), pins=[(0, 1)])
    tiny = board.add_flier((1e-4, 1e-4), (0, 0), center=(0.5, 0.6))
    pos = board.positions(f).reshape(-1, 3).copy()
    pos[1:] = pos[0] + np.array([0.0, 0.0, 0.01])  # all free particles at one point
    board.set_positions(f, pos.reshape(*f.shape, 3))
    board.step(120)
    check_sane(board)
    assert wb.flier_stretch(board, f)["max"] < 0.5  # and the flier unfolds itself from the point
    assert np.isfinite(board.positions(tiny)).all()


def floats_or_bad(lo, hi):
    """Floats in [lo, hi], now and then NaN or an infinity."""
    return st.one_of(st.floats(lo, hi), st.sampled_from([float("nan"), float("inf"), -float("inf")]))


class BoardFuzzer(RuleBasedStateMachine):
    """Random public calls in random orders, good and bad: nothing crashes, bad calls raise
    ValueError/TypeError and change nothing, and no flier is lost."""

    @initialize(wind=st.booleans())
    def setup(self, wind):
        cfg = wb.SimConfig(substeps=2, iterations=3, wind=wb.Wind(velocity=(3.0, 0.0, 1.0)) if wind else None)
        self.board = wb.Board(config=cfg, device="cpu")
        self.expected = 0
        self.other = wb.Board(device="cpu")
        self.foreign = self.other.add_flier((0.1, 0.1), (0, 0), center=(0.5, 0.5))

    def refused(self, call):
        before = self.snapshot()
        try:
            call()
        except (ValueError, TypeError):
            assert self.snapshot() == before
            return True
        return False

    def snapshot(self):
        b = self.board
        return (b.frame, [f.id for f in b.fliers], [(p.flier.id, p.uv) for p in b.pins],
                [(g.flier.id, g.point) for g in b.grabs],
                b"".join(b.positions(f).tobytes() for f in b.fliers))

    @rule(w=floats_or_bad(-0.5, 0.6), h=st.floats(-0.5, 0.6), x=st.floats(-1, 3), y=st.floats(-1, 2),
          px=st.integers(-10, 3000), angle=floats_or_bad(-10, 10))
    def add(self, w, h, x, y, px, angle):
        fs = []
        if not self.refused(lambda: fs.append(self.board.add_flier((w, h), (px, px), center=(x, y), angle=angle))):
            self.expected += 1

    @precondition(lambda self: self.board.flier_count > 0)
    @rule(k=st.integers(0, 1000))
    def remove(self, k):
        f = self.board.fliers[k % self.board.flier_count]
        self.board.remove_flier(f)
        self.expected -= 1
        assert self.refused(lambda: self.board.remove_flier(f))

    @precondition(lambda self: self.board.flier_count > 0)
    @rule(k=st.integers(0, 1000), u=floats_or_bad(-0.5, 1.5), v=st.floats(-0.5, 1.5))
    def pin(self, k, u, v):
        f = self.board.fliers[k % self.board.flier_count]
        self.refused(lambda: self.board.pin(f, (u, v)))

    @precondition(lambda self: self.board.pins)
    @rule(k=st.integers(0, 1000))
    def unpin(self, k):
        self.board.unpin(self.board.pins[k % len(self.board.pins)])

    @rule(x=floats_or_bad(-1, 3), y=st.floats(-1, 2))
    def grab(self, x, y):
        self.refused(lambda: self.board.grab((x, y)))

    @precondition(lambda self: self.board.grabs)
    @rule(x=floats_or_bad(-5, 5), y=st.floats(-5, 5))
    def move(self, x, y):
        self.refused(lambda: self.board.move_grab(self.board.grabs[0], (x, y)))

    @precondition(lambda self: self.board.grabs)
    @rule()
    def release(self):
        self.board.release(self.board.grabs[0])

    @rule(n=st.integers(-2, 5))
    def step(self, n):
        self.refused(lambda: self.board.step(n))

    @rule()
    def foreign_handles(self):
        assert self.refused(lambda: self.board.pin(self.foreign, (0.5, 0.5)))
        assert self.refused(lambda: self.board.remove_flier(self.foreign))

    @rule(speed=floats_or_bad(-40, 40))
    def wind(self, speed):
        try:
            w = wb.Wind(velocity=(speed, 0.0, 0.0))
        except ValueError:
            return
        self.board.set_wind(w)

    @invariant()
    def nothing_lost(self):
        if hasattr(self, "board"):
            assert self.board.flier_count == self.expected
            for f in self.board.fliers:
                assert np.isfinite(self.board.positions(f)).all()


BoardFuzzer.TestCase.settings = hypothesis.settings(hypothesis.settings(), stateful_step_count=25)
test_public_api_fuzz = BoardFuzzer.TestCase
