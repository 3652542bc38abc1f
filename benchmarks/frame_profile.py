"""Where a frame's GPU time goes: each kernel's time per frame, from Warp's CUDA activity timing.

    python benchmarks/frame_profile.py --device cuda:0 [--sizes 1000,10000] [--kernels unrolled,tiled]

The issue's scene (7x7 fliers in wind, four grabs, the seed's 1 x 15 unless ``--default``), built
as benchmarks/gpu_scale.py builds it, is warmed up and then stepped ``--frames`` frames without a
CUDA graph under ``wp.timing_begin`` (CUPTI kernel records). For each kernel the table gives the
launches and GPU milliseconds per frame, and the frame's total kernel time beside the wall time
of the same frames replayed as a graph: the difference is what launches, gaps and the host cost.
CUDA only (the timing records are CUDA activity).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import sys
import time

import warp as wp

sys.path.insert(0, os.path.dirname(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import gpu_scale  # noqa: E402

import warpboard as wb  # noqa: E402
from warpboard._files import atomic_write_bytes  # noqa: E402


def short(name: str) -> str:
    """A kernel's readable name: Warp's generated names end in a hash and carry the module path."""
    base = name.split("_cuda_kernel")[0]
    for key in ("step_fliers_tiled", "step_fliers_unrolled", "step_fliers", "wind_particles", "hold", "advance_clock",
                "check_shapes"):
        if key in base:
            return key
    return base[-40:]


def profile(n, kernel, quality, frames, device):
    solver = "colored" if kernel == "tiled" else "gauss-seidel"
    cfg = wb.SimConfig(kernel=kernel, solver=solver, wind=wb.Wind(velocity=(4.0, 0.0, 1.5), gust=0.5), **quality)
    board, grabs = gpu_scale.build(n, 512, cfg, device)
    board.use_graph = False
    board.step(5)
    wp.synchronize_device(device)
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
    board.step(frames)
    results = wp.timing_end()
    per = collections.defaultdict(lambda: [0, 0.0])
    for r in results:
        k = short(r.name)
        per[k][0] += 1
        per[k][1] += r.elapsed
    board.use_graph = True
    board.step(2)
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    board.step(frames)
    wp.synchronize_device(device)
    wall = 1e3 * (time.perf_counter() - t0) / frames
    rows = {k: {"launches_per_frame": c / frames, "ms_per_frame": ms / frames} for k, (c, ms) in per.items()}
    return {"fliers": n, "kernel": kernel, "grabs": grabs, "kernels": rows,
            "kernel_ms_per_frame": sum(v["ms_per_frame"] for v in rows.values()), "graph_wall_ms_per_frame": wall}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--sizes", default="1000,10000")
    ap.add_argument("--kernels", default="unrolled,tiled")
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--default", action="store_true", help="the defaults (the paper model, 7 x 2) instead of the seed's 1 x 15")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    if not wp.get_device(args.device).is_cuda:
        raise SystemExit(f"--device {args.device!r}: the timing records are CUDA activity; name a CUDA device")
    quality = {} if args.default else dict(gpu_scale.SEED)
    out = []
    for n in [int(s) for s in args.sizes.split(",")]:
        for kernel in args.kernels.split(","):
            out.append(profile(n, kernel, quality, args.frames, args.device))
            print(json.dumps(out[-1]), flush=True)
    if args.json:
        atomic_write_bytes(args.json, json.dumps({"device": wp.get_device(args.device).name,
                                                  "quality": quality or "default", "runs": out}, indent=1).encode())
    print(f"\n{'fliers':>8} {'design':<10} {'kernel':<22} {'launches':>8} {'ms/frame':>9}")
    for r in out:
        for k, v in sorted(r["kernels"].items(), key=lambda kv: -kv[1]["ms_per_frame"]):
            print(f"{r['fliers']:>8} {r['kernel']:<10} {k:<22} {v['launches_per_frame']:>8.1f} {v['ms_per_frame']:>9.4f}")
        print(f"{r['fliers']:>8} {r['kernel']:<10} {'sum of kernels':<22} {'':>8} {r['kernel_ms_per_frame']:>9.4f}"
              f"   graph replay wall {r['graph_wall_ms_per_frame']:.4f}")


if __name__ == "__main__":
    main()
