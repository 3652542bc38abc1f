"""Cost and effect of paper-paper collisions: each scripted scene of warpboard.scenes, the demo's
windy board, a board of separated moving fliers and (``--stacks N``) N fliers in overlapping
stacks of five, each pinned by a corner in the breeze, with and without
SimConfig(collisions=True).

    python benchmarks/collisions.py [--device cpu] [--separated 200] [--stacks 0] [--json out.json]

Per row: ms per frame (median over the run, synchronised; the first frames, which compile, are
timed apart), and from a second run of the same scene (so that the checks are not timed) the
edge-through-triangle penetrations summed over every frame (wb.penetrations), the worst
stretch of any frame (wb.stretch: collisions must not tear the paper) and the frames in which
the fail-safe had to move paper (impact zones) or send it back that the sweeps' contacts left
crossing (the separated and stacked boards are timed only).
"""

import argparse
import json
import os
import statistics
import time

import warp as wp

import warpboard as wb
from warpboard import gestures, scenes
from warpboard._files import atomic_write_bytes
from warpboard.demo import build_board


def _run(make, collisions, frames, device, check):
    board, script = make(collisions, device)
    player = gestures.Player(board, script) if script else None
    times, pen, active, worst, failsafe = [], 0, 0, 0.0, 0
    for k in range(frames):
        if player is not None:
            player.apply_due()
        wp.synchronize_device(board.device)
        t = time.perf_counter()
        board.step()
        wp.synchronize_device(board.device)
        times.append(time.perf_counter() - t)
        active = max(active, board.collision_stats["active"])
        if check:
            p = wb.penetrations(board)
            pen += p["self"] + p["between"]
            worst = max(worst, wb.stretch(board)["max"])
            stats = board.collision_stats
            failsafe += int(stats["stopped"] + stats["zoned"] > 0)
    return {"first_ms": 1e3 * times[0], "ms_per_frame": 1e3 * statistics.median(times[3:]), "penetrations": pen,
            "max_active": active, "worst_stretch": worst, "failsafe_frames": failsafe}


def _scene(name):
    return lambda coll, dev: scenes.SCENES[name](wb.SimConfig(collisions=coll), device=dev)


def _demo(coll, dev):
    return build_board(dev, wind=True, collisions=coll), None


def _separated(n):
    def make(coll, dev):
        board = wb.Board(size=(0.3 * n, 1.2), config=wb.SimConfig(collisions=coll, sleep_speed=0.0), device=dev)
        # hung by one corner: they swing, flat, and never meet
        board.add_fliers([(0.2, 0.2)] * n, (512, 512), [(0.15 + 0.3 * k, 0.6) for k in range(n)],
                         pins=[[(0.0, 1.0)]] * n)
        return board, None

    return make


def _stacks(n):
    def make(coll, dev):  # stacks of five A4 fliers, each a little off the one below, in the breeze
        cols = max(1, int((n // 5) ** 0.5))
        rows = -(-(n // 5) // cols)
        board = wb.Board(size=(0.5 * cols + 0.3, 0.6 * rows + 0.3),
                         config=wb.SimConfig(collisions=coll, wind=scenes.BREEZE), device=dev)
        centers = [(0.3 + 0.5 * (k % cols) + 0.02 * j, 0.35 + 0.6 * (k // cols) - 0.015 * j)
                   for k in range(n // 5) for j in range(5)]
        board.add_fliers([scenes.A4] * len(centers), (512, 512), centers, pins=[[(0, 1)]] * len(centers))
        return board, None

    return make


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--separated", type=int, default=200, help="fliers on the separated board")
    ap.add_argument("--stacks", type=int, default=0, help="fliers in overlapping stacks of 5 (0: none; timed only)")
    ap.add_argument("--cases", default=None, help="comma-separated case names to run (default: all)")
    ap.add_argument("--contact-designs", default="default",
                    help="comma-separated: 'default', 'generic' (the contact frames on the generic design, "
                         "solver.TILED_CONTACTS = False): rows with collisions for each")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    wp.config.log_level = wp.LOG_WARNING
    dev = wp.get_device(args.device)
    cases = {name: _scene(name) for name in scenes.SCENES}
    cases["demo (breeze)"] = _demo
    cases[f"{args.separated} separated"] = _separated(args.separated)
    if args.stacks:
        cases[f"{args.stacks} in stacks"] = _stacks(args.stacks)
    if args.cases:
        wanted = args.cases.split(",")
        cases = {k: v for k, v in cases.items() if any(k.startswith(w) for w in wanted)}
    from warpboard import solver

    rows = []
    designs = args.contact_designs.split(",")
    for name, make in cases.items():
        check = "separated" not in name and "stacks" not in name
        for coll, design in [(False, "default")] + [(True, d) for d in designs]:
            solver.TILED_CONTACTS = design != "generic"
            timed = _run(make, coll, args.frames, dev, check=False)
            counted = (_run(make, coll, args.frames, dev, check=True) if check
                       else {"penetrations": None, "worst_stretch": None, "failsafe_frames": None})
            rows.append({"case": name, "collisions": coll, "contact_design": design, **timed,
                         **{k: counted[k] for k in ("penetrations", "worst_stretch", "failsafe_frames")}})
            print(rows[-1], flush=True)
    solver.TILED_CONTACTS = True
    print(f"\ndevice {dev} ({dev.name}), {args.frames} frames, {time.strftime('%Y-%m-%d')}")
    print(f"{'case':18s} {'ms/frame free':>13s} {'collisions':>10s} {'x':>6s} {'pen. free':>9s} {'pen. coll':>9s} "
          f"{'stretch free':>12s} {'coll':>8s} {'x':>6s} {'fail-safe':>9s}")
    pairs = [(free, coll) for free in rows if not free["collisions"]
             for coll in rows if coll["collisions"] and coll["case"] == free["case"]]
    for free, coll in pairs:
        pf = "-" if free["penetrations"] is None else str(free["penetrations"])
        pc = "-" if coll["penetrations"] is None else str(coll["penetrations"])
        if free["worst_stretch"] is None:
            sf = sc = sx = fs = "-"
        else:
            sf, sc = f"{100 * free['worst_stretch']:.2f}%", f"{100 * coll['worst_stretch']:.2f}%"
            sx, fs = f"{coll['worst_stretch'] / max(free['worst_stretch'], 1e-12):.2f}", str(coll["failsafe_frames"])
        label = free["case"] if coll["contact_design"] == "default" else f"{free['case']} [{coll['contact_design']}]"
        print(f"{label:18s} {free['ms_per_frame']:13.3f} {coll['ms_per_frame']:10.3f} "
              f"{coll['ms_per_frame'] / free['ms_per_frame']:6.2f} {pf:>9s} {pc:>9s} {sf:>12s} {sc:>8s} {sx:>6s} {fs:>9s}")
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        atomic_write_bytes(args.json, json.dumps({"device": str(dev), "name": dev.name, "frames": args.frames,
                                                  "rows": rows}, indent=1).encode())
