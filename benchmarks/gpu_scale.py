"""GPU speed and scale: flier-steps per second from 100 to 1,000,000 fliers, against the card's floor.

    python benchmarks/gpu_scale.py --device cuda:0 [--quick] [--out DIR]

Measures the device's copy bandwidth and FP32 rate first, then boards of 7x7 (512 px) fliers
with wind and four grabs at the default quality, timed after warm-up with synchronisation
(median of >= 100 frames), with and without the frame captured as a CUDA graph; 11x11 and
18x18 fliers; a board without wind, awake, and the same board once every flier has come to rest
and fallen asleep (issue 5: a resting board costs at most 5% of the board in motion). Compile/load
time is reported apart. Prints a table last and writes JSON. ``--sections`` picks parts
(scale, textures, calm, designs, agree, variants; default all but variants).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import warpboard as wb  # noqa: E402
from warpboard import grid  # noqa: E402
from warpboard._files import atomic_write_bytes  # noqa: E402

SEED = dict(solver="seed")  # the seed's scheme: the chords at 1 x 15, approximate square root


@wp.kernel
def fma_loop(out: wp.array(dtype=float), n: int):
    i = wp.tid()
    a = float(i) * 1.0e-9
    b = a + 0.5
    c = a + 0.25
    d = a + 0.125
    for _ in range(n):  # 4 independent chains of fused multiply-adds: 8 FLOP per iteration
        a = a * 0.9999 + 0.0001
        b = b * 0.9999 + 0.0001
        c = c * 0.9999 + 0.0001
        d = d * 0.9999 + 0.0001
    out[i] = a + b + c + d


def measure_floor(device):
    n = 256 * 1024 * 1024  # 1 GiB of float32
    src = wp.zeros(n, dtype=float, device=device)
    dst = wp.empty(n, dtype=float, device=device)
    wp.copy(dst, src)
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    reps = 20
    for _ in range(reps):
        wp.copy(dst, src)
    wp.synchronize_device(device)
    bw = 2 * 4 * n * reps / (time.perf_counter() - t0)
    del src, dst
    threads, iters = 132 * 2048 * 8, 4096
    out = wp.empty(threads, dtype=float, device=device)
    wp.launch(fma_loop, dim=threads, inputs=[out, 16], device=device)
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    wp.launch(fma_loop, dim=threads, inputs=[out, iters], device=device)
    wp.synchronize_device(device)
    flops = threads * iters * 8 / (time.perf_counter() - t0)
    return {"copy_bandwidth_GBps": bw / 1e9, "fp32_TFLOPs": flops / 1e12}


def flier_step_cost(nx, ny, iterations, substeps, wind=True):
    """Operation and byte counts of one flier-step of the fused kernel (see RESULTS.md)."""
    n = nx * ny
    c = sum(grid.constraint_counts(nx, ny).values())
    tris = 2 * (nx - 1) * (ny - 1)
    flop = substeps * (n * 12 + iterations * (c * 24 + n * 6)) + (tris * 45 if wind else 0)  # wind: once per frame
    # the floor keeps a flier on chip for the whole step: read pos, prev, inv_mass once, write pos, prev
    bytes_min = n * (12 + 12 + 4) + n * (12 + 12)
    return {"flop": flop, "bytes_min": bytes_min, "constraints": c}


def build(n, tex, config, device, grabs=4):
    nx = grid.particles_per_edge(tex)  # A4 fliers: near-square cells, so the texture alone sets the grid
    cols = max(1, int(math.ceil(math.sqrt(n))))
    rows = int(math.ceil(n / cols))
    w, h = 0.21, 0.297
    board = wb.Board(size=(0.25 * cols + 0.1, 0.35 * rows + 0.1), config=config, device=device)
    centers = np.stack([0.175 + 0.25 * (np.arange(n) % cols), 0.25 + 0.35 * (np.arange(n) // cols)], axis=1)
    fs = board.add_fliers(np.tile([w, h], (n, 1)), (tex, tex), centers, pins=np.tile([[0.0, 1.0], [1.0, 1.0]], (n, 1, 1)))
    held = []
    for k in range(min(grabs, n)):
        f = fs[(k * 7919) % n]
        p = board.positions(f)[0, nx // 2, :2]
        g = board.grab((float(p[0]), float(p[1]) + 0.002))
        if g is not None:
            board.move_grab(g, (float(p[0]) + 0.03, float(p[1]) + 0.03))
            held.append(g)
    return board, len(held)


def time_board(board, frames, use_graph):
    board.use_graph = use_graph
    dev = board.device
    t0 = time.perf_counter()
    board.step(1)
    wp.synchronize_device(dev)
    first = time.perf_counter() - t0
    board.step(10)
    wp.synchronize_device(dev)
    samples = []
    for _ in range(frames):
        t0 = time.perf_counter()
        board.step(1)
        wp.synchronize_device(dev)
        samples.append(time.perf_counter() - t0)
    # a long batch too: back-to-back frames, one synchronisation
    t0 = time.perf_counter()
    board.step(frames)
    wp.synchronize_device(dev)
    batch = (time.perf_counter() - t0) / frames
    return {"first_frame_s": first, "ms_per_frame": 1e3 * statistics.median(samples), "ms_per_frame_batch": 1e3 * batch}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--seed-settings", action="store_true", help="time the seed's 15 iterations instead of the defaults")
    ap.add_argument("--variants", action="store_true", help="also time every solver variant of benchmarks/accuracy.py")
    ap.add_argument("--sections", default="scale,textures,calm,designs", help="comma-separated parts to run")
    ap.add_argument("--sizes", default=None, help="comma-separated flier counts of the scale and calm parts")
    ap.add_argument("--design-sizes", default="1000,10000,100000,1000000", help="flier counts of the designs part")
    ap.add_argument("--design-quality", default="seed,default", help="seed (the chords at 1 x 15), default (the paper model, 7 x 2) and/or chords (3 x 4) in the designs part")
    ap.add_argument("--default-sizes", default=None, help="flier counts of the designs part at the default quality")
    ap.add_argument("--design-kernels", default="generic,unrolled,unrolled-colored,tiled,tiled-grid",
                    help="designs to time (tiled-grid: the tiled kernel in grid order; auto: the default's pick)")
    ap.add_argument("--design-textures", default="512", help="texture sizes (px) of the designs part: 512 (7x7), 1024 (11x11), 2048 (18x18)")
    ap.add_argument("--restore-strain", type=float, default=None,
                    help="SimConfig.restore_strain of the designs and calm parts (0: the shape restore left "
                         "out; it is out under wind anyway)")
    ap.add_argument("--bending-compliance", type=float, default=None,
                    help="SimConfig.bending_compliance of the designs part (XPBD, which every design runs; "
                         "the tiled one for grids of up to 22x22)")
    ap.add_argument("--out", default=os.environ.get("OUT", os.path.join(os.path.dirname(__file__), "results")))
    args = ap.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    device = wp.get_device(args.device)
    res = {"date": time.strftime("%Y-%m-%d"), "device": str(device), "device_name": device.name,
           "warp": wp.__version__, "command": "python benchmarks/gpu_scale.py " + " ".join(sys.argv[1:])}
    if device.is_cuda:
        res["floor"] = measure_floor(device)
        print("floor:", res["floor"], flush=True)
    wind = wb.Wind(velocity=(1.5, 0.0, 0.3), gust=0.8, seed=1)
    base = dict(SEED) if args.seed_settings else {}
    cfg = wb.SimConfig(wind=wind, **base)
    sizes = [100, 1000, 10000] if args.quick else [100, 1000, 10000, 100000, 1000000]
    rows = []

    if args.sizes:
        sizes = [int(x) for x in args.sizes.split(",")]
    sections = set(args.sections.split(",")) | ({"variants"} if args.variants else set())

    def record(tex, n, config, label, graphs=(True, False), grabs=4, settle=False):
        t0 = time.perf_counter()
        board, grabs = build(n, tex, config, device, grabs=grabs)
        build_s = time.perf_counter() - t0
        if settle:  # run until every flier has come to rest and fallen asleep
            for _ in range(20):
                board.step(30)
                if board.asleep_count == n:
                    break
        key = next(iter(board.model.groups))
        gm, gs, gc = board.model.groups[key], board.state.groups[key], board.control.groups[key]
        board.step(1)
        plan = board.solver.plan(board.model, board.state, board.control)[key]
        mem = sum(a.capacity for a in (gs.pos, gs.prev, gs.carry, gm.inv_mass, gm.rest, gm.cell, gm.z_floor, gs.active,
                                          plan.params.delta, plan.params.lam, gc.attach))
        for use_graph in graphs:
            r = time_board(board, args.frames, use_graph)
            nx = grid.particles_per_edge(tex)
            cost = flier_step_cost(nx, nx, config.iterations, config.substeps, wind=config.wind is not None)
            r.update(label=label, kernel=plan.design, texture_px=tex, grid=f"{nx}x{nx}", fliers=n, grabs=grabs, graph=use_graph,
                     asleep=board.asleep_count,
                     build_s=build_s, bytes_per_flier=mem / gm.capacity,
                     flier_steps_per_s=n / (r["ms_per_frame_batch"] * 1e-3),
                     iterations=config.iterations, substeps=config.substeps, **cost)
            if "floor" in res:
                t_floor = max(n * cost["flop"] / (res["floor"]["fp32_TFLOPs"] * 1e12),
                              n * cost["bytes_min"] / (res["floor"]["copy_bandwidth_GBps"] * 1e9))
                r["floor_ms"] = 1e3 * t_floor
                r["achieved_over_floor"] = r["floor_ms"] / r["ms_per_frame_batch"]
            rows.append(r)
            print(f"  {label[:30]:30s} {tex:5d}px n={n:8d} graph={use_graph!s:5s} {r['ms_per_frame']:9.3f} ms "
                  f"(batch {r['ms_per_frame_batch']:9.3f}) {r['flier_steps_per_s'] / 1e6:8.2f} M flier-steps/s "
                  f"first {r['first_frame_s']:.2f} s build {build_s:.1f} s", flush=True)
        del board

    if "scale" in sections:
        for n in sizes:
            record(512, n, cfg, "wind")
    if "textures" in sections:
        for tex in (1024, 2048):
            for n in ([1000] if args.quick else [1000, 100000]):
                record(tex, n, cfg, "wind")
    if "calm" in sections:  # pays only for what it uses: no wind, then resting and asleep
        calm = dict(base) if args.restore_strain is None else dict(base, restore_strain=args.restore_strain)
        tag = "" if args.restore_strain is None else f" (restore {args.restore_strain:g})"
        awake = wb.SimConfig(sleep_speed=0.0, **calm)
        for n in (sizes if args.sizes else [10000] if args.quick else [1000, 100000, 1000000]):
            record(512, n, awake, "no wind, awake" + tag, graphs=(True,), grabs=0)
            record(512, n, wb.SimConfig(**calm), "no wind, resting (asleep)" + tag, graphs=(True,), grabs=0, settle=True)
    # designs, on the scene (wind, four grabs): the generic fused kernel (one thread per
    # flier, flier in memory), the generated one (one thread per flier, flier in registers) and the
    # tiled one (one block per flier, flier in shared memory, one thread per constraint of a row)
    if "designs" in sections:
        qualities = {"seed": dict(SEED), "default": {}, "chords": dict(model="chords")}
        for qname in args.design_quality.split(","):
            q = qualities[qname]
            sizes_q = [1000] if args.quick else [int(x) for x in args.design_sizes.split(",")]
            if qname == "default" and args.default_sizes:
                sizes_q = [int(x) for x in args.default_sizes.split(",")]
            for tex in (int(x) for x in args.design_textures.split(",")):
                for n in sizes_q:
                    kw = dict(wind=wind, **q)
                    if args.restore_strain is not None:
                        kw["restore_strain"] = args.restore_strain
                        qname = f"{qname.split(' ')[0]} (restore {args.restore_strain:g})"
                    if args.bending_compliance is not None:
                        kw["bending_compliance"] = args.bending_compliance
                        qname = f"{qname.split(' ')[0]} (bend {args.bending_compliance:g})"
                    which = args.design_kernels.split(",")
                    # colour order: the seed's scheme spelled out (solver="seed" is its own grid order)
                    ckw = dict(kw, solver="colored")
                    if kw.get("solver") == "seed":
                        ckw.update(model="chords", iterations=15, substeps=1, sqrt="approx")
                    if n <= 100000 and "generic" in which:  # (1M fliers in memory take 60-70 ms a frame: measured before)
                        record(tex, n, wb.SimConfig(kernel="generic", **kw), f"{qname}: generic", graphs=(True,))
                    if "unrolled" in which:
                        record(tex, n, wb.SimConfig(kernel="unrolled", **kw), f"{qname}: unrolled", graphs=(True,))
                    if "unrolled-colored" in which:  # the same generated kernel, in colour order (independent neighbours)
                        record(tex, n, wb.SimConfig(kernel="unrolled", **ckw),
                               f"{qname}: unrolled, colour order", graphs=(True,))
                    if "tiled" in which:
                        record(tex, n, wb.SimConfig(kernel="tiled", **ckw), f"{qname}: tiled",
                               graphs=(True,) if n > 1000 else (True, False))
                    if "auto" in which:  # what kernel="auto" (the default) picks for this grid and count
                        record(tex, n, wb.SimConfig(**kw), f"{qname}: auto", graphs=(True,))
                    if "tiled-grid" in which:  # the same kernel in grid order, by its dependency levels
                        record(tex, n, wb.SimConfig(kernel="tiled", **kw), f"{qname}: tiled, grid order", graphs=(True,))
    # the optimised kernels against the generic one on this device: largest position difference
    # after 60 windy frames with grabs, each against the generic kernel in its own order (grid or
    # colour order)
    if "agree" in sections:
        for name, kernel, solver in (("unrolled", "unrolled", "gauss-seidel"), ("unrolled-colored", "unrolled", "colored"),
                                     ("tiled", "tiled", "colored"), ("tiled-grid", "tiled", "gauss-seidel")):
            if name not in args.design_kernels.split(","):
                continue
            out = []
            for k in ("generic", kernel):
                board, _ = build(100, 512, wb.SimConfig(kernel=k, solver=solver, wind=wind), device)
                board.step(60)
                out.append(np.stack([board.positions(f) for f in board.fliers]))
            diff = float(np.abs(out[0] - out[1]).max())
            res.setdefault("agree", {})[name] = diff
            print(f"agree: {name} against generic ({solver}), 100 fliers x 60 frames: max |dx| = {diff:.3g} m", flush=True)
    # the solver variants of the accuracy benchmark, timed on this device
    if "variants" in sections:
        from accuracy import VARIANTS

        nv = 1000 if args.quick else 100000
        for name, kw in VARIANTS.items():
            record(512, nv, wb.SimConfig(wind=wind, **kw), "v: " + name, graphs=(True,))
    res["rows"] = rows
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"gpu_scale_{str(device).replace(':', '')}.json")
    atomic_write_bytes(path, json.dumps(res, indent=1).encode())
    print(f"\nwrote {path}\n{'label':30s} {'kernel':9s} {'grid':6s} {'fliers':>8s} {'asleep':>8s} {'graph':5s} {'ms/frame':>9s} {'M fs/s':>8s} {'floor ms':>8s} {'floor/achieved':>14s}")
    for r in rows:
        print(f"{r['label'][:30]:30s} {r['kernel'][:9]:9s} {r['grid']:6s} {r['fliers']:8d} {r['asleep']:8d} {r['graph']!s:5s} {r['ms_per_frame_batch']:9.3f} "
              f"{r['flier_steps_per_s'] / 1e6:8.2f} {r.get('floor_ms', float('nan')):8.3f} {r.get('achieved_over_floor', float('nan')):14.3f}")
    awake_ms = {r["fliers"]: r["ms_per_frame_batch"] for r in rows if r["label"].startswith("no wind, awake")}
    for r in rows:
        if r["label"].startswith("no wind, resting") and r["fliers"] in awake_ms:
            print(f"resting/awake at {r['fliers']} fliers ({r['asleep']} asleep): {r['ms_per_frame_batch'] / awake_ms[r['fliers']]:.3f}")


if __name__ == "__main__":
    main()
