"""System calibration (seed Sec. 3.1, 3.2) on the simulated rig, against its truth."""

import json

import cv2
import numpy as np
import pytest

from camproj.app.setup import calibrate_sim
from camproj.calib.calibration import Calibration, CalibrationError
from camproj.calib.corners import find_charuco
from camproj.calib.plane import plane_from_points, table_frame
from camproj.calib.procedure import calibrate
from camproj.errors import InputError
from camproj.eval.calibration import GOALS, calibration_errors
from camproj.frames import inv_T, transform_points
from camproj.rig.board import BoardModel, BoardPresenter
from camproj.sim.rig import SimRig
from camproj.sim.scene import parse_scene
from camproj.sim.targets import BoardTarget

EMPTY = {"name": "empty", "objects": []}


@pytest.fixture(scope="module")
def calibrated():
    rig = SimRig(parse_scene(EMPTY))
    n_bodies = _n_bodies(rig)
    cal = calibrate_sim(rig, views=12, seed=0)
    yield rig, cal, n_bodies
    rig.close()


def _n_bodies(rig):
    import pybullet as pb

    return pb.getNumBodies(physicsClientId=rig.world.client)


def test_calibration_meets_the_goals(calibrated):
    rig, cal, _ = calibrated
    err = calibration_errors(cal, rig.truth)
    # every goal, the lens' (0.5 px over the whole image, issue 13) included: the
    # ChArUco board's part views put corners within about 65 px of the image corners
    for key, goal in GOALS.items():
        assert abs(err[key]) <= goal, (key, err[key])
    assert cal.info["kinect"]["distortion_terms"] == 5
    assert err["within_goals"]
    for k in ("fx", "fy", "cx", "cy"):
        assert abs(err[f"kinect_{k}_px"]) < 2.0, (k, err)
    assert 0 < cal.rms_kinect_px < 0.5
    assert 0 < cal.rms_projector_px < 1.5


def test_calibration_is_consistent(calibrated):
    rig, cal, n_bodies = calibrated
    # the board target is gone again and the projector is dark
    assert _n_bodies(rig) == n_bodies
    assert not rig.projector.bitmap.any()
    n = cal.normal_w
    assert abs(np.linalg.norm(n) - 1) < 1e-9 and cal.plane_w[3] > 0
    # the calibration's table frame: origin on the optical axis and on the plane,
    # z = the normal, x the Kinect's x projected onto the plane, y away from the camera
    T = cal.T_w_table
    assert abs(T[0, 3]) < 1e-12 and abs(T[1, 3]) < 1e-12
    assert abs(cal.height_above_table(T[:3, 3])) < 1e-9
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    assert np.allclose(T[:3, 2], n) and np.allclose(T[:3, 0], x / np.linalg.norm(x))
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    assert T[:3, 1] @ np.array([0.0, 0.0, 1.0]) > 0  # y: away from the camera
    # heights: 10 cm above the table in the calibration's table frame
    X = cal.table_to_w(np.array([[0.05, 0.02, 0.10]]))
    assert abs(cal.height_above_table(X)[0] - 0.10) < 1e-9
    # a table point, projected with the calibration, lands where the truth says
    T_w_table = inv_T(rig.truth.T_table_w())
    P_table = np.array([[0.1, 0.05, 0.0], [-0.2, -0.1, 0.0], [0.0, 0.12, 0.0]])
    X_w = transform_points(T_w_table, P_table)
    q_true = _project(rig, inv_T(rig.truth.T_table_p()) @ rig.truth.T_table_w(), X_w)
    assert np.abs(cal.project_to_projector(X_w) - q_true).max() < 3.0  # projector px
    # the ray of a Kinect pixel meets the table where the truth's does
    uv = np.array([[320.0, 300.0], [100.0, 400.0]])
    hits = cal.intersect_table(uv)
    assert np.abs(transform_points(rig.truth.T_table_w(), hits)[:, 2]).max() < 0.003


def _project(rig, T_p_w, X_w):
    K = rig.projector.intrinsics
    P = transform_points(T_p_w, X_w)
    return np.column_stack([K.fx * P[:, 0] / P[:, 2] + K.cx, K.fy * P[:, 1] / P[:, 2] + K.cy])


def test_json_round_trip(calibrated, tmp_path):
    _, cal, _ = calibrated
    path = tmp_path / "cal" / "calibration.json"
    cal.save(path)
    back = Calibration.load(path)
    assert back.kinect == cal.kinect and back.projector == cal.projector
    for name in ("kinect_dist", "projector_dist", "T_p_w", "plane_w", "T_w_table"):
        assert np.array_equal(getattr(back, name), getattr(cal, name)), name
    assert back.rms_kinect_px == cal.rms_kinect_px
    assert back.rms_projector_px == cal.rms_projector_px
    assert back.to_dict() == cal.to_dict()
    assert json.loads(path.read_text())["format"] == "camproj-calibration"


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda d: d.pop("T_p_w"), "T_p_w"),
        (lambda d: d.pop("plane_w"), "plane_w"),
        (lambda d: d["kinect"].pop("fx"), "kinect.fx"),
        (lambda d: d["projector"].__setitem__("width", "1280"), "projector.width"),
        (lambda d: d.__setitem__("kinect_dist", [0, 0, 0]), "kinect_dist"),
        (lambda d: d["T_w_table"].__setitem__(0, [2.0, 0.0, 0.0, 0.0]), "T_w_table"),
        (lambda d: d.__setitem__("plane_w", [0.0, 0.0, 2.0, 0.5]), "plane_w"),
        (lambda d: d.__setitem__("rms_projector_px", None), "rms_projector_px"),
        (lambda d: d.__setitem__("extra", 1), "extra"),
    ],
)
def test_malformed_file_names_the_field(calibrated, tmp_path, change, field):
    _, cal, _ = calibrated
    d = json.loads(json.dumps(cal.to_dict()))
    change(d)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d))
    with pytest.raises(InputError) as e:
        Calibration.load(path)
    assert e.value.field == field and e.value.source == str(path)
    assert field in str(e.value)


def test_unreadable_files(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        Calibration.load(path)
    with pytest.raises(InputError, match="cannot read"):
        Calibration.load(tmp_path / "missing.json")
    path.write_text("[1, 2]")
    with pytest.raises(InputError, match="expected a JSON object"):
        Calibration.load(path)


def test_plane_from_points_is_the_null_space():
    rng = np.random.default_rng(3)
    n = np.array([0.1, -0.8, -0.5])
    n /= np.linalg.norm(n)
    d = 0.7
    a = np.cross(n, [1.0, 0, 0])
    b = np.cross(n, a)
    P = -d * n + rng.uniform(-0.3, 0.3, (50, 1)) * a + rng.uniform(-0.3, 0.3, (50, 1)) * b
    pi = plane_from_points(P)
    assert np.allclose(pi, np.r_[-n, d] if d < 0 else np.r_[n, d], atol=1e-9)
    T = table_frame(pi)
    assert np.allclose(T[:3, 2], pi[:3]) and abs(T[:3, 3] @ pi[:3] + pi[3]) < 1e-12


def test_board_target_geometry_and_its_corners_are_found():
    rig = SimRig(parse_scene(EMPTY))
    try:
        board = BoardTarget(rig)
        assert board.model.squares == (9, 7) and board.model.square_m == 0.05
        assert np.allclose(board.size_m, (0.5, 0.4))
        # held 0.6 m in front of the Kinect (3 cm above its axis, clear of the table),
        # the printed face toward it: the print's top-left square black, its depth
        # right, and every one of its 48 corners found, each where the true camera
        # (lens included) sees it. Turned 15 deg about its normal: the renderer does not
        # antialias, so an edge along the pixel grid is a step at a whole pixel and its
        # corners are off by up to half a pixel whatever finds them
        T_table_w = rig.truth.T_table_w()
        T_kb = np.eye(4)
        c, s15 = np.cos(np.radians(15)), np.sin(np.radians(15))
        turn = np.array([[c, -s15, 0], [s15, c, 0], [0, 0, 1.0]])
        T_kb[:3, :3] = np.diag([1.0, -1.0, -1.0]) @ turn  # board z toward the camera
        T_kb[:3, 3] = [0.0, -0.03, 0.6]
        board.set_pose(T_table_w @ T_kb)
        rig.projector.blank()
        frame = rig.kinect.capture()
        K = rig.kinect.intrinsics
        dist = rig.truth.kinect_distortion()
        s = board.model.square_m
        cw, ch = board.model.size_m
        Xk = transform_points(T_kb, np.array([[-cw / 2 + s / 2, ch / 2 - s / 2, 0.0]]))
        uv, _ = cv2.projectPoints(Xk, np.zeros(3), np.zeros(3), K.K, dist)
        u, v = np.round(uv.reshape(2)).astype(int)
        assert frame.rgb[v, u].mean() < 60
        assert abs(frame.depth_m[v, u] - 0.6) < 0.01
        found = find_charuco(cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY), board.model)
        assert found is not None
        obj, px = found
        assert len(obj) == 48
        # the found corners' board points, in the target's frame, seen by the true camera
        Xb = np.column_stack([obj[:, 0] - cw / 2, ch / 2 - obj[:, 1], -obj[:, 2]])
        true_px, _ = cv2.projectPoints(
            transform_points(T_kb, Xb), np.zeros(3), np.zeros(3), K.K, dist
        )
        err = np.linalg.norm(px - true_px.reshape(-1, 2), axis=1)
        assert np.sqrt(np.mean(err**2)) < 0.3 and err.max() < 1.0, err
        # pushed past the image's left border: the corners next to it have lost the
        # marker on their left (it spans 0.2-0.8 of a square out from the corner) and
        # are kept by the one marker still seen (issue 13), as exact as the others
        s_px = K.fx * s / 0.6
        T_kb[0, 3] = (40.0 - K.cx) / K.fx * 0.6
        board.set_pose(T_table_w @ T_kb)
        frame = rig.kinect.capture()
        obj, px = find_charuco(cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY), board.model)
        assert px[:, 0].min() < 0.5 * s_px, (px[:, 0].min(), s_px)
        Xb = np.column_stack([obj[:, 0] - cw / 2, ch / 2 - obj[:, 1], -obj[:, 2]])
        true_px, _ = cv2.projectPoints(
            transform_points(T_kb, Xb), np.zeros(3), np.zeros(3), K.K, dist
        )
        err = np.linalg.norm(px - true_px.reshape(-1, 2), axis=1)
        assert np.sqrt(np.mean(err**2)) < 0.3 and err.max() < 1.0, err
        board.park()
        assert (rig.kinect.capture().depth_m[200:280, 280:360] > 0.75).all()
        board.remove()
    finally:
        rig.close()


def test_projector_blocked():
    scene = dict(EMPTY, lighting={"projector_irradiance": 1e-4})
    with SimRig(parse_scene(scene)) as rig:
        with pytest.raises(CalibrationError) as e:
            calibrate_sim(rig, views=6, seed=0)
        assert e.value.reason == "projector blocked"
        assert not rig.projector.bitmap.any()


def test_scene_too_dark():
    scene = dict(EMPTY, lighting={"room_gain": 1e-4})
    with SimRig(parse_scene(scene)) as rig:
        with pytest.raises(CalibrationError) as e:
            calibrate_sim(rig, views=6, seed=0)
        assert e.value.reason == "scene too dark"


def test_projector_blocked_by_a_board_in_front_of_its_lens():
    with SimRig(parse_scene(EMPTY)) as rig:
        blocker = BoardTarget(rig)
        T_tp = rig.truth.T_table_p()
        T_pb = np.eye(4)
        T_pb[:3, 3] = [0.0, 0.0, 0.08]  # 8 cm in front of the lens, facing it
        blocker.set_pose(T_tp @ T_pb)
        with pytest.raises(CalibrationError) as e:
            calibrate_sim(rig, views=6, seed=0)
        assert e.value.reason == "projector blocked"


def test_something_on_the_table_is_reported():
    box = {"shape": "box", "size": [0.04, 0.04, 0.04], "xy": [0.05, 0.0]}
    with SimRig(parse_scene({"name": "one-box", "objects": [box]})) as rig:
        with pytest.raises(CalibrationError) as e:
            calibrate_sim(rig, views=4, seed=0)
        assert e.value.reason == "board off the table"


class _AbsentPerson:
    """A presenter who never brings the board."""

    model = BoardModel()

    def show_front(self, index, count):
        pass

    def show_toward(self, index, target_px):
        pass

    def show_back(self, index, count, box_px):
        pass

    def take_away(self):
        pass


def test_no_board_shown():
    with SimRig(parse_scene(EMPTY)) as rig:
        assert isinstance(_AbsentPerson(), BoardPresenter)
        with pytest.raises(CalibrationError) as e:
            calibrate(rig, _AbsentPerson(), views=3)
        assert e.value.reason == "board not found"


def test_board_model_refuses_a_board_it_cannot_print():
    with pytest.raises(ValueError, match="BoardModel.squares"):
        BoardModel(squares=(2, 7))
    with pytest.raises(ValueError, match="BoardModel.square_m"):
        BoardModel(square_m=0.0)
    with pytest.raises(ValueError, match="BoardModel.dictionary"):
        BoardModel(dictionary="DICT_NONE")
    with pytest.raises(ValueError, match="fewer than the 55 markers"):
        BoardModel(squares=(11, 10), dictionary="DICT_4X4_50")
    # the print: every square's cells one colour outside its marker, markers 6 cells
    m = BoardModel()
    img = m.pattern()
    assert img.shape == (70, 90) and set(np.unique(img)) == {0, 255}
    assert (img[:10, :10] == 0).all()  # the top-left square is black
    assert (img[:10, 10:12] == 255).all() and (img[12:18, 12] == 0).all()  # marker border
    assert len(m.object_points()) == 48


def test_uncovered_cells_are_the_empty_ones_farthest_first():
    from camproj.calib.procedure import cell_centre_px, uncovered_cells

    grid = (8, 6)
    # one pixel in each cell but two opposite corners, split over two views
    px = [cell_centre_px((c, r), 640, 480, grid) for r in range(6) for c in range(8)]
    px = [p for p in px if p not in ((40.0, 40.0), (600.0, 440.0))]
    views = [np.array(px[:20], np.float32).reshape(-1, 1, 2), np.array(px[20:])]
    assert uncovered_cells(views, 640, 480, grid) == [(0, 0), (7, 5)]
    # the image's border pixels fall in the border cells, not past them
    edge = np.array([[0.0, 0.0], [639.0, 479.0], [639.99, 0.0]])
    assert uncovered_cells(views + [edge], 640, 480, grid) == []
    # a centre view leaves the 4 image-corner cells first, then the rest by distance
    left = uncovered_cells([np.array([[320.0, 240.0]])], 640, 480, grid)
    assert len(left) == 47
    assert set(left[:4]) == {(0, 0), (7, 0), (0, 5), (7, 5)}
    d = [np.hypot(*(np.subtract(cell_centre_px(c, 640, 480, grid), (320, 240)))) for c in left]
    assert d == sorted(d, reverse=True)
