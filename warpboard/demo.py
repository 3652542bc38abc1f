"""The demo: about 20 fliers of different texture sizes, pinned in different ways, in a gusty
wind, and a gesture script: a corner folded over and let go, a pin-tool tap that pins the loose
flier on the ledge. Prints frames/s and the fliers' stretch.

    python -m warpboard [--device cpu] [--seconds 6] [--usd board.usda] [--picture board.png] [--gif board.gif]
    python -m warpboard serve [...]     the board in a browser (warpboard/serve/cli.py)
"""

from __future__ import annotations

import argparse
import sys
import time

import warp as wp

from . import gestures, posters
from .config import SimConfig, Wind
from .metrics import flier_stretch, stretch
from .scene import Board

GIF_FPS, GIF_WIDTH = 15.0, 480  # --gif: frames per second and width in pixels

# (size m, texture px, pins as uv)
_PAPERS = [
    ((0.210, 0.297), (512, 512), [(0.0, 1.0), (1.0, 1.0)]),  # A4, two top corners
    ((0.148, 0.210), (1024, 1024), [(0.5, 1.0)]),  # A5, one pin at the top centre
    ((0.105, 0.148), (256, 256), [(0.0, 1.0)]),  # A6, one corner: hangs diagonally
    ((0.200, 0.200), (2048, 2048), [(0, 0), (0, 1), (1, 0), (1, 1)]),  # square, four corners
    ((0.300, 0.150), (1024, 512), [(0.2, 1.0), (0.8, 1.0)]),  # wide banner
]


def build_board(device=None, wind: bool = True, collisions: bool = False, pictures: bool = True,
                wind_seed: int = 1) -> Board:
    """The demo board: 4 rows of 5 fliers, each a poster (warpboard.posters, unless ``pictures`` is
    False); the last flier of every other row has no pin and falls. ``wind_seed``: the gusts'
    seed (Wind.seed)."""
    cfg = SimConfig(wind=Wind(velocity=(1.5, 0.0, 0.3), gust=0.8, seed=wind_seed) if wind else None,
                    collisions=collisions)
    return place_fliers(Board(size=(2.0, 1.2), config=cfg, device=device), pictures=pictures)


def place_fliers(board: Board, *, pictures: bool = True) -> Board:
    """The demo's 20 fliers on ``board``, laid out as on its 2 m x 1.2 m board and scaled down (never
    up) to fit a smaller one; returns ``board``."""
    w, h = board.size
    sx, sy = w / 2.0, h / 1.2
    s = min(1.0, sx, sy)
    rows = [1.0, 0.72, 0.46, 0.2]
    for r, y in enumerate(rows):
        for c in range(5):
            size, tex, pins = _PAPERS[(r + c) % len(_PAPERS)]
            if c == 4 and r % 2 == 1:
                pins = []  # nothing holds it: it falls onto the ledge
            angle = 0.08 * ((r * 5 + c) % 3 - 1)
            image = posters.notice(r * 5 + c, size=(256, round(256 * size[1] / size[0]))) if pictures else None
            board.add_flier((size[0] * s, size[1] * s), tex, center=((0.2 + 0.4 * c) * sx, y * sy), angle=angle,
                            pins=pins, image=image)
    return board


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["serve"]:  # python3 -m warpboard serve: the board in a browser (warpboard/serve)
        from .serve.cli import main as serve

        return serve(argv[1:])
    ap = argparse.ArgumentParser(prog="warpboard", description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default=None, help="Warp device, e.g. cpu or cuda:0 (default: Warp's)")
    ap.add_argument("--seconds", type=float, default=6.0, help="simulated time, s")
    ap.add_argument("--usd", default=None, help="also record the run to this USD file (.usd, .usda, .usdc)")
    ap.add_argument("--picture", default=None, help="render the last frame to this PNG file")
    ap.add_argument("--gif", default=None, help="also record the run to this animated GIF (15 frames/s, 480 px wide)")
    ap.add_argument("--collisions", action="store_true", help="paper never passes through paper (SimConfig.collisions)")
    ap.add_argument("--verbose", action="store_true", help="Warp's own lines too (its start and each module it loads)")
    args = ap.parse_args(argv)
    wp.config.log_level = wp.LOG_INFO if args.verbose else wp.LOG_WARNING
    board = build_board(args.device, collisions=args.collisions)
    cfg = board.config
    recorder = None
    if args.usd:
        from .export_usd import UsdRecorder

        recorder = UsdRecorder(board, args.usd, fps=round(1.0 / cfg.dt))
    print(f"warpboard demo: {board.flier_count} fliers, {board.particle_count} particles, "
          f"{len(board.pins)} pins on {board.device}; {cfg.substeps} x {cfg.iterations} iterations, sqrt={cfg.sqrt}, "
          f"collisions {'on' if cfg.collisions else 'off'}")
    t0 = time.perf_counter()
    board.step(1)  # compiles (or loads) the kernels
    wp.synchronize_device(board.device)
    compile_s = time.perf_counter() - t0

    target, loose = board.fliers[0], board.fliers[9]
    p = board.positions(target)
    script = gestures.fold_corner(p[0, -1, :2], p[3, 3, :2], seconds=1.0, hold=0.5, t0=1.0)
    if args.seconds > 3.0:  # pin the fallen flier where it lies on the ledge
        q = board.positions(loose)
        script += gestures.tap(q[1, 3, :2], t0=3.0)
    player = gestures.Player(board, script)
    frames = int(round(args.seconds / cfg.dt))
    gif_frames, gif_every = [], max(1, int(round(1.0 / (GIF_FPS * cfg.dt))))
    t0 = time.perf_counter()
    for k in range(1, frames):
        player.apply_due()
        board.step(1)
        if recorder is not None:
            recorder.record()
        if args.gif and k % gif_every == 0:
            gif_frames.append(board.render(GIF_WIDTH))
        if k % int(round(1.0 / cfg.dt)) == 0:
            s = stretch(board)
            print(f"  t={board.time:4.1f} s  stretch max {100 * s['max']:.2f} %  rms {100 * s['rms']:.3f} %")
    wp.synchronize_device(board.device)
    run_s = time.perf_counter() - t0
    s = stretch(board)
    fps = (frames - 1) / run_s
    print(f"first frame (kernel compile/load) {compile_s:.2f} s")
    print(f"{frames - 1} frames in {run_s:.2f} s: {fps:.0f} frames/s, "
          f"{fps * board.flier_count / 1e3:.1f} k flier-steps/s (including Python and read-backs)")
    print(f"stretch at the end: max {100 * s['max']:.2f} %, rms {100 * s['rms']:.3f} %; by grid shape:")
    shapes = {}
    for f in board.fliers:
        shapes.setdefault(f.shape, []).append(flier_stretch(board, f))
    for (ny, nx), ss in sorted(shapes.items()):
        print(f"  {nx:2d}x{ny:<2d} particles ({len(ss):2d} fliers): max {100 * max(x['max'] for x in ss):6.2f} %, "
              f"rms {100 * max(x['rms'] for x in ss):6.3f} %")
    if s["max"] > 0.05:
        print("  (fine grids take more substeps to stay stiff, SimConfig.fine_cells; more still: SimConfig.substeps;"
              " benchmarks/RESULTS.md)")
    if recorder is not None:
        recorder.save()
        print(f"wrote {args.usd}")
    if args.picture:
        from .render import save_png

        save_png(board.render(1000), args.picture)
        print(f"wrote {args.picture}")
    if args.gif:
        from .render import save_gif

        save_gif(gif_frames or [board.render(GIF_WIDTH)], args.gif, fps=GIF_FPS)
        print(f"wrote {args.gif} ({max(1, len(gif_frames))} frames)")


if __name__ == "__main__":
    main()
