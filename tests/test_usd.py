"""USD export: re-open what was written and compare it with the simulation, bit for bit."""

import os

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
from pxr import Usd, UsdGeom, UsdShade  # noqa: E402

import warpboard as wb  # noqa: E402
from warpboard.export_usd import UsdRecorder  # noqa: E402
from conftest import A4  # noqa: E402


def record_scene(path, frames=40):
    board = wb.Board(config=wb.SimConfig(wind=wb.Wind(velocity=(2.0, 0.0, 0.4), seed=4)), device="cpu")
    img = np.zeros((32, 48, 3), dtype=np.uint8)
    img[..., 0] = 255
    a = board.add_flier(A4, (512, 512), center=(0.5, 0.6), pins=[(0.0, 1.0), (1.0, 1.0)], image=img)
    b = board.add_flier((0.3, 0.2), (1024, 512), center=(1.3, 0.6), pins=[(0.5, 1.0)])
    rec = UsdRecorder(board, path)
    snapshots = {}
    extra_pin = None
    for k in range(frames):
        if k == 10:
            extra_pin = board.pin(b, (0.0, 0.0))
        if k == 25:
            board.unpin(extra_pin)
        if k == 30:
            board.remove_flier(b)
        rec.step(1)
        if board.frame in (5, 20, 29):
            snapshots[board.frame] = {f.id: board.positions(f).reshape(-1, 3).copy() for f in board.fliers}
    rec.save()
    return board, a, b, snapshots


@pytest.mark.parametrize("ext", [".usda", ".usdc", ".usd"])
def test_stage_round_trip(tmp_path, ext):
    path = str(tmp_path / f"board{ext}")
    board, a, b, snaps = record_scene(path)
    stage = Usd.Stage.Open(path)
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == pytest.approx(60.0)
    assert stage.GetStartTimeCode() == 0 and stage.GetEndTimeCode() == 40
    assert stage.GetDefaultPrim().GetPath() == "/Board"
    for f in (a, b):
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(f"/Board/Fliers/Flier_{f.id}"))
        ny, nx = f.shape
        assert len(mesh.GetFaceVertexCountsAttr().Get()) == (nx - 1) * (ny - 1)
        assert len(mesh.GetFaceVertexIndicesAttr().Get()) == 4 * (nx - 1) * (ny - 1)
        assert mesh.GetDoubleSidedAttr().Get() is True
        st = np.array(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st").Get())
        np.testing.assert_array_equal(st, wb.grid.uv_grid(nx, ny).reshape(-1, 2).astype(np.float32))
        for t, snap in snaps.items():
            if f.id in snap:
                pts = np.array(mesh.GetPointsAttr().Get(t), dtype=np.float32)
                assert pts.tobytes() == snap[f.id].tobytes(), f"points of flier {f.id} differ at time code {t}"
                ext_ = np.array(mesh.GetExtentAttr().Get(t))
                np.testing.assert_array_equal(ext_, [snap[f.id].min(0), snap[f.id].max(0)])
    # the removed flier vanishes from frame 31 on (removed before the 31st step)
    vis_b = UsdGeom.Imageable(stage.GetPrimAtPath(f"/Board/Fliers/Flier_{b.id}")).GetVisibilityAttr()
    assert vis_b.Get(29) == UsdGeom.Tokens.inherited
    assert vis_b.Get(31) == UsdGeom.Tokens.invisible
    # materials: a texture for the flier with an image, a colour for the other
    tex = stage.GetPrimAtPath(f"/Board/Materials/FlierMat_{a.id}/Texture")
    asset = UsdShade.Shader(tex).GetInput("file").Get()
    assert os.path.isfile(asset.resolvedPath)
    assert not stage.GetPrimAtPath(f"/Board/Materials/FlierMat_{b.id}/Texture").IsValid()


def test_pins_appear_and_vanish_when_they_did(tmp_path):
    path = str(tmp_path / "pins.usda")
    record_scene(path)
    stage = Usd.Stage.Open(path)
    pins = [UsdGeom.Imageable(p) for p in stage.GetPrimAtPath("/Board/Pins").GetChildren()]
    assert len(pins) == 4  # two on a, one on b, and the one added at frame 10
    extra = pins[3].GetVisibilityAttr()
    assert extra.Get(5) == UsdGeom.Tokens.invisible
    assert extra.Get(11) == UsdGeom.Tokens.inherited
    assert extra.Get(24) == UsdGeom.Tokens.inherited
    assert extra.Get(27) == UsdGeom.Tokens.invisible
    first = pins[0].GetVisibilityAttr()
    assert first.Get(0) == UsdGeom.Tokens.inherited and first.Get(40) == UsdGeom.Tokens.inherited
    # b's own pin goes with b
    assert pins[2].GetVisibilityAttr().Get(35) == UsdGeom.Tokens.invisible


def compliance_errors(path):
    """Errors of USD's compliance checks: ``UsdUtils.ComplianceChecker`` where it exists, else the
    ``UsdValidation`` validators that replace it in usd-core 26 (all registered validators)."""
    from pxr import UsdUtils

    if hasattr(UsdUtils, "ComplianceChecker"):
        checker = UsdUtils.ComplianceChecker(arkit=False, skipARKitRootLayerCheck=False, rootPackageOnly=False,
                                             skipVariants=False, verbose=False)
        checker.CheckCompliance(path)
        return list(checker.GetErrors()) + list(checker.GetFailedChecks())
    from pxr import UsdValidation

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) > 10
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(path))
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors]


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
def test_compliance_checks_report_no_errors(tmp_path, ext):
    path = str(tmp_path / f"board{ext}")
    record_scene(path, frames=10)
    assert compliance_errors(path) == []


def test_failed_save_leaves_the_previous_file_intact(tmp_path, monkeypatch):
    path = str(tmp_path / "board.usda")
    record_scene(path, frames=5)
    before = open(path, "rb").read()
    board = wb.Board(device="cpu")
    board.add_flier(A4, (512, 512), center=(0.5, 0.6))
    rec = UsdRecorder(board, path)
    rec.step(3)
    from pxr import Sdf

    real_export = Sdf.Layer.Export

    def broken_export(self, filename, *args, **kwargs):
        with open(filename, "w") as fh:
            fh.write("#usda 1.0\n(half a file")
        raise RuntimeError("disk full")

    monkeypatch.setattr(Sdf.Layer, "Export", broken_export)
    with pytest.raises(RuntimeError, match="disk full"):
        rec.save()
    monkeypatch.setattr(Sdf.Layer, "Export", real_export)
    assert open(path, "rb").read() == before
    assert sorted(os.listdir(tmp_path)) == ["board.usda", "board_textures"]  # no temporary left behind


@pytest.mark.parametrize("bad, exc, text", [
    ("board.obj", ValueError, "board.obj"),
    ("/no/such/folder/board.usda", ValueError, "/no/such/folder"),
    (42, TypeError, "int"),
])
def test_bad_path_fails_before_any_simulation(bad, exc, text):
    board = wb.Board(device="cpu")
    with pytest.raises(exc, match=text):
        UsdRecorder(board, bad)


def test_save_without_samples_and_bad_arguments():
    board = wb.Board(device="cpu")
    with pytest.raises(TypeError, match="Board"):
        UsdRecorder("board", "x.usda")
    with pytest.raises(ValueError, match="fps"):
        UsdRecorder(board, "x.usda", fps=0)
    with pytest.raises(ValueError, match="nothing recorded"):
        UsdRecorder(board, "x.usda").save()


def test_live_pictures_are_time_sampled_image_files(tmp_path):
    """A flier whose picture changes (a live page) gets one PNG per version, and its texture's
    ``file`` input switches between them at the time codes the pictures changed."""
    board = wb.Board(device="cpu")
    f = board.add_flier((0.3, 0.2), (64, 32), center=(1.0, 0.6), pins=[(0.0, 1.0), (1.0, 1.0)])
    colours = {0: (255, 0, 0), 4: (0, 0, 255), 9: (255, 255, 0)}  # frame -> the page's colour from then on
    path = str(tmp_path / "live.usda")
    rec = UsdRecorder(board, path)
    for k in range(12):
        if k in colours:
            board.set_image(f, np.full((32, 64, 3), colours[k], dtype=np.uint8))
        rec.step()
    rec.save()
    stage = Usd.Stage.Open(path)
    file_input = UsdShade.Shader(stage.GetPrimAtPath(f"/Board/Materials/FlierMat_{f.id}/Texture")).GetInput("file")
    times = file_input.GetAttr().GetTimeSamples()
    assert times == [0.0, 5.0, 10.0]  # recorded after the step of the frame the picture changed
    import imageio.v3 as iio

    for t, colour in zip(times, colours.values()):
        for probe in (t, t + 0.5):  # held until the next change
            asset = file_input.Get(probe)
            assert os.path.isfile(asset.resolvedPath)
            assert tuple(iio.imread(asset.resolvedPath)[5, 5]) == colour
    assert len(os.listdir(tmp_path / "live_textures")) == 3
