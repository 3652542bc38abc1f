"""What the longest cell (grid.MAX_CELL) costs a board of large posters.

    python benchmarks/poster_cost.py --device cpu --fliers 10,100 --frames 10
    python benchmarks/poster_cost.py --device cuda:0 --fliers 1000,10000 --frames 100 --json out.json

Each board is ``fliers`` A0 posters (84.1 cm x 118.9 cm, 512 px: 7 x 7 by the texture, 10 x 13
with cells of at most 10 cm) on two pins each, in rows, in a breeze (so that none sleeps), at the
default settings and ``kernel="auto"``. Timed with the rule off (``grid.MAX_CELL`` = inf), on, and
off again; the compile and warm-up frames are apart from the timed ones. Printed: each board's
grid, its substeps a frame, the design that ran, ms per frame and the ratio on / off.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np
import warp as wp

wp.config.quiet = True

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import warpboard as wb  # noqa: E402
from warpboard import grid  # noqa: E402
from warpboard._files import atomic_write_bytes  # noqa: E402

A0 = (0.841, 1.189)


def poster_board(count: int, device: str, max_cell: float) -> wb.Board:
    """``count`` A0 posters on two pins each, in rows, their grids under ``max_cell`` (m)."""
    cfg = wb.SimConfig(wind=wb.Wind(velocity=(1.5, 0.0, 0.3), gust=0.8, seed=1), sleep_speed=0.0)
    cols = int(np.ceil(np.sqrt(count)))
    w, h = A0
    board = wb.Board(size=(cols * (w + 0.05) + 0.1, cols * (h + 0.05) + 0.1), config=cfg, device=device)
    centers = [(0.05 + (k % cols + 0.5) * (w + 0.05), 0.05 + (k // cols + 0.5) * (h + 0.05)) for k in range(count)]
    saved = grid.MAX_CELL
    grid.MAX_CELL = max_cell
    try:
        board.add_fliers([A0] * count, (512, 512), centers, pins=[[(0, 1), (1, 1)]] * count)
    finally:
        grid.MAX_CELL = saved
    return board


def frame_ms(board: wb.Board, frames: int) -> tuple[float, float]:
    """(seconds to compile and warm up, ms per frame over ``frames`` frames) of ``board``."""
    t0 = time.perf_counter()
    board.step(4)
    wp.synchronize_device(board.device)
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    board.step(frames)
    wp.synchronize_device(board.device)
    return warm, 1e3 * (time.perf_counter() - t0) / frames


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--fliers", default="10,100", help="comma-separated board sizes")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--json", default=None, help="write the rows here (atomically)")
    args = ap.parse_args(argv)
    rows = []
    for count in (int(c) for c in args.fliers.split(",")):
        for label, max_cell in (("off", math.inf), ("on", grid.MAX_CELL), ("off again", math.inf)):
            board = poster_board(count, args.device, max_cell)
            group = next(iter(board._groups.values()))
            warm, ms = frame_ms(board, args.frames)
            design = "tiled" if group.tiled else "unrolled" if group.unrolled else "split" if group.split else "generic"
            rows.append({"fliers": count, "rule": label, "grid": f"{group.nx}x{group.ny}", "substeps": group.substeps,
                         "design": design, "warm_s": round(warm, 3), "ms_per_frame": ms})
            print(rows[-1], flush=True)
    if args.json:
        meta = {"device": str(wp.get_device(args.device)), "date": time.strftime("%Y-%m-%d"), "frames": args.frames}
        atomic_write_bytes(args.json, json.dumps({"meta": meta, "rows": rows}, indent=1).encode())
    print(f"\n{'fliers':>7s} {'rule':10s} {'grid':>6s} {'substeps':>8s} {'design':9s} {'ms/frame':>9s} {'on / off':>9s}")
    for k in range(0, len(rows), 3):
        off = 0.5 * (rows[k]["ms_per_frame"] + rows[k + 2]["ms_per_frame"])
        for r in rows[k:k + 3]:
            print(f"{r['fliers']:7d} {r['rule']:10s} {r['grid']:>6s} {r['substeps']:8d} {r['design']:9s} "
                  f"{r['ms_per_frame']:9.3f} {r['ms_per_frame'] / off:9.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
