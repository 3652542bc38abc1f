"""Touch gestures as scripts: timed touch events played against a board, the same every time.

A script is a list of :class:`Touch` events (finger down, move, up) with times in seconds from
the start of the script, a finger id, a board point (x, y) in metres and a tool:

- ``"hand"``: down grabs the topmost flier under the point (:meth:`Board.grab`), move drags it,
  up lets go.
- ``"pin"``: a tap. Down on a pushpin (within ``pin_radius`` of it) removes it; down on a flier
  elsewhere pins it at the touched (u, v); move and up do nothing.

Scripts are stored as JSON (``{"events": [{"t": 0.0, "kind": "down", "finger": 0, "point":
[x, y], "tool": "hand"}, ...]}``); :func:`drag`, :func:`fold_corner`, :func:`drag_around`,
:func:`twist` and :func:`tap` write the common gestures. :meth:`Board.play` plays a script: each event is applied at
the first frame boundary at or after its time, so the same script on the same board gives the
same bits.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from typing import Iterable, Sequence

from ._files import atomic_write_bytes, check_folder
from .config import check_real, check_vector

KINDS = ("down", "move", "up")
TOOLS = ("hand", "pin")


@dataclass(frozen=True)
class Touch:
    """One touch event: at ``t`` s from the start of the script, finger ``finger`` goes ``kind``
    ("down", "move" or "up") at board point ``point`` (x, y), m, with ``tool`` ("hand" or "pin")."""

    t: float
    kind: str
    finger: int
    point: tuple[float, float]
    tool: str = "hand"

    def __post_init__(self):
        object.__setattr__(self, "t", check_real("t", self.t, low=0.0))
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        object.__setattr__(self, "finger", check_real("finger", self.finger, low=0, integer=True))
        object.__setattr__(self, "point", check_vector("point", self.point, 2))
        if self.tool not in TOOLS:
            raise ValueError(f"tool must be one of {TOOLS}, got {self.tool!r}")


def as_script(events: Iterable) -> list[Touch]:
    """Validate a script: Touch events, or dicts with their fields, in time order; a finger goes
    down before it moves or lifts and is not down twice."""
    out = []
    for k, e in enumerate(events):
        if isinstance(e, dict):
            try:
                e = Touch(**e)
            except TypeError as err:
                raise ValueError(f"event {k} has bad fields: {err}") from None
        elif not isinstance(e, Touch):
            raise TypeError(f"event {k} must be a Touch or a dict, got {type(e).__name__}")
        out.append(e)
    down: set[int] = set()
    for k, e in enumerate(out):
        if k and e.t < out[k - 1].t:
            raise ValueError(f"event {k} at t = {e.t} s comes before event {k - 1} at t = {out[k - 1].t} s")
        if e.kind == "down":
            if e.finger in down:
                raise ValueError(f"event {k}: finger {e.finger} is already down")
            down.add(e.finger)
        elif e.finger not in down:
            raise ValueError(f"event {k}: finger {e.finger} goes {e.kind} without going down first")
        elif e.kind == "up":
            down.discard(e.finger)
    return out


def load_script(path: str | os.PathLike) -> list[Touch]:
    """Read a JSON script written by :func:`save_script` (or by hand)."""
    with open(path) as fh:
        data = json.load(fh)
    if not isinstance(data, dict) or not isinstance(data.get("events"), list):
        raise ValueError(f"{os.fspath(path)!r} is not a gesture script: expected an object with an 'events' list")
    return as_script(data["events"])


def save_script(events: Iterable, path: str | os.PathLike) -> None:
    """Write a script as JSON, atomically (a temporary file renamed into place)."""
    script = as_script(events)
    text = json.dumps({"events": [{**asdict(e), "point": list(e.point)} for e in script]}, indent=1)
    atomic_write_bytes(check_folder(path), text.encode())


def _path(finger, start, points, t0, seconds, hold, tool="hand"):
    """Down at ``start``, moves through ``points`` evenly over ``seconds``, held ``hold`` s, up."""
    ev = [Touch(t0, "down", finger, tuple(start), tool)]
    n = len(points)
    for k, p in enumerate(points):
        ev.append(Touch(t0 + seconds * (k + 1) / n, "move", finger, (float(p[0]), float(p[1])), tool))
    ev.append(Touch(t0 + seconds + hold, "up", finger, tuple(points[-1] if n else start), tool))
    return ev


def drag(points: Sequence[Sequence[float]], *, seconds: float = 1.0, hold: float = 0.25, t0: float = 0.0,
         finger: int = 0) -> list[Touch]:
    """A finger down at ``points[0]`` (x, y), m, moving through the rest of ``points`` evenly over
    ``seconds``, held ``hold`` s at the last one, then up: any path a hand can drag along."""
    pts = [check_vector(f"points[{k}]", p, 2) for k, p in enumerate(points)]
    if len(pts) < 2:
        raise ValueError(f"a drag needs at least 2 points, got {len(pts)}")
    seconds = check_real("seconds", seconds, low=0.0, low_open=True)
    hold = check_real("hold", hold, low=0.0)
    t0 = check_real("t0", t0, low=0.0)
    return _path(finger, pts[0], pts[1:], t0, seconds, hold)


def fold_corner(corner: Sequence[float], toward: Sequence[float], *, fraction: float = 0.8, seconds: float = 0.5,
                hold: float = 0.25, steps: int = 30, t0: float = 0.0, finger: int = 0) -> list[Touch]:
    """Grab at ``corner`` (x, y) and drag ``fraction`` of the way to ``toward`` (e.g. the flier's
    centre) over ``seconds``, hold, let go: the corner lifts and folds over the flier."""
    cx, cy = check_vector("corner", corner, 2)
    tx, ty = check_vector("toward", toward, 2)
    steps = check_real("steps", steps, low=1, integer=True)
    pts = [(cx + (tx - cx) * fraction * (k + 1) / steps, cy + (ty - cy) * fraction * (k + 1) / steps) for k in range(steps)]
    return _path(finger, (cx, cy), pts, t0, seconds, hold)


def drag_around(start: Sequence[float], pivot: Sequence[float], angle: float, *, seconds: float = 1.0,
                hold: float = 0.25, steps: int = 30, t0: float = 0.0, finger: int = 0) -> list[Touch]:
    """Grab at ``start`` and drag along the arc of ``angle`` rad (counter-clockwise) about
    ``pivot``: rotates a flier pinned at ``pivot``."""
    sx, sy = check_vector("start", start, 2)
    px, py = check_vector("pivot", pivot, 2)
    angle = check_real("angle", angle)
    r, a0 = math.hypot(sx - px, sy - py), math.atan2(sy - py, sx - px)
    pts = [(px + r * math.cos(a0 + angle * (k + 1) / steps), py + r * math.sin(a0 + angle * (k + 1) / steps))
           for k in range(steps)]
    return _path(finger, (sx, sy), pts, t0, seconds, hold)


def twist(a: Sequence[float], b: Sequence[float], angle: float, *, seconds: float = 1.0, hold: float = 0.25,
          steps: int = 30, t0: float = 0.0) -> list[Touch]:
    """Two fingers at ``a`` and ``b`` turning ``angle`` rad about their midpoint (fingers 0 and 1)."""
    a = check_vector("a", a, 2)
    b = check_vector("b", b, 2)
    mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    ea, eb = drag_around(a, mid, angle, seconds=seconds, hold=hold, steps=steps, t0=t0, finger=0), \
        drag_around(b, mid, angle, seconds=seconds, hold=hold, steps=steps, t0=t0, finger=1)
    return sorted(ea + eb, key=lambda e: (e.t, e.finger))  # stable: same-time events keep finger order


def tap(point: Sequence[float], *, t0: float = 0.0, tool: str = "pin", finger: int = 0) -> list[Touch]:
    """A tap (down and up at once) at ``point``, by default with the pin tool."""
    p = check_vector("point", point, 2)
    return [Touch(t0, "down", finger, p, tool), Touch(t0, "up", finger, p, tool)]


class Player:
    """Plays a script against ``board`` from its current frame, one frame at a time: call
    :meth:`apply_due` before each ``board.step()`` (for loops that do other work per frame, such
    as recording). :func:`play` runs it to the end."""

    def __init__(self, board, script, *, pin_radius: float = 0.01):
        self.board = board
        self.events = as_script(script)
        self.pin_radius = check_real("pin_radius", pin_radius, low=0.0)
        self.start = board.frame
        self.next = 0  # index of the next event
        self.fingers: dict[int, object] = {}
        self.log: list[dict] = []

    def frame_of(self, event: Touch) -> int:
        """The board frame at which ``event`` is applied: the first at or after its time."""
        return self.start + math.ceil(event.t / self.board.config.dt - 1e-9)

    @property
    def done(self) -> bool:
        return self.next >= len(self.events)

    def apply_due(self) -> None:
        """Apply every event due at or before the board's current frame."""
        board = self.board
        while not self.done and self.frame_of(self.events[self.next]) <= board.frame:
            e = self.events[self.next]
            self.next += 1
            entry = {"t": e.t, "frame": board.frame, "kind": e.kind, "finger": e.finger, "tool": e.tool,
                     "result": None}
            if e.tool == "hand":
                if e.kind == "down":
                    g = board.grab(e.point)
                    self.fingers[e.finger] = g
                    entry["result"] = None if g is None else g.flier.id
                else:
                    g = self.fingers.get(e.finger)
                    if g is not None and g.alive:
                        if e.kind == "move":
                            board.move_grab(g, e.point)
                        else:
                            board.release(g)
                    if e.kind == "up":
                        self.fingers.pop(e.finger, None)
            elif e.kind == "down":  # the pin tool acts on touch-down
                entry["result"] = _pin_tap(board, e.point, self.pin_radius)
            self.log.append(entry)


def play(board, script, *, pin_radius: float = 0.01, settle: float = 0.0) -> list[dict]:
    """Play ``script`` against ``board`` from its current frame (see :meth:`Board.play`)."""
    player = Player(board, script, pin_radius=pin_radius)
    settle = check_real("settle", settle, low=0.0)
    while not player.done:
        due = player.frame_of(player.events[player.next])
        if due > board.frame:
            board.step(due - board.frame)
        player.apply_due()
    if settle:
        board.step(math.ceil(settle / board.config.dt - 1e-9))
    return player.log


def _pin_tap(board, point, radius):
    """Remove the pushpin within ``radius`` of ``point`` (the nearest), else pin the topmost flier
    under ``point`` at the touched (u, v). Returns ("unpin" | "pin", flier id) or None."""
    best, best_d = None, radius
    for pin in board.pins:
        r, c = pin.particle
        x, y, _ = board.positions(pin.flier)[r, c]
        d = math.hypot(x - point[0], y - point[1])
        if d <= best_d:
            best, best_d = pin, d
    if best is not None:
        board.unpin(best)
        return ("unpin", best.flier.id)
    hit = board.pick(point)
    if hit is None:
        return None
    try:
        board.pin(hit.flier, hit.uv)
    except ValueError:  # a grab holds that particle: the tap does nothing
        return None
    return ("pin", hit.flier.id)
