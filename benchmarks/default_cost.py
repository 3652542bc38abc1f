"""The default's time per frame against the seed's scheme, on one device, in one run.

    python benchmarks/default_cost.py --device cpu --fliers 200            # about a minute
    python benchmarks/default_cost.py --device cuda:0 --fliers 1000,100000

For each flier count: boards of A4 fliers (7x7) on two top pins in a gusty breeze (the board of
benchmarks/accuracy.py's timing), one a variant: the paper model (the default), its sweeps
fixed at 2 a substep (``tolerance=0``), without its long-range attachments, in colour order
(``solver="colored"``), the tiled kernel in grid and colour order (``kernel="tiled"``), the seed
(``solver="seed"``) and the chords at 3 x 4. The boards are built and warmed up first, then timed in ``--rounds`` interleaved rounds of ``--frames`` frames
each (synchronised), so that a shared machine's load falls on every variant alike; the median
round is reported, with the ratio to the seed.
"""

import argparse
import os
import statistics
import sys
import time

import warp as wp

sys.path.insert(0, os.path.dirname(__file__))
from accuracy import timing_board  # noqa: E402

import warpboard as wb  # noqa: E402

VARIANTS = {
    "paper 7 x 2 (default)": {},
    "paper 7 x 2, fixed sweeps": dict(tolerance=0.0),
    "paper 7 x 2, no long-range": dict(long_range=False),
    "paper 7 x 2, colour order": dict(solver="colored"),
    "paper 7 x 2, tiled": dict(kernel="tiled"),
    "paper 7 x 2, colour order, tiled": dict(solver="colored", kernel="tiled"),
    "paper 7 x 2, tiled, fixed sweeps": dict(kernel="tiled", tolerance=0.0),
    "seed (1 x 15)": dict(solver="seed"),
    "chords 3 x 4": dict(model="chords"),
}
SEED = "seed (1 x 15)"


def interleaved_times(boards: dict, dev, rounds: int, frames: int) -> dict:
    """ms per frame of each board (a dict of boards, built and warmed up) in ``rounds``
    interleaved rounds of ``frames`` frames each, synchronised: ``{name: [ms, ...]}``, so that a
    shared machine's load falls on every board alike."""
    times = {name: [] for name in boards}
    for _ in range(rounds):
        for name, board in boards.items():
            wp.synchronize_device(dev)
            t0 = time.perf_counter()
            board.step(frames)
            wp.synchronize_device(dev)
            times[name].append(1e3 * (time.perf_counter() - t0) / frames)
    return times


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--fliers", default="200", help="comma-separated flier counts")
    ap.add_argument("--frames", type=int, default=10, help="frames a round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--variants", default=";".join(VARIANTS),
                    help="semicolon-separated variant names (the seed's is always run)")
    args = ap.parse_args(argv)
    names = [v.strip() for v in args.variants.split(";") if v.strip()]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variants {unknown}; known: {list(VARIANTS)}")
    names = [v for v in VARIANTS if v in names or v == SEED]
    wp.config.log_level = wp.LOG_WARNING
    dev = wp.get_device(args.device)
    print(f"device {dev} ({dev.name}), warp {wp.__version__}, {time.strftime('%Y-%m-%d')}")
    for n in (int(x) for x in args.fliers.split(",")):
        boards = {}
        for name in names:
            kw = VARIANTS[name]
            t0 = time.perf_counter()
            boards[name] = timing_board(n, wb.SimConfig(**kw), dev)
            boards[name].step(3)
            wp.synchronize_device(dev)
            print(f"  {n} fliers, {name}: built and warmed up in {time.perf_counter() - t0:.1f} s", flush=True)
        times = interleaved_times(boards, dev, args.rounds, args.frames)
        seed = statistics.median(times[SEED])
        print(f"\n{n} fliers on {dev.name}: ms per frame (median of {args.rounds} interleaved rounds)")
        for name, t in times.items():
            ms = statistics.median(t)
            print(f"  {name:28s} {ms:9.3f}  x seed {ms / seed:5.2f}")


if __name__ == "__main__":
    main()
