"""The README's first example runs as written and does what its comments say."""

import os
import re

import numpy as np

import warpboard as wb

README = os.path.join(os.path.dirname(__file__), "..", "README.md")


def readme_python_blocks() -> list[str]:
    with open(README, encoding="utf-8") as fh:
        return re.findall(r"```python\n(.*?)```", fh.read(), re.S)


def test_the_readme_example_runs_and_the_flier_swings_back_under_its_pins(capsys):
    """The example of "Using it": the grab finds the A4 flier, the positions come back as
    (ny, nx, 3) with row ny - 1 the top edge (v = 1), so the pinned top corners sit where the
    flier's spec put them, and two seconds after the release the flier hangs back under its
    pins, paper-like."""
    ns = {}
    exec(compile(readme_python_blocks()[0], README, "exec"), ns)
    board, a4, g, xyz = ns["board"], ns["a4"], ns["g"], ns["xyz"]
    assert g is not None and g.flier is a4
    assert xyz.shape == a4.shape + (3,)
    w, h = a4.size
    cx, cy = a4.center
    np.testing.assert_allclose(xyz[-1, 0], (cx - w / 2, cy + h / 2, 0.0), atol=1e-6)  # uv (0, 1)
    np.testing.assert_allclose(xyz[-1, -1], (cx + w / 2, cy + h / 2, 0.0), atol=1e-6)  # uv (1, 1)
    centroid = xyz.reshape(-1, 3).mean(axis=0)
    assert abs(centroid[0] - cx) < 0.03  # dragged 10 cm right, then back between its pins
    assert centroid[1] < cy + h / 2 - 0.1  # hanging down from them
    s = wb.stretch(board)
    assert s["rms"] < 0.01, s
    assert repr(s) in capsys.readouterr().out  # what the example prints
