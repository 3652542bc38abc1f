"""Scripted scenes of paper meeting paper, for the collision tests and benchmarks: each returns
``(board, script)``; play the script with :class:`warpboard.gestures.Player` (or
``board.play``). Without collisions, every one but ``fold_over`` makes paper pass through paper.
"""

from __future__ import annotations

import dataclasses

from . import gestures
from .config import SimConfig, Wind
from .scene import Board

A4 = (0.210, 0.297)
BREEZE = Wind(velocity=(1.5, 0.0, 0.3))  #: the demo's gusty breeze


def _drag(start, end, seconds, hold, steps=30):
    (x0, y0), (x1, y1) = start, end
    pts = [(x0 + (x1 - x0) * k / steps, y0 + (y1 - y0) * k / steps) for k in range(steps + 1)]
    return gestures.drag(pts, seconds=seconds, hold=hold)


def drag_across(config: SimConfig, device="cpu"):
    """An A4 flier dragged 0.8 m in 0.6 s across a pinned sheet below it (in the breeze, which
    lifts the sheet's edges into the dragged paper's way)."""
    board = Board(config=dataclasses.replace(config, wind=config.wind or BREEZE), device=device)
    board.add_flier((0.3, 0.2), (1024, 768), center=(1.0, 0.6), pins=[(0, 1), (1, 1)])
    board.add_flier(A4, (512, 512), center=(0.6, 0.6))
    return board, _drag((0.6, 0.7), (1.4, 0.7), 0.6, 0.3)


def stack_drag(config: SimConfig, device="cpu"):
    """The lower of two overlapping fliers dragged by its free part 0.4 m under the upper one,
    which is pinned at its four corners: the lifted paper must stay under it (at the defaults
    the upper sheet's edge holds it back, and the finger slides off: Grab.slipped)."""
    board = Board(config=config, device=device)
    board.add_flier(A4, (512, 512), center=(0.8, 0.6))
    board.add_flier((0.3, 0.2), (1024, 768), center=(1.0, 0.6), pins=[(0, 1), (1, 1), (0, 0), (1, 0)])
    return board, _drag((0.72, 0.6), (1.12, 0.6), 1.0, 0.5)


def crumple(config: SimConfig, device="cpu"):
    """A 0.6 m paper strip pulled down by its top onto the ledge in 0.3 s, wagging: it folds onto
    itself."""
    board = Board(config=config, device=device)
    board.add_flier((0.1, 0.6), (128, 1024), center=(1.0, 0.31))
    import math

    pts = [(1.0, 0.6)] + [(1.0 + 0.05 * math.sin(k / 3), 0.6 - 0.55 * k / 20) for k in range(1, 21)]
    return board, gestures.drag(pts, seconds=0.3, hold=0.8)


def fold_over(config: SimConfig, device="cpu"):
    """A pinned A4 flier's bottom corner dragged up over it, held, released (it bulges and
    flips back)."""
    board = Board(config=config, device=device)
    board.add_flier(A4, (512, 512), center=(1.0, 0.6), pins=[(0, 1), (1, 1)])
    return board, gestures.fold_corner((1.1, 0.6 - 0.145), (0.95, 0.7), fraction=1.0, seconds=0.8, hold=0.6)


def pull_out(config: SimConfig, device="cpu"):
    """A stack of three sheets: the bottom one, loose, dragged by its free part 0.4 m out from
    under a loose middle one and a top one pinned at its four corners."""
    board = Board(config=config, device=device)
    board.add_flier(A4, (512, 512), center=(0.8, 0.6))
    board.add_flier(A4, (512, 512), center=(0.92, 0.62))
    board.add_flier((0.3, 0.2), (1024, 768), center=(1.0, 0.6), pins=[(0, 1), (1, 1), (0, 0), (1, 0)])
    return board, _drag((0.72, 0.6), (0.32, 0.6), 1.0, 0.5)


def card_slide(config: SimConfig, device="cpu"):
    """A loose card let go over a poster pinned by its top corners: it slides down the poster's
    face, over its bottom edge and onto the ledge."""
    board = Board(config=config, device=device)
    board.add_flier(A4, (512, 512), center=(1.0, 0.5), pins=[(0, 1), (1, 1)])
    board.add_flier((0.09, 0.055), (512, 512), center=(0.97, 0.6), angle=0.3)
    return board, []


def gust_overlap(config: SimConfig, device="cpu"):
    """Four overlapping fliers, each pinned by one top corner, in a gust twice the demo's
    breeze."""
    wind = Wind(velocity=(3.0, 0.0, 0.6))
    board = Board(config=dataclasses.replace(config, wind=config.wind or wind), device=device)
    for k in range(4):
        board.add_flier(A4, (512, 512), center=(0.8 + 0.08 * k, 0.6 - 0.03 * k), pins=[(0, 1)])
    return board, []


SCENES = {"drag_across": drag_across, "stack_drag": stack_drag, "crumple": crumple, "fold_over": fold_over,
          "pull_out": pull_out, "card_slide": card_slide, "gust_overlap": gust_overlap}
