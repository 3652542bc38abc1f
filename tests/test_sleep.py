"""Sleeping: resting fliers are skipped until something wakes them, and wake up as if they had
never slept."""

import numpy as np
import pytest

import warpboard as wb
from conftest import A4, at_rest, hanging_board, write_positions

KERNELS = ["generic", "unrolled"]


def settled(kernel, **kw):
    """A pinned flier and a loose one on the ledge, run until both are still (5 s: the loose one
    sleeps about 4 s after it is dropped)."""
    board, pinned = hanging_board(config=wb.SimConfig(kernel=kernel, **kw))
    loose = board.add_flier(A4, (512, 512), center=(0.4, 0.6))
    board.step(300)
    return board, pinned, loose


@pytest.mark.parametrize("kernel", KERNELS)
def test_resting_fliers_fall_asleep_and_are_not_stepped(kernel):
    board, pinned, loose = settled(kernel)
    assert board.is_asleep(pinned) and board.is_asleep(loose)
    assert board.asleep_count == 2
    before = [board.positions(f).copy() for f in (pinned, loose)]
    np.testing.assert_array_equal(board.velocities(pinned), 0.0)  # put to sleep at rest
    board.step(60)
    for f, p in zip((pinned, loose), before):
        np.testing.assert_array_equal(board.positions(f), p)  # not a bit moved: not stepped


@pytest.mark.parametrize("kernel", KERNELS)
def test_a_moving_or_held_flier_stays_awake(kernel):
    board, f = hanging_board(config=wb.SimConfig(kernel=kernel, damping=0.0))
    board.grab(tuple(board.positions(f)[0, 0, :2]))
    board.step(120)  # held still for 2 s: still awake, because a finger holds it
    assert not board.is_asleep(f)
    swing = wb.Board(config=board.config, device="cpu")
    g = swing.add_flier(A4, (512, 512), center=(1.0, 0.7), angle=0.3, pins=[(0.0, 1.0)])
    swing.step(300)  # swinging about one pin without damping: awake
    assert not swing.is_asleep(g)


@pytest.mark.parametrize("event", ["grab", "pin", "unpin", "wind", "wake"])
def test_touch_pins_wind_and_wake_wake_a_sleeping_flier(event):
    board, pinned, loose = settled("generic")
    if event == "grab":
        board.grab(tuple(board.positions(pinned)[0, 3, :2]))
    elif event == "pin":
        board.pin(pinned, (0.5, 0.5))
    elif event == "unpin":
        board.unpin(board.pins[0])
    elif event == "wind":
        board.set_wind(wb.Wind(velocity=(0.0, 0.0, 2.0)))
    else:
        board.wake(pinned)
    assert not board.is_asleep(pinned)
    assert board.is_asleep(loose) == (event not in ("wind",))  # only the wind reaches every flier
    board.wake()
    assert board.asleep_count == 0


@pytest.mark.parametrize("kernel", KERNELS)
def test_a_woken_flier_moves_as_one_that_never_slept(kernel):
    sleepy, f, _ = settled(kernel)
    awake, g, _ = settled(kernel, sleep_speed=0.0)
    assert sleepy.is_asleep(f) and not awake.is_asleep(g)
    np.testing.assert_allclose(sleepy.positions(f), awake.positions(g), atol=1e-5)
    grabs = [b.grab(tuple(b.positions(h)[0, 3, :2])) for b, h in ((sleepy, f), (awake, g))]
    worst = 0.0
    for k in range(60):  # drag the bottom edge 10 cm sideways, then let go
        for b, grab in zip((sleepy, awake), grabs):
            if k < 30:
                b.move_grab(grab, (grab.point[0] + 0.1 / 30, grab.point[1]))
            elif k == 30:
                b.release(grab)
            b.step()
        worst = max(worst, float(np.abs(sleepy.positions(f) - awake.positions(g)).max()))
    moved = float(np.abs(awake.positions(g)[0, 3] - sleepy.positions(f)[0, 3]).max())
    # 0.5 mm, against a drag of 100 mm: the start's float rounding (0.1 um) grows to 0.2 mm out of
    # the board's plane as the released paper falls back onto it (CPU, commit fa9d3a6)
    assert worst < 5e-4, worst
    assert moved < 1e-4


def turned_over_strip(kernel):
    """(The chords: the buckle checks are the chords' mend; kernels/shape_checks.py.) A 1.03 m x 4 cm strip (2 x 10 particles) on two pins at its top edge, lying flat on the
    board with its lower five rows turned over about its long axis, at rest: an equilibrium only
    by symmetry about the board's plane (found by the stress tests, benchmarks/RESULTS.md s. 4)."""
    solver = "colored" if kernel == "tiled" else "gauss-seidel"
    board = wb.Board(config=wb.SimConfig(model="chords", dt=1 / 34, substeps=11, iterations=15, kernel=kernel,
                                         solver=solver),
                     device="cpu")
    f = board.add_flier((0.04, 1.03), (512, 512), center=(1.0, 0.6), pins=[(0, 1), (1, 1)])

    def turn(xyz):
        axis = xyz[..., 0].mean()
        xyz[:5, :, 0] = 2 * axis - xyz[:5, :, 0]

    write_positions(board, f, turn)
    at_rest(board, f)
    return board, f


@pytest.mark.parametrize("kernel", ["generic", "unrolled", "tiled"])
def test_paper_turned_over_flat_on_the_board_buckles_out_instead_of_sleeping(kernel):
    board, f = turned_over_strip(kernel)
    assert f.shape == (10, 2)
    squeezed = wb.flier_stretch(board, f)
    assert squeezed["rms"] > 0.015 and np.all(board.positions(f)[..., 2] == 0.0)  # flat and strained
    lifted = False
    for _ in range(34):  # one second: lifted when it comes to rest, and awake
        board.step()
        lifted |= bool(board.positions(f)[..., 2].max() > 0.0)
        assert not board.is_asleep(f)
    assert lifted
    assert wb.flier_stretch(board, f)["rms"] < 0.1 * squeezed["rms"]  # turned back: 0.1 % left


@pytest.mark.parametrize("dt, iterations", [(1 / 75, 8), (1 / 17, 36)])
def test_paper_crushed_flat_on_the_ledge_opens_out_instead_of_sleeping(dt, iterations):
    """A 1 cm flier squashed into a line along the ledge, 45 % short, as a landing at 3.4 m/s
    left it before landings stopped fliers whole (tests/test_physics.py): when it comes to rest
    that way it is lifted and opens out, lying on the ledge. At 1/17 s the push toward the board
    takes back 1.7 mm a substep: a lift of a quarter of the cell (0.8 mm) fell back before the
    constraints could open the flier, and it was lifted again every half second. (The shape
    restore is off: this is the rest check's work.)"""
    board = wb.Board(config=wb.SimConfig(model="chords", dt=dt, substeps=1, iterations=iterations, restore_strain=0.0),
                     device="cpu")
    f = board.add_flier((0.01, 0.01), (1, 1), center=(1.0, 0.6))

    def crush(xyz):
        cx = xyz[..., 0].mean()
        xyz[..., 0] = cx + 0.55 * (xyz[..., 0] - cx) + 1e-4 * np.arange(4)[:, None]  # rows a hair apart
        xyz[..., 1] = 0.0

    write_positions(board, f, crush)
    at_rest(board, f)
    assert wb.flier_stretch(board, f)["rms"] > 0.3
    board.step(round(2.0 / dt))
    assert wb.flier_stretch(board, f)["rms"] < 0.01
    assert board.positions(f)[..., 1].min() == 0.0  # on the ledge


def test_paper_pinned_flat_and_squeezed_by_its_weight_still_sleeps_flat():
    """Paper on four pins sags between them, squeezed by 2 % over its lower pins at 3 substeps
    (``fine_cells=0``: its 10 cells would take 6, and sag less), but faces one way: lifting it
    would make an arch that the push loads (worse: 4 %), so it sleeps flat."""
    board = wb.Board(config=wb.SimConfig(model="chords", fine_cells=0), device="cpu")
    f = board.add_flier((0.4, 0.3), (1024, 768), center=(1.0, 0.4), pins=[(0, 1), (1, 1), (0, 0), (1, 0)])
    board.step(60)
    assert board.is_asleep(f)
    assert wb.flier_stretch(board, f)["max"] > 0.02  # squeezed past the buckling figure
    np.testing.assert_array_equal(board.positions(f)[..., 2], 0.0)


def test_sleeping_is_compiled_out_when_off_and_under_wind():
    board, f = hanging_board(sleep_speed=0.0)
    board.step(180)
    assert not board.is_asleep(f)
    breeze, g = hanging_board()
    breeze.set_wind(wb.Wind(velocity=(0.0, 0.0, 0.01), gust=0.0))  # a breath: nearly still, never asleep
    breeze.step(180)
    assert not breeze.is_asleep(g)


STILL_AIR = wb.Wind(velocity=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("kernel", ["generic", "unrolled", "tiled"])
def test_fliers_fall_asleep_in_still_air_as_without_air(kernel):
    """Still air drags only paper that moves through it: a pinned flier and a loose one come to
    rest in it where they rest without air and fall asleep as they do there (in colour order the
    loose one on the ledge, with or without air, is still settling at 3 s and sleeps at 3.2 s),
    and setting still air wakes none; a wind that moves wakes them."""
    solver = "colored" if kernel == "tiled" else "gauss-seidel"
    air, pinned, loose = settled(kernel, solver=solver, wind=STILL_AIR)
    none, p0, l0 = settled(kernel, solver=solver)
    assert air.is_asleep(pinned)
    asleep = air.asleep_count
    for f, g in ((pinned, p0), (loose, l0)):
        assert air.is_asleep(f) == none.is_asleep(g)
        np.testing.assert_allclose(air.positions(f), none.positions(g), atol=2e-3)
    air.set_wind(STILL_AIR)
    assert air.asleep_count == asleep
    air.set_wind(wb.Wind(velocity=(0.0, 0.0, 0.5), gust=0.0))
    assert air.asleep_count == 0


def test_bad_sleep_settings_and_handles_are_refused():
    with pytest.raises(ValueError, match="sleep_speed"):
        wb.SimConfig(sleep_speed=-1.0)
    with pytest.raises(ValueError, match="sleep_time"):
        wb.SimConfig(sleep_time=float("nan"))
    board, f = hanging_board()
    other, g = hanging_board()
    with pytest.raises(TypeError, match="flier"):
        board.wake("flier 0")
    with pytest.raises(ValueError, match="another board"):
        board.is_asleep(g)
