# Stage: sleeping. A flier whose particles all moved less than ``sleep_speed * h`` in the last
# substep of ``sleep_frames`` frames in a row is put to sleep: its velocity is zeroed and the step
# kernels skip it (one read of its state) until something wakes it. The host wakes a flier when
# it is grabbed, pinned or unpinned, when the wind rises, and on request; a grabbed flier is
# HELD and never sleeps. Sleeping is compiled out of the step kernels when the scene turns it
# off or has wind (wind moves every flier).
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .types import vec_types

# Flier slot states (the ``active`` array of a group)
EMPTY = wp.constant(0)  # no flier in the slot
AWAKE = wp.constant(1)  # stepped, may fall asleep
ASLEEP = wp.constant(2)  # skipped until woken
HELD = wp.constant(3)  # stepped, never sleeps (a finger holds it)


@wp.func
def settle(state: int, rest: int, still: bool, sleep_frames: int):
    """Next ``(state, rest)`` of a flier after a frame: ``rest`` counts the frames in a row in
    which it stayed ``still``; an AWAKE flier falls ASLEEP after ``sleep_frames`` of them."""
    if state != AWAKE:
        return state, 0
    r = int(0)
    if still:
        r = rest + 1
    if r >= sleep_frames:
        return ASLEEP, 0
    return AWAKE, r


@functools.cache
def sleep_stage(scalar):
    """``settle_flier(f, n, sleep_move2, sleep_frames, active, rest_frames, pos, prev)`` for
    ``scalar`` precision: the last stage of a frame of an AWAKE flier in memory."""
    _, vec3, _ = vec_types(scalar)

    @wp.func
    def settle_flier(f: int, n: int, sleep_move2: scalar, sleep_frames: int, active: wp.array(dtype=int),
                     rest_frames: wp.array(dtype=int), pos: wp.array2d(dtype=vec3), prev: wp.array2d(dtype=vec3)):
        """Count a still frame of flier ``f`` (its largest move in the last substep under
        ``sqrt(sleep_move2)``); put it to sleep, at rest, after ``sleep_frames`` of them."""
        m2 = scalar(0.0)
        for p in range(n):
            m2 = wp.max(m2, wp.length_sq(pos[p, f] - prev[p, f]))
        new_state, count = settle(AWAKE, rest_frames[f], m2 < sleep_move2, sleep_frames)
        rest_frames[f] = count
        if new_state == ASLEEP:
            active[f] = ASLEEP
            for p in range(n):
                prev[p, f] = pos[p, f]

    return settle_flier


@wp.kernel
def wake_fliers(slots: wp.array(dtype=int), state: wp.array(dtype=int), rest: wp.array(dtype=int)):
    """Wake the fliers in ``slots`` (a HELD flier stays HELD) and restart their rest count."""
    f = slots[wp.tid()]
    if state[f] == ASLEEP:
        state[f] = AWAKE
    rest[f] = 0


@wp.kernel
def wake_all(state: wp.array(dtype=int), rest: wp.array(dtype=int)):
    """Wake every sleeping flier of a group."""
    f = wp.tid()
    if state[f] == ASLEEP:
        state[f] = AWAKE
    rest[f] = 0


@wp.kernel
def hold_fliers(slots: wp.array(dtype=int), held: int, state: wp.array(dtype=int), rest: wp.array(dtype=int)):
    """Mark the fliers in ``slots`` HELD (``held`` = 1) or AWAKE again (0)."""
    f = slots[wp.tid()]
    if state[f] != EMPTY:
        if held == 1:
            state[f] = HELD
        else:
            state[f] = AWAKE
    rest[f] = 0
