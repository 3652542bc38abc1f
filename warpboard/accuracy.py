"""Accuracy scenes: how far a solver setting is from the physics it approximates.

Each function builds its own small scene from a :class:`SimConfig` (only the solver fields of
the config matter: dt, substeps, iterations, sqrt, solver, relaxation, compliance, long_range)
and returns plain floats, so that benchmarks and users compare settings with the same code.

- :func:`swing_error`: in-plane swing of a flier pinned at one corner against the rigid
  compound pendulum: period error and the amplitude kept after ten periods (energy loss).
- :func:`trajectory_error`: RMS particle distance over a few seconds against a converged
  reference run of the same scene (exact square root, many substeps).
- :func:`fold_recovery`: a corner folded over and released: time until the flier is flat and
  unfolded again (paper that does not crease), the crease's set, and the bending residual left.
- :func:`scene_stretch`: max and RMS stretch over time of a board of mixed fliers in wind.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .config import SimConfig, Wind
from .metrics import compound_pendulum_period, stretch
from .scene import Board

A4 = (0.210, 0.297)

#: Reference solver: 64 substeps of 20 Gauss-Seidel sweeps per frame, for every flier (no more
#: for slender or fine ones), of the config's own model (the chords with the exact square root
#: and no compliance).
REFERENCE = dict(substeps=64, iterations=20, solver="gauss-seidel", relaxation=1.0, slender_aspect=0.0, fine_cells=0,
                 fall_share=0.0)
CHORD_REFERENCE = dict(sqrt="exact", compliance=0.0, bending_compliance=0.0, long_range=False)


def _com(board, f):
    m = board.masses(f).ravel()
    p = board.positions(f).reshape(-1, 3).astype(np.float64)
    return (m[:, None] * p).sum(axis=0) / m.sum()


def swing_error(config: SimConfig, *, texture_size=(512, 512), periods: int = 10, device="cpu") -> dict:
    """An A4 flier pinned at its top-left corner, released 10 degrees from equilibrium, with no
    damping and no push. Returns ``period`` and ``rigid_period`` (s), ``period_error``
    (relative) and ``amplitude_kept`` (amplitude over the last period / initial amplitude)."""
    cfg = dataclasses.replace(config, damping=0.0, push=0.0, wind=None)
    board = Board(config=cfg, device=device)
    w, h = A4
    pivot = np.array([1.0, 1.0])
    theta = -math.pi / 2 + math.atan2(h, w) + math.radians(10.0)
    c = pivot + np.array([math.cos(theta) * w / 2 + math.sin(theta) * h / 2,
                          math.sin(theta) * w / 2 - math.cos(theta) * h / 2])
    f = board.add_flier(A4, texture_size, center=tuple(c), angle=theta, pins=[(0.0, 1.0)])
    p0 = board.positions(f).reshape(-1, 3)
    pin = p0[(f.shape[0] - 1) * f.shape[1]]
    rigid = compound_pendulum_period(board.masses(f), p0, pin, gravity=-cfg.gravity[1])
    frames = int(math.ceil((periods + 0.5) * rigid / cfg.dt))
    t, ang = np.empty(frames), np.empty(frames)
    for k in range(frames):
        board.step()
        d = _com(board, f)[:2] - pin[:2]
        t[k], ang[k] = board.time, math.atan2(d[0], -d[1])
    up = np.nonzero((ang[:-1] < 0) & (ang[1:] >= 0))[0]
    if len(up) < 2:
        return {"period": float("nan"), "rigid_period": rigid, "period_error": float("nan"), "amplitude_kept": 0.0}
    cross = t[up] - ang[up] * (t[up + 1] - t[up]) / (ang[up + 1] - ang[up])
    period = float(np.mean(np.diff(cross)))
    last = t >= t[-1] - period
    return {
        "period": period,
        "rigid_period": rigid,
        "period_error": period / rigid - 1.0,
        "amplitude_kept": float(np.abs(ang[last]).max() / math.radians(10.0)),
    }


def _gust_scene(cfg, device):
    cfg = dataclasses.replace(cfg, wind=Wind(velocity=(1.0, 0.0, 0.25), gust=0.5, gust_period=1.0, seed=5))
    board = Board(config=cfg, device=device)
    board.add_flier(A4, (512, 512), center=(1.0, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
    return board, None


def _drag_scene(cfg, device):
    """One pin at the top-left corner; the bottom-right corner is carried 25 degrees around the
    pin at constant radius in half a second (a motion the sheet can follow without stretching,
    so the scene has a converged answer), then released to swing."""
    board = Board(config=dataclasses.replace(cfg, wind=None), device=device)
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.7), pins=[(0.0, 1.0)])
    p = board.positions(f)
    pin, corner = p[-1, 0, :2].astype(np.float64), p[0, -1, :2].astype(np.float64)
    arm = corner - pin
    state = {}

    def drive(board, frame):
        t = frame * cfg.dt
        if frame == 0:
            state["g"] = board.grab(tuple(corner))
        elif state["g"].alive and t < 0.5:
            a = math.radians(25.0) * t / 0.5
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            board.move_grab(state["g"], tuple(pin + rot @ arm))
        elif state["g"].alive:
            board.release(state["g"])

    return board, drive


SCENES = {"gust": _gust_scene, "drag": _drag_scene}


def run_scene(name: str, config: SimConfig, *, seconds: float = 2.0, device="cpu") -> np.ndarray:
    """Positions of every particle at every frame of scene ``name``, shape (frames, n, 3)."""
    board, drive = SCENES[name](config, device)
    frames = int(round(seconds / config.dt))
    out = []
    for k in range(frames):
        if drive is not None:
            drive(board, k)
        board.step()
        out.append(np.concatenate([board.positions(f).reshape(-1, 3) for f in board.fliers]))
    return np.stack(out)


def reference_config(config: SimConfig, **overrides) -> SimConfig:
    """``config`` with the converged reference solver (:data:`REFERENCE`) and the same dt."""
    own = CHORD_REFERENCE if config.model == "chords" else {}
    return dataclasses.replace(config, **{**REFERENCE, **own, **overrides})


def trajectory_error(config: SimConfig, scene: str, *, reference: np.ndarray | None = None, seconds: float = 2.0,
                     device="cpu") -> float:
    """RMS distance (m) between the particles of scene ``name`` run with ``config`` and with the
    reference solver, over all frames of ``seconds``. Pass ``reference`` (from :func:`run_scene`
    with :func:`reference_config`) to reuse it across settings."""
    if reference is None:
        reference = run_scene(scene, reference_config(config), seconds=seconds, device=device)
    run = run_scene(scene, config, seconds=seconds, device=device)
    return float(np.sqrt(np.mean(np.sum((run.astype(np.float64) - reference) ** 2, axis=-1))))


def fold_recovery(config: SimConfig, *, seconds: float = 3.0, device="cpu") -> dict:
    """A flier pinned at its top corners has its bottom-right corner folded over toward its
    centre, held, and released. Returns ``time_to_flat`` (s after release until every particle
    is within 1 mm of its resting height and no triangle faces away; inf if never: paper that
    creases, ``SimConfig.crease_angle``, keeps a dog-ear), ``set`` (how far the corner ends from
    where it was before the fold, m: the crease's) and ``bending_residual`` (RMS relative error
    of the bending constraints at the end; the chords')."""
    from . import grid

    board = Board(config=dataclasses.replace(config, wind=None), device=device)
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
    p = board.positions(f)
    corner, centre = p[0, -1, :2].copy(), p[3, 3, :2].copy()
    start = p[0, -1].astype(np.float64)
    g = board.grab(tuple(corner))
    for k in range(30):  # fold the corner over toward the centre in half a second
        board.move_grab(g, tuple(corner + (centre - corner) * 0.8 * (k + 1) / 30))
        board.step()
    board.step(15)
    board.release(g)
    tris = grid.triangles(f.shape[1], f.shape[0])
    z0 = board.model.groups[f.key].z_floor_host[f.slot]
    flat_at = math.inf
    frames = int(round(seconds / config.dt))
    for k in range(frames):
        board.step()
        q = board.positions(f).reshape(-1, 3)
        a, b, c = q[tris[:, 0]], q[tris[:, 1]], q[tris[:, 2]]
        det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        if np.abs(q[:, 2] - z0).max() < 1e-3 and (det > 0).all():
            flat_at = (k + 1) * config.dt
            break
    board.step(max(frames - k - 1, 0))
    bend = stretch(board, families="bending")
    set_ = float(np.linalg.norm(board.positions(f)[0, -1].astype(np.float64) - start))
    return {"time_to_flat": flat_at, "set": set_, "bending_residual": bend["rms"]}


def scene_stretch(config: SimConfig, *, seconds: float = 2.0, device="cpu") -> dict:
    """Max (over frames) of the max stretch, and mean of the RMS stretch, for three fliers of
    7x7, 11x11 and 18x18 particles hanging from pins in a gusty wind."""
    cfg = dataclasses.replace(config, wind=Wind(velocity=(1.5, 0.0, 0.3), gust=0.8, seed=1))
    board = Board(config=cfg, device=device)
    board.add_flier(A4, (512, 512), center=(0.4, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
    board.add_flier((0.148, 0.210), (1024, 1024), center=(1.0, 0.7), pins=[(0.5, 1.0)])
    board.add_flier((0.2, 0.2), (2048, 2048), center=(1.6, 0.7), pins=[(0, 0), (0, 1), (1, 0), (1, 1)])
    worst, rms = 0.0, []
    for _ in range(int(round(seconds / cfg.dt))):
        board.step()
        s = stretch(board)
        worst = max(worst, s["max"])
        rms.append(s["rms"])
    return {"max": worst, "rms": float(np.mean(rms))}


def demo_breeze(wind_seed: int = 1, *, frames: int = 300, device="cpu") -> dict:
    """The demo's board (warpboard.demo, no pictures, its defaults) in its breeze with gust seed
    ``wind_seed`` (1: the demo's own) for ``frames`` frames from its start: ``max``, the worst
    constraint over all frames, and its ``frame``; ``mean_rms``, the mean of the frames' RMS;
    ``flier_frames_over_2pct``, how many fliers' frames pass 2 %."""
    from . import demo
    from .metrics import flier_stretch

    board = demo.build_board(device=device, pictures=False, wind_seed=wind_seed)
    worst, at, rms, over = 0.0, 0, [], 0
    for k in range(frames):
        board.step()
        s = stretch(board)
        rms.append(s["rms"])
        over += sum(flier_stretch(board, f)["max"] > 0.02 for f in board.fliers)
        if s["max"] > worst:
            worst, at = s["max"], k
    return {"wind_seed": wind_seed, "max": worst, "frame": at, "mean_rms": float(sum(rms) / len(rms)),
            "flier_frames_over_2pct": int(over)}


# ---------------------------------------------------------------------------- paper that stays paper
# The scenes of "paper that stays paper": each returns plain floats for a SimConfig (its wind, when
# a scene has one, is the scene's own). Stretch figures are those of warpboard.stretch: the stretch
# families' relative length error.


def _stretch_away(board, flier, held) -> float:
    """The largest stretch of ``flier``'s stretch constraints that touch none of the particles ``held``."""
    from .metrics import constraint_pairs, family_strain

    group = board.model.groups[flier.key]
    pairs, rows, one_way = constraint_pairs(group, unilateral=True)
    keep = ~np.isin(pairs, np.asarray(held)).any(axis=1)
    pos = board.positions(flier).reshape(-1, 3)
    rest = group.rest_host[rows[keep], flier.slot].astype(np.float64)
    return float(family_strain(pos, pairs[keep], rest, one_way[keep]).max(initial=0.0))


def hang_stretch(config: SimConfig, *, size=A4, texture_size=(512, 512), seconds: float = 2.0, device="cpu") -> dict:
    """A flier on two top pins, in still air: the largest ``max`` stretch over the last second and
    the ``rms`` at the end."""
    board = Board(config=dataclasses.replace(config, wind=None), device=device)
    f = board.add_flier(size, texture_size, center=(1.0, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
    frames = int(round(seconds / config.dt))
    worst = 0.0
    for k in range(frames):
        board.step()
        if k >= frames // 2:
            worst = max(worst, stretch(board)["max"])
    return {"max": worst, "rms": stretch(board)["rms"]}


def drag_stretch(config: SimConfig, *, speed: float = 1.0, seconds: float = 0.16, device="cpu") -> dict:
    """An A4 sheet on one top-left pin whose bottom-right corner a finger carries around the pin at
    ``speed`` m/s (a motion the paper can follow: the corner lifted by ``config.lift`` is as far from
    the pin as across the flat sheet): ``max``, the largest stretch over the frames away from the
    grabbed particles, and ``lag``, the largest distance between the finger and the point it holds
    the paper at, m."""
    board = Board(config=dataclasses.replace(config, wind=None), device=device)
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.7), pins=[(0.0, 1.0)])
    p = board.positions(f)
    pin, corner = p[-1, 0, :2].astype(np.float64), p[0, -1, :2].astype(np.float64)
    arm = corner - pin
    radius = float(np.linalg.norm(arm))
    arm *= math.sqrt(max(radius * radius - config.lift * config.lift, 0.0)) / radius  # the lift takes its share
    corner = pin + arm
    g = board.grab(tuple(corner))
    worst = lag = 0.0
    for k in range(int(round(seconds / config.dt))):
        a = speed * (k + 1) * config.dt / radius
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        finger = pin + rot @ arm
        board.move_grab(g, tuple(finger))
        board.step()
        worst = max(worst, _stretch_away(board, f, g.particles))
        lag = max(lag, float(np.hypot(*(np.asarray(getattr(g, "held", g.point)) - finger))))
    return {"max": worst, "lag": lag}


def pull_beyond_reach(config: SimConfig, *, pull: float = 0.12, seconds: float = 1.0, device="cpu") -> dict:
    """An A4 sheet on its two top pins whose bottom-right corner a finger pulls ``pull`` m straight
    down, beyond where the pins let the paper reach, and holds there: ``max`` stretch over the
    frames, ``settled`` over the second half, ``lag``, how far the finger ends from the point
    it holds the paper at, m, that point, ``held``, and where the corner started, ``corner`` (x, y), m."""
    board = Board(config=dataclasses.replace(config, wind=None), device=device)
    f = board.add_flier(A4, (512, 512), center=(1.0, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)])
    corner = board.positions(f)[0, -1, :2].astype(np.float64)
    g = board.grab(tuple(corner))
    frames = int(round(seconds / config.dt))
    worst = settled = 0.0
    for k in range(frames):
        board.move_grab(g, (corner[0], corner[1] - pull * min(1.0, (k + 1) / (0.25 * frames))))
        board.step()
        s = stretch(board)["max"]
        worst = max(worst, s)
        settled = max(settled, s) if k >= frames // 2 else settled
    held = np.asarray(getattr(g, "held", g.point))
    return {"max": worst, "settled": settled, "lag": float(np.hypot(*(held - np.asarray(g.point)))),
            "held": tuple(float(v) for v in held), "corner": tuple(float(v) for v in corner)}


def held_pose(pose: str, size, grid_shape, thickness: float) -> tuple[np.ndarray, list]:
    """Positions (ny, nx, 3) of an isometric pose of a flat flier of ``size`` centred at the
    origin, and the (u, v) of the pins that hold it: ``"arc"``, bowed out of the board about a
    vertical axis, its sides 2 cm closer (pinned at its four corners); ``"fold"``, its bottom-right
    corner folded flat over a 45-degree line through a third of its width (pinned at its top
    corners and the folded corner); ``"twist"``, a strip given a half turn about its long axis,
    both ends flat on the board (the far one face down), 2.5 % closer, pinned at their corners."""
    ny, nx = grid_shape
    w, h = size
    u = np.linspace(0.0, 1.0, nx)[None, :].repeat(ny, 0)
    v = np.linspace(0.0, 1.0, ny)[:, None].repeat(nx, 1)
    x, y = (u - 0.5) * w, (v - 0.5) * h
    out = np.zeros((ny, nx, 3))
    if pose == "arc":
        chord = w - 0.02  # solve 2 R sin(w / 2R) = chord for the radius
        lo, hi = w / math.pi, 1e3
        for _ in range(200):
            r = math.sqrt(lo * hi)
            lo, hi = (r, hi) if 2 * r * math.sin(w / (2 * r)) < chord else (lo, r)
        out[..., 0] = r * np.sin(x / r)
        out[..., 1] = y
        out[..., 2] = r * (np.cos(x / r) - math.cos(w / (2 * r)))  # the sides on the board, the middle out
        return out, [(0, 0), (1, 0), (0, 1), (1, 1)]
    if pose == "fold":
        a = w / 3  # the fold line through (w/2 - a, -h/2) and (w/2, -h/2 + a)
        px, py = w / 2 - a, -h / 2
        n = np.array([1.0, -1.0]) / math.sqrt(2)  # the line's normal, pointing at the corner
        dist = (x - px) * n[0] + (y - py) * n[1]
        flip = dist > 0
        out[..., 0] = np.where(flip, x - 2 * dist * n[0], x)
        out[..., 1] = np.where(flip, y - 2 * dist * n[1], y)
        out[..., 2] = np.where(flip, 2 * thickness, 0.0)
        return out, [(0, 1), (1, 1), (1, 0)]
    if pose == "twist":
        phi = math.pi * u  # a half turn about the long (x) axis, end to end
        out[..., 0] = x * 0.975
        out[..., 1] = y * np.cos(phi)
        out[..., 2] = (y + 0.5 * h) * np.sin(phi)  # the lower edge on the board where the strip stands on it
        return out, [(0, 0), (0, 1), (1, 0), (1, 1)]
    raise ValueError(f"pose must be 'arc', 'fold' or 'twist', got {pose!r}")


def held_stretch(config: SimConfig, pose: str, *, seconds: float = 2.0, device="cpu") -> dict:
    """A flier put into :func:`held_pose` ``pose`` at rest and held there by its pins, in still air:
    the ``rms`` and ``max`` stretch after ``seconds``."""
    size, tex = ((0.40, 0.03), (1024, 128)) if pose == "twist" else (A4, (512, 512))
    cfg = dataclasses.replace(config, wind=None)
    board = Board(config=cfg, device=device)
    f = board.add_flier(size, tex, center=(1.0, 0.7))
    xyz, pins = held_pose(pose, size, f.shape, cfg.thickness)
    xyz[..., 0] += 1.0
    xyz[..., 1] += 0.7
    xyz[..., 2] += board.model.groups[f.key].z_floor_host[f.slot]
    board.set_positions(f, xyz)
    for uv in pins:
        board.pin(f, uv)
    board.step(int(round(seconds / config.dt)))
    s = stretch(board)
    return {"rms": s["rms"], "max": s["max"]}


def elastica_droop(length: float, weight: float, stiffness: float, steps: int = 4000) -> float:
    """Tip droop (m) of a heavy elastica: a strip of ``length`` m clamped horizontally, of weight
    ``weight`` per area (N/m^2) and bending stiffness ``stiffness`` per width (N m), in large
    deflection: D theta'' = -q (L - s) cos theta, theta(0) = 0, theta'(L) = 0, by RK4 and shooting
    on theta'(0)."""

    def rhs(s, z):
        return np.array([z[1], -weight * (length - s) * math.cos(z[0]) / stiffness, math.sin(z[0])])

    def shoot(k0):
        h = length / steps
        z = np.array([0.0, k0, 0.0])
        for i in range(steps):
            s0 = i * h
            a = rhs(s0, z)
            b = rhs(s0 + h / 2, z + h / 2 * a)
            c = rhs(s0 + h / 2, z + h / 2 * b)
            d = rhs(s0 + h, z + h * c)
            z = z + h / 6 * (a + 2 * b + 2 * c + d)
        return z

    lo, hi = 0.0, weight * length * length / (2 * stiffness) * 1.0001  # the root's curvature is at most q L^2 / 2D
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if shoot(mid)[1] > 0 else (mid, hi)
    return float(shoot(0.5 * (lo + hi))[2])


def cantilever_droop(config: SimConfig, length: float, *, width: float = 0.02, texture_size=(2048, 128),
                     stiffness: float | None = None, seconds: float = 4.0, device="cpu") -> dict:
    """A strip of ``length`` x ``width`` m clamped by two pinned columns at one end, gravity along
    its normal (away from the board: ``SimConfig.gravity`` turned to +z, no push, the glass far):
    its tip's droop after ``seconds`` against :func:`elastica_droop` for the free length beyond the
    clamp, with ``stiffness`` (N m; None: ``config.bending_stiffness``) and the config's grammage.
    The clamp acts half way between its two columns: the curvature the first free column's stencil
    measures is that of the cell around it, so the strip bends from there."""
    g = math.hypot(*config.gravity)
    cfg = dataclasses.replace(config, wind=None, gravity=(0.0, 0.0, g), push=0.0, depth=max(1.0, 2 * length),
                              damping=max(config.damping, 3.0), sleep_speed=0.0, restore_strain=0.0)
    board = Board(size=(1.0, 0.5), config=cfg, device=device)
    f = board.add_flier((length, width), texture_size, center=(0.1 + length / 2, 0.25))
    ny, nx = f.shape
    for r in range(ny):
        for c in (0, 1):
            board.pin(f, (c / (nx - 1), r / (ny - 1)))
    board.step(int(round(seconds / cfg.dt)))
    p = board.positions(f).astype(np.float64)
    droop = float(p[:, -1, 2].mean() - p[:, 1, 2].mean())
    d = getattr(cfg, "bending_stiffness", None) if stiffness is None else stiffness
    ref = elastica_droop(length * (nx - 1.5) / (nx - 1), cfg.grammage * g, d) if d else float("nan")
    return {"droop": droop, "reference": ref, "error": droop / ref - 1.0, "shape": (ny, nx)}
