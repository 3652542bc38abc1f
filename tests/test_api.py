"""Bad input: a clear error naming the bad value, and the board left exactly as it was."""

import math

import numpy as np
import pytest

import warpboard as wb
from conftest import A4, hanging_board


def snapshot(board):
    """Everything observable about a board's state."""
    return (
        board.time,
        board.frame,
        [f.id for f in board.fliers],
        [(p.flier.id, p.uv) for p in board.pins],
        [(g.flier.id, tuple(g.particles), g.point) for g in board.grabs],
        b"".join(board.positions(f).tobytes() for f in board.fliers),
        b"".join(board.model.groups[k].inv_mass.numpy().tobytes() + board.state.groups[k].prev.numpy().tobytes()
                 for k in board.model.groups),
    )


@pytest.fixture
def scene():
    board, f = hanging_board(model="chords")
    board.step(5)
    g = board.grab(tuple(board.positions(f)[0, 3, :2]))
    board.step(2)
    other = wb.Board(device="cpu")
    foreign = other.add_flier(A4, (512, 512), center=(0.5, 0.5))
    removed = board.add_flier(A4, (256, 256), center=(0.4, 0.4))
    board.remove_flier(removed)
    return board, f, g, foreign, removed


NAN = float("nan")
INF = float("inf")


def cases(board, f, g, foreign, removed):
    pin = board.pins[0]
    return [
        (lambda: board.add_flier((-0.1, 0.2), (512, 512), (0.5, 0.5)), ValueError, "size"),
        (lambda: board.add_flier((NAN, 0.2), (512, 512), (0.5, 0.5)), ValueError, "nan"),
        (lambda: board.add_flier((0.2, INF), (512, 512), (0.5, 0.5)), ValueError, "inf"),
        (lambda: board.add_flier((0.2, 0.2), (512, -3), (0.5, 0.5)), ValueError, "-3"),
        (lambda: board.add_flier((0.2, 0.2), (512.5, 512), (0.5, 0.5)), TypeError, "512.5"),
        (lambda: board.add_flier((0.2, 0.2), (512, 512), (NAN, 0.5)), ValueError, "center"),
        (lambda: board.add_flier((0.2, 0.2), (512, 512), (1.95, 0.5)), ValueError, "does not fit"),
        (lambda: board.add_flier((0.2, 0.2), (512, 512), (0.5, 0.5), angle=NAN), ValueError, "angle"),
        (lambda: board.add_flier((0.2, 0.2), (512, 512), (0.5, 0.5), pins=[(0.5, 1.5)]), ValueError, "1.5"),
        (lambda: board.add_flier((0.2, 0.2), (512, 512), (0.5, 0.5), image="/no/such.png"), ValueError, "such.png"),
        (lambda: board.add_flier("A4", (512, 512), (0.5, 0.5)), TypeError, "'A4'"),
        (lambda: board.add_flier((5e-123, 0.25), (0, 0), (0.5, 0.5)), ValueError, "5e-123"),
        (lambda: board.pin(f, (1.2, 0.5)), ValueError, "1.2"),
        (lambda: board.pin(f, (-0.1, 0.5)), ValueError, "-0.1"),
        (lambda: board.pin(f, (NAN, 0.5)), ValueError, "nan"),
        (lambda: board.pin(removed, (0.5, 0.5)), ValueError, "removed"),
        (lambda: board.pin(foreign, (0.5, 0.5)), ValueError, "another board"),
        (lambda: board.pin("flier", (0.5, 0.5)), TypeError, "str"),
        (lambda: board.remove_flier(removed), ValueError, "removed"),
        (lambda: board.positions(removed), ValueError, "removed"),
        (lambda: board.unpin(g), TypeError, "Grab"),
        (lambda: board.grab((NAN, 0.5)), ValueError, "point"),
        (lambda: board.grab((0.5,)), ValueError, "point"),
        (lambda: board.move_grab(g, (0.5, INF)), ValueError, "inf"),
        (lambda: board.move_grab(pin, (0.5, 0.5)), TypeError, "Pin"),
        (lambda: board.release(pin), TypeError, "Pin"),
        (lambda: board.step(-1), ValueError, "-1"),
        (lambda: board.step(1.5), ValueError, "1.5"),
        (lambda: board.step("1"), TypeError, "'1'"),
        (lambda: board.set_wind("strong"), TypeError, "str"),
    ]


def test_bad_input_raises_naming_the_value_and_changes_nothing(scene):
    board = scene[0]
    for call, exc, text in cases(*scene):
        before = snapshot(board)
        with pytest.raises(exc) as info:
            call()
        assert text.lower() in str(info.value).lower(), (str(info.value), text)
        assert snapshot(board) == before, f"{info.value} changed the board"


def test_released_grab_and_unpinned_pin_are_stale_handles(scene):
    board, f, g, _, _ = scene
    board.release(g)
    with pytest.raises(ValueError, match="no longer active"):
        board.release(g)
    pin = board.pins[0]
    board.unpin(pin)
    with pytest.raises(ValueError, match="no longer active"):
        board.unpin(pin)


@pytest.mark.parametrize(
    "kwargs, text",
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.01}, "-0.01"),
        ({"dt": NAN}, "nan"),
        ({"iterations": 0}, "iterations"),
        ({"iterations": 2.5}, "2.5"),
        ({"substeps": 0}, "substeps"),
        ({"sqrt": "fast"}, "fast"),
        ({"gravity": (0, -9.81)}, "gravity"),
        ({"damping": -1.0}, "damping"),
        ({"grammage": 0.0}, "grammage"),
        ({"grammage": 1e5}, "100000.0"),
        ({"lift": 1.0}, "lift"),
        ({"kernel": "split"}, "split"),
        ({"kernel": "tiled", "solver": "jacobi"}, "solver='jacobi'"),
        ({"kernel": "fastest"}, "fastest"),
        ({"compliance": -1e-3}, "compliance"),
        ({"bending_compliance": 1e36}, "1e+36"),
        ({"compliance": 1.0, "dt": 1e-20}, "overflows"),
        ({"slender_aspect": -1.0}, "slender_aspect"),
        ({"slender_aspect": 0.5}, "0.5"),
        ({"slender_aspect": NAN}, "nan"),
        ({"fine_cells": -1}, "fine_cells"),
        ({"fine_cells": 2.5}, "2.5"),
        ({"fall_share": -0.5}, "fall_share"),
        ({"fall_share": NAN}, "nan"),
        ({"bending_compliance": 1.0, "dt": 1e-14}, "48 substeps"),
        ({"tolerance": -0.1}, "tolerance"),
        ({"tolerance": NAN}, "nan"),
        ({"max_iterations": 2}, "max_iterations"),
        ({"crease_angle": 5.0}, "crease_angle"),
    ],
)
def test_bad_config_is_refused(kwargs, text):
    with pytest.raises((ValueError, TypeError)) as info:
        wb.SimConfig(model="chords", **kwargs)
    assert text.lower() in str(info.value).lower()


def test_slender_fliers_take_substeps_in_proportion_to_their_aspect():
    cfg = wb.SimConfig(model="chords")
    assert cfg.substeps_for(0.21, 0.297) == 3  # A4
    assert cfg.substeps_for(0.4, 0.1) == 3  # 4:1 is not slender
    assert cfg.substeps_for(0.1, 0.41) == 6
    assert cfg.substeps_for(0.40, 0.0123) == 27  # aspect 32.5: 9 x
    assert cfg.substeps_for(3.0, 0.01) == 3 * wb.config.MAX_SUBSTEP_FACTOR
    assert wb.SimConfig(model="chords", slender_aspect=0.0).substeps_for(3.0, 0.01) == 3
    assert wb.SimConfig(model="chords", slender_aspect=10.0).substeps_for(0.40, 0.0123) == 12
    assert wb.SimConfig(model="chords", substeps=100).substeps_for(3.0, 0.01) == 1000
    assert cfg.substeps_for(0.2, 0.2, 6) == 3  # 512 px: 7 x 7 particles, 6 cells a side
    assert cfg.substeps_for(0.2, 0.2, 10) == 6  # 1024 px
    assert cfg.substeps_for(0.2, 0.2, 17) == 9  # 2048 px
    assert cfg.substeps_for(0.40, 0.0123, 11) == 27  # slender asks more than fine
    # gravity moves paper 0.30 mm a substep, so a sweep has 0.076 mm of it to take back
    assert cfg.substeps_for(0.21, 0.297, 6, 0.035) == 3  # A4: 0.22 % of its 35 mm cells a sweep
    assert wb.SimConfig(model="chords", substeps=1, iterations=15).substeps_for(0.21, 0.297, 6, 0.035) == 1  # the seed's: 0.52 %
    assert cfg.substeps_for(0.01, 0.01, 3, 0.01 / 3) == 6  # 1 cm: 2.3 % of 3.3 mm, sqrt(3.8) -> 2 x
    assert cfg.substeps_for(0.01, 0.01, 3, 0.0003) == 21  # cells of 0.3 mm: sqrt(42) -> 7 x
    coarse = wb.SimConfig(model="chords", dt=1 / 24, substeps=1)
    assert coarse.substeps_for(0.01, 0.01, 3, 0.01 / 3) == 15  # 17 mm a substep against 3.3 mm, 4 sweeps
    assert wb.SimConfig(model="chords", dt=1 / 24, substeps=1, fall_share=0.0).substeps_for(0.01, 0.01, 3, 0.01 / 3) == 1
    assert wb.SimConfig(model="chords", dt=1 / 24, substeps=1, gravity=(0.0, 0.0, 0.0)).substeps_for(0.01, 0.01, 3, 0.01 / 3) == 1
    assert cfg.substeps_for(0.2, 0.2, 1000) == 3 * wb.config.MAX_SUBSTEP_FACTOR
    assert wb.SimConfig(model="chords", fine_cells=0).substeps_for(0.2, 0.2, 17) == 3


@pytest.mark.parametrize(
    "kwargs, text",
    [({"velocity": (1.0, NAN, 0.0)}, "velocity"), ({"gust": -1.0}, "gust"), ({"gust_length": 0.0}, "gust_length")],
)
def test_bad_wind_is_refused(kwargs, text):
    with pytest.raises(ValueError, match=text):
        wb.Wind(**kwargs)


def test_still_air_is_a_wind_of_zero_velocity():
    """``Wind.still``: zero velocity (its gusts scale with it, so any gust setting is still air);
    ``SimConfig.moving_air`` is what stops sleeping and the restore: None and still air do not."""
    assert wb.Wind(velocity=(0, 0, 0)).still and wb.Wind(velocity=(-0.0, 0.0, 0.0), gust=3.0).still
    assert not wb.Wind().still and not wb.Wind(velocity=(0.0, 0.0, 1e-9)).still
    assert not wb.SimConfig(model="chords").moving_air and not wb.SimConfig(model="chords", wind=wb.Wind(velocity=(0, 0, 0))).moving_air
    assert wb.SimConfig(model="chords", wind=wb.Wind()).moving_air


def test_a_flier_too_thin_or_too_many_particles_is_refused_and_changes_no_layer():
    """A side under MIN_FLIER_SIZE, or a grid over MAX_FLIER_PARTICLES (a 0.1 mm x 30 m strip:
    its cells at most 3 times longer than wide make it 100,001 x 2), is refused before anything
    is placed: the next flier at that spot still lies on the first one's layer plus one."""
    board = wb.Board(size=(40.0, 40.0), device="cpu")
    first = board.add_flier((0.2, 0.2), (0, 0), center=(20.0, 20.0))
    with pytest.raises(ValueError, match="MIN_FLIER_SIZE"):
        board.add_flier((5e-123, 0.25), (0, 0), center=(20.0, 20.0))
    with pytest.raises(ValueError, match="100001 x 2 particles"):
        board.add_flier((30.0, 1e-4), (0, 0), center=(20.0, 20.0))
    assert board.flier_count == 1
    assert board.add_flier((0.2, 0.2), (0, 0), center=(20.0, 20.0)).layer == first.layer + 1
    # the smallest is fine: one cell (under grid.MIN_CELL a side, where the texture gives 4 x 4)
    assert board.add_flier((1e-4, 1e-4), (0, 0), center=(1.0, 1.0)).shape == (2, 2)


def test_bad_board_arguments():
    with pytest.raises(ValueError, match="size"):
        wb.Board(size=(0.0, 1.0), device="cpu")
    with pytest.raises(TypeError, match="SimConfig"):
        wb.Board(config={"dt": 0.01}, device="cpu")


def test_grab_on_empty_board_space_returns_none():
    board, f = hanging_board(model="chords")
    assert board.grab((0.05, 0.05)) is None
    assert board.pick((0.05, 0.05)) is None


def test_pick_returns_uv_of_a_flat_flier():
    board = wb.Board(device="cpu")
    f = board.add_flier((0.4, 0.2), (512, 512), center=(1.0, 0.5))
    hit = board.pick((1.0 + 0.1, 0.5 - 0.05))
    assert hit.flier is f and hit.side == "front"
    np.testing.assert_allclose(hit.uv, (0.75, 0.25), atol=1e-5)


def test_topmost_flier_is_picked_and_grabbed():
    board = wb.Board(device="cpu")
    below = board.add_flier((0.4, 0.4), (512, 512), center=(1.0, 0.5))
    above = board.add_flier((0.4, 0.4), (512, 512), center=(1.1, 0.5), angle=math.radians(20))
    assert above.layer > below.layer
    assert board.pick((1.05, 0.5)).flier is above
    assert board.pick((0.85, 0.5)).flier is below
    g = board.grab((1.05, 0.5))
    assert g.flier is above


def test_grabbing_only_pinned_particles_returns_none():
    board = wb.Board(config=wb.SimConfig(model="chords", grab_radius=0.0), device="cpu")
    board.add_flier((0.2, 0.2), (0, 0), center=(1.0, 0.5), pins=[(u / 3, v / 3) for u in range(4) for v in range(4)])
    assert board.grab((1.0, 0.5)) is None


def test_remove_flier_drops_its_pins_and_grabs():
    board, f = hanging_board(model="chords")
    g = board.grab(tuple(board.positions(f)[0, 3, :2]))
    board.remove_flier(f)
    assert board.flier_count == 0 and board.pins == [] and board.grabs == []
    assert not f.alive and not g.alive
    board.step(3)  # an empty board steps
    # its slot is reused by the next flier of that shape
    f2 = board.add_flier(A4, (512, 512), center=(0.5, 0.5))
    assert f2.slot == f.slot
    board.step(3)
    assert np.isfinite(board.positions(f2)).all()


def test_groups_grow_past_their_capacity():
    board = wb.Board(size=(4.0, 4.0), device="cpu")
    fs = board.add_fliers([(0.1, 0.1)] * 20, (0, 0), [(0.2 + 0.15 * (k % 20), 2.0 + 0.0 * k) for k in range(20)],
                          pins=[[(0.0, 1.0)]] * 20)
    more = [board.add_flier((0.1, 0.1), (0, 0), center=(0.3 + 0.15 * k, 1.0), pins=[(0, 1)]) for k in range(5)]
    board.step(10)
    assert board.model.groups[(4, 4, board.config.substeps)].capacity >= 25  # (ny, nx, substeps)
    # pinned corners have not moved through the reallocation
    for f in fs + more:
        p = board.positions(f)
        assert p[-1, 0, 2] == pytest.approx(f.layer * board.config.thickness, abs=1e-9)
        assert np.isfinite(p).all()


def test_progress_bar_shows_and_changes_nothing(capsys):
    def run(progress):
        board = wb.Board(device="cpu")
        f = board.add_flier((0.21, 0.297), (512, 512), center=(1.0, 0.7), angle=0.3, pins=[(0, 1)])
        board.step(40, progress=progress)
        return board.positions(f)

    quiet = run(False)
    assert capsys.readouterr().err == ""
    loud = run(True)
    err = capsys.readouterr().err
    assert "40/40" in err and "frame" in err
    assert quiet.tobytes() == loud.tobytes()
    with pytest.raises(TypeError, match="progress"):
        wb.Board(device="cpu").step(2, progress="yes")
