"""Issue 32's scenes (warpboard/accuracy.py) for the paper model at its default and with the sweeps
fixed (``tolerance=0``), and the demo's board in its breeze for 5 s at the default, with the
demo's wind seed and three others (the flights are chaotic: one seed's worst frame says little):
the figures of benchmarks/RESULTS.md, section 0, and docs/stability.md.

    python benchmarks/paper_scenes.py            # about 4 minutes on a 2-core CPU

The scenes are deterministic on the CPU: any machine gives the same figures. Printed: a table,
last; written: ``results/paper_scenes_<device>.json``.
"""

from __future__ import annotations

import argparse
import json
import os

import warp as wp

wp.config.log_level = wp.LOG_WARNING

import warpboard as wb  # noqa: E402
from warpboard import accuracy  # noqa: E402
from warpboard._files import atomic_write_bytes  # noqa: E402

COLUMNS = {"default": {}, "fixed": {"tolerance": 0.0}}


def scenes(config: wb.SimConfig, device) -> dict:
    """Every scene's figures (fractions; the lag and the set in m) for ``config``."""
    pull = accuracy.pull_beyond_reach(config, device=device)
    swing = accuracy.swing_error(config, device=device)
    breeze = accuracy.scene_stretch(config, device=device)
    out = {
        "hang_a4_max": accuracy.hang_stretch(config, size=accuracy.A4, device=device)["max"],
        "hang_square_max": accuracy.hang_stretch(config, size=(0.2, 0.2), device=device)["max"],
        "drag_max": accuracy.drag_stretch(config, device=device)["max"],
        "pull_max": pull["max"], "pull_settled": pull["settled"], "pull_lag_m": pull["lag"],
        "swing_amplitude_kept": swing["amplitude_kept"], "swing_period_error": swing["period_error"],
        "breeze_max": breeze["max"], "breeze_rms": breeze["rms"],
        "fold_set_m": accuracy.fold_recovery(config, device=device)["set"],
    }
    for pose in ("arc", "fold", "twist"):
        out[f"held_{pose}_rms"] = accuracy.held_stretch(config, pose, device=device)["rms"]
    for length in (0.2, 0.1, 0.05):
        out[f"cantilever_{round(length * 100)}cm_error"] = accuracy.cantilever_droop(
            config, length, seconds=3.0, device=device)["error"]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--demo-seeds", default="1,2,3,4", help="wind seeds of the demo's breeze (1: the demo's own; '': none)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results"))
    args = ap.parse_args(argv)
    rows = {name: scenes(wb.SimConfig(**kw), args.device) for name, kw in COLUMNS.items()}
    breezes = [accuracy.demo_breeze(int(seed), device=args.device) for seed in args.demo_seeds.split(",") if seed]
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"paper_scenes_{str(args.device).replace(':', '')}.json")
    atomic_write_bytes(path, json.dumps({"warp": wp.__version__, "device": args.device, "columns": COLUMNS,
                                         "figures": rows,
                                         "demo_breeze": breezes}, indent=1).encode())
    print(f"wrote {path}\n")
    print(f"{'figure':26s}" + "".join(f" {name:>10s}" for name in rows))
    for key in rows["default"]:
        scale = 1.0 if key.endswith("_m") else 100.0
        print(f"{key + ('' if key.endswith('_m') else ' %'):26s}" + "".join(f" {rows[n][key] * scale:10.3f}" for n in rows))
    if breezes:
        print(f"\n{'demo breeze, wind seed':26s} {'worst %':>10s} {'frame':>6s} {'mean RMS %':>11s} {'over 2 %':>9s}")
        for b in breezes:
            print(f"{b['wind_seed']:<26d} {b['max'] * 100:10.3f} {b['frame']:6d} {b['mean_rms'] * 100:11.4f} "
                  f"{b['flier_frames_over_2pct']:9d}")


if __name__ == "__main__":
    main()
