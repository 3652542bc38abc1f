"""Where a frame with paper-paper collisions spends its time: benchmarks/collisions.py's board of
1,000 separated fliers and the demo's windy board with ``SimConfig(collisions=True)``, each
warmed up, then 5 frames under cProfile (the host's side) and one frame's kernels with Warp's
CUDA timing (``wp.ScopedTimer(cuda_filter=wp.TIMING_KERNEL)``: launches and GPU ms by kernel).

    python benchmarks/collision_profile.py --device cuda:0
"""

import argparse
import cProfile
import os
import pstats
import sys
import time

import warp as wp

sys.path.insert(0, os.path.dirname(__file__))
import collisions  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--separated", type=int, default=1000)
    args = ap.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    dev = wp.get_device(args.device)
    print(f"device {dev} ({dev.name}), warp {wp.__version__}, {time.strftime('%Y-%m-%d')}")
    for name, make in ((f"{args.separated} separated", collisions._separated(args.separated)),
                       ("demo (breeze)", collisions._demo)):
        board, _ = make(True, dev)
        board.step(5)
        wp.synchronize_device(dev)
        t0 = time.perf_counter()
        board.step(5)
        wp.synchronize_device(dev)
        print(f"\n{name}: {(time.perf_counter() - t0) / 5 * 1e3:.2f} ms a frame, {board.collision_stats}")
        prof = cProfile.Profile()
        prof.enable()
        board.step(5)
        wp.synchronize_device(dev)
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)
        if dev.is_cuda:
            with wp.ScopedTimer(name, cuda_filter=wp.TIMING_KERNEL, synchronize=True, print=False) as timer:
                board.step(1)
            by = {}
            for r in timer.timing_results:
                entry = by.setdefault(r.name, [0, 0.0])
                entry[0] += 1
                entry[1] += r.elapsed
            print(f"{name}: {sum(v[0] for v in by.values())} launches in one frame, "
                  f"{sum(v[1] for v in by.values()):.2f} ms of kernels")
            for kname, (count, ms) in sorted(by.items(), key=lambda kv: -kv[1][1])[:25]:
                print(f"  {ms:9.3f} ms {count:5d}x {kname}")


if __name__ == "__main__":
    main()
