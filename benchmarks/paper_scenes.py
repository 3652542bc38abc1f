"""Issue 32's scenes (warpboard/accuracy.py) for the paper model at its default and with the sweeps
fixed (``tolerance=0``): the figures of benchmarks/RESULTS.md, section 0, and docs/stability.md.

    python benchmarks/paper_scenes.py            # about 2 minutes on a 2-core CPU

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
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results"))
    args = ap.parse_args(argv)
    rows = {name: scenes(wb.SimConfig(**kw), args.device) for name, kw in COLUMNS.items()}
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"paper_scenes_{str(args.device).replace(':', '')}.json")
    atomic_write_bytes(path, json.dumps({"warp": wp.__version__, "device": args.device, "columns": COLUMNS,
                                         "figures": rows}, indent=1).encode())
    print(f"wrote {path}\n")
    print(f"{'figure':26s}" + "".join(f" {name:>10s}" for name in rows))
    for key in rows["default"]:
        scale = 1.0 if key.endswith("_m") else 100.0
        print(f"{key + ('' if key.endswith('_m') else ' %'):26s}" + "".join(f" {rows[n][key] * scale:10.3f}" for n in rows))


if __name__ == "__main__":
    main()
