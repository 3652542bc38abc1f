"""The tiled kernel's register cap (``step_tiled.MAX_REGISTERS``, CUDA's ``__maxnreg__``) on the
paper model, against the seed's scheme, in one run:

    python benchmarks/tiled_registers.py --device cuda:0 --fliers 1000,100000 --caps none,64,80
    python benchmarks/tiled_registers.py --device cuda:0 --fliers 1000 --px 1024,2048 --caps none,64

For each texture size and flier count: benchmarks/accuracy.py's timing board (A4 fliers on two
top pins in a gusty breeze) for the tiled kernel in colour order (with the converging sweeps, and
at 512 px with them fixed at 2, ``tolerance=0``) and in grid order (the default's order), at
each cap, and the seed (``solver="seed"``: at 512 px its own pick, else the tiled kernel in
colour order); ms per frame, the median of 5 interleaved rounds of 10 frames, built and warmed
up first. ``--profile N`` builds one board of N fliers (colour order, fixed sweeps, the current
cap) and steps it 4 frames, for Nsight Compute:

    ncu -k regex:step_fliers_tiled --launch-skip 2 --launch-count 1 --section LaunchStats \\
        --section Occupancy --section WarpStateStats python benchmarks/tiled_registers.py --profile 10000
"""

import argparse
import os
import statistics
import sys
import time

import warp as wp

sys.path.insert(0, os.path.dirname(__file__))
from accuracy import timing_board  # noqa: E402
from default_cost import interleaved_times  # noqa: E402

import warpboard as wb  # noqa: E402
from warpboard.kernels import step_tiled  # noqa: E402

VARIANTS = {"colour order": dict(solver="colored", kernel="tiled"),
            "colour order, fixed sweeps": dict(solver="colored", kernel="tiled", tolerance=0.0),
            "grid order": dict(kernel="tiled")}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--fliers", default="1000")
    ap.add_argument("--caps", default="none,64", help="comma-separated register caps (none: the compiler's pick)")
    ap.add_argument("--px", default="512", help="comma-separated texture sizes: 512 (7x7), 1024 (11x11), 2048 (18x18)")
    ap.add_argument("--profile", type=int, default=0, help="build one board of this many fliers, step 4 frames, stop")
    args = ap.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    dev = wp.get_device(args.device)
    if args.profile:
        timing_board(args.profile, wb.SimConfig(**VARIANTS["colour order, fixed sweeps"]), dev).step(4)
        wp.synchronize_device(dev)
        return
    caps = [None if c == "none" else int(c) for c in args.caps.split(",")]
    print(f"device {dev} ({dev.name}), warp {wp.__version__}, {time.strftime('%Y-%m-%d')}")
    rows = []
    for px in (int(p) for p in args.px.split(",")):
        for n in (int(x) for x in args.fliers.split(",")):
            boards = {}
            for cap in caps:
                step_tiled.MAX_REGISTERS = cap  # each cap its own kernel
                step_tiled.tiled_step_kernel.cache_clear()
                for name, kw in VARIANTS.items():
                    if px != 512 and "fixed" in name:
                        continue
                    t0 = time.perf_counter()
                    boards[(name, cap)] = board = timing_board(n, wb.SimConfig(**kw), dev, px=px)
                    board.step(3)
                    wp.synchronize_device(dev)
                    print(f"  {px} px, {n} fliers, {name}, cap {cap}: built and warmed up in "
                          f"{time.perf_counter() - t0:.1f} s", flush=True)
            seed = dict(solver="seed") if px == 512 else dict(solver="seed", kernel="tiled")
            boards[("seed", None)] = board = timing_board(n, wb.SimConfig(**seed), dev, px=px)
            board.step(3)
            times = interleaved_times(boards, dev, 5, 10)
            base = statistics.median(times[("seed", None)])
            for (name, cap), t in times.items():
                ms = statistics.median(t)
                rows.append(f"{px:5d} px {n:8d}  {name:28s} cap {str(cap):5s} {ms:9.3f} ms  x seed {ms / base:6.2f}")
    print(f"\nms per frame on {dev.name} (median of 5 interleaved rounds of 10 frames)")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
