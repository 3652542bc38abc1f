"""Run time against error: every solver variant through the same accuracy scenes and timing.

    python benchmarks/accuracy.py --quick            # about a minute on a CPU
    python benchmarks/accuracy.py --device cuda:0 --fliers 100000 --no-plot

For each variant: ms per frame for a board of N hanging A4 fliers (7x7 particles) in wind,
timed after warm-up with device synchronisation (median over frames), and the errors of
:mod:`warpboard.accuracy`: stretch, swing period error and amplitude kept, trajectory error
against a float64 reference (gust, drag), fold recovery. The plain NumPy implementation of the
seed's scheme is timed on the same board without wind (it has none) next to the Warp seed
variant without wind. Writes JSON (and a Pareto plot with matplotlib, when installed).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import sys
import time

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import warpboard as wb  # noqa: E402
from warpboard import accuracy  # noqa: E402
from warpboard._files import atomic_write_bytes  # noqa: E402
from warpboard.reference import NumpyFliers  # noqa: E402

SEED = dict(model="chords", iterations=15, substeps=1, sqrt="approx")
VARIANTS = {
    "paper 7 x 2 (default)": dict(),
    "paper 7 x 2, tolerance 0.3 %": dict(tolerance=0.003),
    "paper 7 x 1, tolerance 0.5 %": dict(iterations=1, tolerance=0.005, max_iterations=8),
    "paper 5 x 2, tolerance 0.5 %": dict(substeps=5, tolerance=0.005),
    "paper 7 x 2 fixed": dict(tolerance=0.0),
    "paper 10 x 2 fixed": dict(substeps=10, iterations=2, tolerance=0.0),
    "paper 7 x 3 fixed": dict(substeps=7, iterations=3, tolerance=0.0),
    "paper 5 x 3 fixed": dict(substeps=5, iterations=3, tolerance=0.0),
    "paper 14 x 1 fixed": dict(substeps=14, iterations=1, tolerance=0.0),
    "paper 7 x 2, no long-range": dict(long_range=False),
    "paper 7 x 2, colour order": dict(solver="colored"),
    "seed (GS 15 it, approx sqrt)": SEED,
    "exact sqrt": dict(SEED, sqrt="exact"),
    "GS by colour groups": dict(SEED, solver="colored"),
    "Jacobi": dict(SEED, solver="jacobi"),
    "Jacobi, omega 1.5": dict(SEED, solver="jacobi", relaxation=1.5),
    "XPBD (1e-8 m/N)": dict(SEED, sqrt="exact", compliance=1e-8),
    "long-range attach.": dict(SEED, long_range=True),
    "3 substeps x 5 it": dict(model="chords", iterations=5, substeps=3, sqrt="approx"),
    "5 substeps x 3 it": dict(model="chords", iterations=3, substeps=5, sqrt="approx"),
    "15 substeps x 1 it": dict(model="chords", iterations=1, substeps=15, sqrt="approx"),
    "15 x 1, exact sqrt": dict(model="chords", iterations=1, substeps=15, sqrt="exact"),
    "15 x 1, long-range": dict(model="chords", iterations=1, substeps=15, sqrt="approx", long_range=True),
    "5 x 3, long-range": dict(model="chords", iterations=3, substeps=5, sqrt="approx", long_range=True),
    "10 substeps x 1 it": dict(model="chords", iterations=1, substeps=10, sqrt="approx"),
    "8 substeps x 1 it": dict(model="chords", iterations=1, substeps=8, sqrt="approx"),
    "8 x 1, exact sqrt": dict(model="chords", iterations=1, substeps=8, sqrt="exact"),
    "6 substeps x 2 it": dict(model="chords", iterations=2, substeps=6, sqrt="approx"),
    "4 substeps x 3 it": dict(model="chords", iterations=3, substeps=4, sqrt="approx"),
    "3 substeps x 4 it": dict(model="chords", iterations=4, substeps=3, sqrt="approx"),
    "3 x 4, no fine substeps": dict(model="chords", iterations=4, substeps=3, sqrt="approx", fine_cells=0),
    "3 x 4, colour groups": dict(model="chords", iterations=4, substeps=3, sqrt="approx", solver="colored"),
    "2 substeps x 7 it": dict(model="chords", iterations=7, substeps=2, sqrt="approx"),
    "3 substeps x 3 it": dict(model="chords", iterations=3, substeps=3, sqrt="approx"),
    "4 substeps x 2 it": dict(model="chords", iterations=2, substeps=4, sqrt="approx"),
    "3 x 4, soft bending (0.1 m/N)": dict(model="chords", iterations=4, substeps=3, sqrt="approx", bending_compliance=0.1),
}
ERRORS = ["stretch_max", "stretch_rms", "period_error", "energy_lost", "gust_rms_m", "drag_rms_m", "fold_time_s",
          "hang_max", "drag_stretch_max", "pull_stretch_max", "held_arc_rms"]


def timing_board(n: int, config: wb.SimConfig, device, wind=True, px: int = 512) -> wb.Board:
    """n A4 fliers (7x7 at ``px`` 512, 11x11 at 1024, 18x18 at 2048) pinned at their top corners,
    on a board sized to hold them in a grid. They never fall asleep: the timings are of the solver
    (a resting board is timed apart, in gpu_scale.py)."""
    cols = max(1, int(math.ceil(math.sqrt(n))))
    rows = int(math.ceil(n / cols))
    cfg = dataclasses.replace(config, wind=wb.Wind(velocity=(1.5, 0.0, 0.3), gust=0.8, seed=1) if wind else None,
                              sleep_speed=0.0)
    board = wb.Board(size=(0.25 * cols + 0.1, 0.35 * rows + 0.1), config=cfg, device=device)
    centers = [(0.175 + 0.25 * (k % cols), 0.25 + 0.35 * (k // cols)) for k in range(n)]
    board.add_fliers([accuracy.A4] * n, (px, px), centers, pins=[[(0.0, 1.0), (1.0, 1.0)]] * n)
    return board


def time_steps(step, sync, frames: int) -> dict:
    t0 = time.perf_counter()
    step()  # first frame: kernel compile or cache load
    sync()
    first = time.perf_counter() - t0
    for _ in range(3):
        step()
    sync()
    samples = []
    for _ in range(frames):
        t0 = time.perf_counter()
        step()
        sync()
        samples.append(time.perf_counter() - t0)
    return {"ms_per_frame": 1e3 * statistics.median(samples), "first_frame_s": first}


def time_variant(config, n, device, frames, wind=True):
    board = timing_board(n, config, device, wind=wind)
    return time_steps(board.step, lambda: wp.synchronize_device(board.device), frames)


def errors_of(config, refs, device) -> dict:
    s = accuracy.scene_stretch(config, device=device)
    sw = accuracy.swing_error(config, device=device)
    # the bending's elastic recovery: of paper that does not crease (a crease keeps a dog-ear)
    fold = accuracy.fold_recovery(dataclasses.replace(config, crease_angle=0.0), device=device)
    return {
        "stretch_max": s["max"],
        "stretch_rms": s["rms"],
        "period_error": abs(sw["period_error"]),
        "energy_lost": 1.0 - sw["amplitude_kept"] ** 2,
        "gust_rms_m": accuracy.trajectory_error(config, "gust", reference=refs["gust"], device=device),
        "drag_rms_m": accuracy.trajectory_error(config, "drag", reference=refs["drag"], device=device),
        "fold_time_s": fold["time_to_flat"],
        "fold_bending_residual": fold["bending_residual"],
        "hang_max": accuracy.hang_stretch(config, device=device)["max"],
        "drag_stretch_max": accuracy.drag_stretch(config, device=device)["max"],
        "pull_stretch_max": accuracy.pull_beyond_reach(config, device=device)["max"],
        "held_arc_rms": accuracy.held_stretch(config, "arc", device=device)["rms"],
    }


def pareto(rows, key):
    """Names of the variants on the (ms/frame, key) Pareto front."""
    pts = sorted(((r["ms_per_frame"], r[key], r["variant"]) for r in rows if np.isfinite(r[key])))
    front, best = [], math.inf
    for ms, err, name in pts:
        if err < best:
            front.append(name)
            best = err
    return front


def plot(rows, path, title):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot")
        return
    fig, axes = plt.subplots(3, 4, figsize=(17, 11))
    for ax, key in zip(axes.ravel(), ERRORS):
        front = set(pareto(rows, key))
        for r in rows:
            on = r["variant"] in front
            ax.scatter(r["ms_per_frame"], max(r[key], 1e-7), c="tab:red" if on else "tab:blue", s=30 if on else 14)
            ax.annotate(r["variant"], (r["ms_per_frame"], max(r[key], 1e-7)), fontsize=6, alpha=0.8)
        ax.set_xlabel("ms per frame")
        ax.set_ylabel(key)
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(ERRORS):]:
        ax.axis("off")
    fig.suptitle(title + "  (red: Pareto front)")
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)
    print(f"wrote {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--fliers", type=int, default=None, help="fliers on the timing board (default 1024, quick 256)")
    ap.add_argument("--frames", type=int, default=None, help="timed frames (default 100, quick 30)")
    ap.add_argument("--quick", action="store_true", help="small sizes: about a minute on a CPU")
    ap.add_argument("--variants", default=None, help="subset of variant names, separated by semicolons")
    ap.add_argument("--skip-errors", action="store_true", help="timing only (e.g. on a GPU; errors are device-independent)")
    ap.add_argument("--no-numpy", action="store_true", help="skip the NumPy baseline")
    ap.add_argument("--no-plot", action="store_true")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results"))
    args = ap.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    n = args.fliers or (256 if args.quick else 1024)
    frames = args.frames or (30 if args.quick else 100)
    device = wp.get_device(args.device)
    names = list(VARIANTS) if args.variants is None else [v.strip() for v in args.variants.split(";")]
    ref_substeps = 64 if args.quick else 128

    refs = {}  # model -> the float64 reference trajectories of its own model
    if not args.skip_errors:
        for model in sorted({wb.SimConfig(**VARIANTS[name]).model for name in names}):
            t0 = time.perf_counter()
            base, got = wb.SimConfig(model=model), {}
            for scene in ("gust", "drag"):
                got[scene] = accuracy.run_scene(scene, accuracy.reference_config(base, substeps=ref_substeps,
                                                                                 precision="float64"))
                half = accuracy.run_scene(scene, accuracy.reference_config(base, substeps=ref_substeps // 2,
                                                                           precision="float64"))
                got[scene + "_self_rms_m"] = float(np.sqrt(np.mean(np.sum((half - got[scene]) ** 2, axis=-1))))
            refs[model] = got
            print(f"{model} references ({ref_substeps} substeps x 20 it, float64) in {time.perf_counter() - t0:.1f} s; "
                  f"difference to {ref_substeps // 2} substeps: gust {got['gust_self_rms_m'] * 1e3:.2f} mm, "
                  f"drag {got['drag_self_rms_m'] * 1e3:.2f} mm")

    rows = []
    for name in names:
        cfg = wb.SimConfig(**VARIANTS[name])
        row = {"variant": name, "config": VARIANTS[name], "device": str(device), "fliers": n}
        row.update(time_variant(cfg, n, device, frames))
        row["ms_per_frame_no_wind"] = time_variant(cfg, n, device, frames, wind=False)["ms_per_frame"]
        if not args.skip_errors:
            row.update(errors_of(cfg, refs[cfg.model], "cpu"))
        rows.append(row)
        print(f"  {name:30s} {row['ms_per_frame']:9.3f} ms/frame" +
              ("" if args.skip_errors else f"  stretch max {row['stretch_max']:.4f}  drag {row['drag_rms_m'] * 1e3:.1f} mm"))

    numpy_row = None
    if not args.no_numpy:
        board = timing_board(n, wb.SimConfig(**SEED), "cpu", wind=False)
        ref = NumpyFliers.from_board(board)
        numpy_row = {"variant": "NumPy seed scheme (no wind)", "device": "cpu (numpy)", "fliers": n,
                     **time_steps(ref.step, lambda: None, max(3, frames // 10))}
        print(f"  {numpy_row['variant']:30s} {numpy_row['ms_per_frame']:9.3f} ms/frame")

    result = {
        "date": time.strftime("%Y-%m-%d"),
        "command": "python " + " ".join([os.path.relpath(__file__)] + sys.argv[1:] if argv is None else [__file__] + argv),
        "device": str(device),
        "device_name": device.name if device.is_cuda else platform.processor() or platform.machine(),
        "warp": wp.__version__,
        "fliers": n,
        "frames": frames,
        "references": {k: v for k, v in refs.items() if k.endswith("_m")},
        "variants": rows,
        "numpy_baseline": numpy_row,
    }
    if not args.skip_errors:
        result["pareto"] = {key: pareto(rows, key) for key in ERRORS}
    os.makedirs(args.out, exist_ok=True)
    tag = ("quick_" if args.quick else "") + str(device).replace(":", "")
    path = os.path.join(args.out, f"accuracy_{tag}.json")
    atomic_write_bytes(path, json.dumps(result, indent=1, default=float).encode())
    print(f"wrote {path}")
    if not args.no_plot and not args.skip_errors:
        plot(rows, os.path.join(args.out, f"pareto_{tag}.png"), f"warpboard: {n} fliers on {device} ({result['date']})")

    # the table, last
    seed_ms = rows[0]["ms_per_frame"] if rows and rows[0]["variant"].startswith("seed") else None
    hdr = f"{'variant':30s} {'ms/frame':>9s} {'x seed':>7s}"
    if not args.skip_errors:
        hdr += "".join(f" {k:>12s}" for k in ERRORS)
    print("\n" + hdr)
    for r in rows:
        line = f"{r['variant']:30s} {r['ms_per_frame']:9.3f} {r['ms_per_frame'] / seed_ms if seed_ms else float('nan'):7.2f}"
        if not args.skip_errors:
            line += "".join(f" {r[k]:12.4g}" for k in ERRORS)
        print(line)
    if numpy_row:
        print(f"{numpy_row['variant']:30s} {numpy_row['ms_per_frame']:9.3f}  (Warp seed without wind: "
              f"{rows[0]['ms_per_frame_no_wind']:.3f} ms)" if rows else "")
    return result


if __name__ == "__main__":
    main()
