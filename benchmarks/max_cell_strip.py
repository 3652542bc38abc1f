"""What the longest cell (grid.MAX_CELL) costs a strip that needs none of it.

    python benchmarks/max_cell_strip.py        # about 10 s on a CPU

A 1.5 m x 10.8 cm strip (512 px) on a 2 m x 1.2 m board, pinned at the middle of one end and
let go at 42 degrees: it swings down onto the ledge and lies bent along it in the board's plane,
which its coarse texture's grid (2 x 7, 25 cm cells) follows as well as a fine one. Printed for
three solver settings, with grid.MAX_CELL off (the texture's grid) and on (4 x 16 of 10 cm
cells): its RMS and largest stretch (%) each second for 4 s, its height off the board and
whether it is asleep. The finer grid converges more slowly at the same sweeps.
"""

from __future__ import annotations

import math

import warp as wp

wp.config.quiet = True

import warpboard as wb  # noqa: E402
from warpboard import grid  # noqa: E402

SOLVERS = [dict(), dict(substeps=1, iterations=15), dict(substeps=3, iterations=10)]


def main() -> None:
    on = grid.MAX_CELL
    print(f"{'solver':28} {'grid':>8} {'RMS % each second':>32} {'max % at 4 s':>13} asleep")
    for solver in SOLVERS:
        for max_cell in (math.inf, on):
            grid.MAX_CELL = max_cell
            try:
                board = wb.Board(size=(2.0, 1.2), config=wb.SimConfig(**solver), device="cpu")
                f = board.add_flier((0.108, 1.5), (512, 512), center=(1.0, 0.6), angle=math.radians(-42),
                                    pins=[(0.5, 1.0)])
            finally:
                grid.MAX_CELL = on
            rms = []
            for _ in range(4):
                board.step(round(1.0 / board.config.dt))
                rms.append(wb.flier_stretch(board, f)["rms"] * 100)
            worst = wb.flier_stretch(board, f)["max"] * 100
            label = ", ".join(f"{k}={v}" for k, v in solver.items()) or "default"
            shape = f"{f.shape[1]}x{f.shape[0]}"
            print(f"{label:28} {shape:>8} {' '.join(f'{r:7.3f}' for r in rms):>32} {worst:13.2f} {board.is_asleep(f)}")


if __name__ == "__main__":
    main()
