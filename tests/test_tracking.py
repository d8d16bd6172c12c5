"""The camera tracker (``sim track``) on frames rendered from the world of
``sim world --grid 3x3`` (D = 240 mm): positions, ``over``, yaw, velocity, a missing
object, bad input, and the command end to end over Zenoh.

Frames are 400 × 400 px at 2 mm per px on the plates' plane, with Gaussian pixel noise
(σ = 3 of 255); the disk (60 mm across) covers about 700 px.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time

import numpy as np
import pytest

pytest.importorskip("cv2", reason="the tracker needs OpenCV: pip install -e '.[tracker]'")
pytest.importorskip("mujoco", reason="rendered frames need MuJoCo: pip install -e '.[objects]'")

from sim.tracking.calibration import Calibration
from sim.tracking.colour import parse_object
from sim.tracking.publisher import TrackPublisher
from sim.tracking.render import TopCamera, object_colours, render
from sim.tracking.tracker import ArrayGeometry, Tracker
from sim.world.layout import make_layout
from sim.world.physics import WorldSim
from sim.world.tiles import REST
from tilenode.errors import ParamError
from tilenode.runtime.memory import MemoryHub
from tilenode.runtime.transport import Inbox
from tilenode.wire.messages import ObjectPose, decode

pytestmark = pytest.mark.timeout(90)

TOP = 70.0  # plate top at rest (mm)
DISK_Z = TOP + 2.5  # the disk's centre (5 mm thick)
CYL_Z = TOP + 20.0  # the cylinder's centre (40 mm across)
RED = "disk:170,120,60-10,255,255"  # hue wraps through 0
BLUE = "cylinder:105,120,60-130,255,255"
MM_PER_PX = 2.0
CENTRE = (240.0, 240.0)


@pytest.fixture(scope="module")
def world() -> WorldSim:
    lay = make_layout("3x3", 240, 100, ["disk@1,1", "cylinder@0,2"])
    sim = WorldSim(lay)
    sim.reset(np.tile(np.array(REST), (len(sim.ids), 1)))
    sim.settle(0.1)
    return sim


def place(sim: WorldSim, name: str, x: float, y: float, z: float, yaw: float = 0.0) -> None:
    """Put an object at (x, y, z) mm with ``yaw`` rad (kinematically) and update."""
    import mujoco

    qa = sim.model.jnt_qposadr[sim.model.joint(name).id]
    sim.data.qpos[qa:qa + 7] = (x * 1e-3, y * 1e-3, z * 1e-3, math.cos(yaw / 2), 0, 0,
                                math.sin(yaw / 2))
    mujoco.mj_forward(sim.model, sim.data)


def geometry(sim: WorldSim) -> ArrayGeometry:
    lay = sim.layout
    return ArrayGeometry(lay.rows, lay.cols, lay.spacing, lay.edge)


def frame(sim: WorldSim, cam: TopCamera, seed: int = 0) -> np.ndarray:
    return render(sim.model, sim.data, cam, object_colours(sim.model, sim.objects), noise=3.0,
                  rng=np.random.default_rng(seed))


def far_camera() -> tuple[TopCamera, Calibration]:
    """A near-orthographic camera and its scale-and-origin calibration."""
    cam = TopCamera.orthographic(CENTRE, 400, 400, MM_PER_PX, z_ref=DISK_Z)
    cu, cv = cam.principal
    origin = [CENTRE[0] - MM_PER_PX * cu, CENTRE[1] + MM_PER_PX * cv]
    return cam, Calibration.from_dict({"scale": MM_PER_PX, "origin": origin, "z": DISK_Z})


def near_camera() -> tuple[TopCamera, Calibration]:
    """A pinhole 2 m above the plates, calibrated as from four markers on the plates'
    corners (their pixels and known positions) and the camera's position."""
    cam = TopCamera(CENTRE, 2000.0 + TOP, 400, 400, MM_PER_PX, z_ref=TOP)
    marks = [(-100.0, -100.0), (580.0, -100.0), (580.0, 580.0), (-100.0, 580.0)]
    pts = [[*cam.project(x, y, TOP), x, y] for x, y in marks]
    return cam, Calibration.from_dict({"points": pts, "z": TOP,
                                       "camera": [*CENTRE, cam.height]})


# (x, y) mm (off the pixel grid), what it is over
SPOTS = [((240.0, 240.0), ("tile", [[1, 1]])),            # on tile (1, 1)'s centre
         ((361.3, 240.9), ("gap", [[1, 1], [2, 1]])),     # in the gap east of it
         ((213.7, 271.3), ("tile", [[1, 1]])),            # off the centre
         ((120.6, 359.1), ("corner", [[0, 1], [1, 1], [0, 2], [1, 2]]))]


@pytest.mark.parametrize("camera", [far_camera, near_camera], ids=["orthographic", "pinhole"])
def test_positions_within_a_pixel_and_over_as_the_world_says(world, camera) -> None:
    cam, cal = camera()
    tr = Tracker(cal, [parse_object(RED + f"@{DISK_Z}")], geometry(world))
    errors = []
    for (x, y), (kind, tiles) in SPOTS:
        place(world, "disk", x, y, DISK_Z)
        obs = tr.observe(frame(world, cam), 0.0)
        assert not obs.missing, obs.missing
        (pose,) = obs.poses
        errors.append(math.hypot(pose.pos[0] - x, pose.pos[1] - y))
        assert pose.over.kind == kind and pose.over.tiles == tiles, (x, y, pose.over)
        assert pose.pos[2] == pytest.approx(DISK_Z)
        assert pose.quat == [1.0, 0.0, 0.0, 0.0]  # a disk has no axis
    # within half a pixel (1 mm) everywhere
    assert max(errors) < 0.5 * MM_PER_PX, errors
    place(world, "disk", 240.0, 240.0, DISK_Z)


def test_a_cylinder_yaw_from_its_long_axis(world) -> None:
    cam, cal = far_camera()
    tr = Tracker(cal, [parse_object(BLUE + f"@{CYL_Z}")], geometry(world))
    for deg in (0.0, 30.0, -60.0):
        place(world, "cylinder", 10.0, 480.0, CYL_Z, math.radians(deg))
        (pose,) = tr.observe(frame(world, cam), 0.0).poses
        yaw = math.degrees(2 * math.atan2(pose.quat[3], pose.quat[0]))
        assert abs(yaw - deg) < 2.0, (deg, yaw)
        assert math.hypot(pose.pos[0] - 10.0, pose.pos[1] - 480.0) < MM_PER_PX
    place(world, "cylinder", 0.0, 480.0, CYL_Z)


def test_velocity_of_a_moving_object_and_what_is_published(world) -> None:
    cam, cal = near_camera()
    hub = MemoryHub()
    listener, box = hub.transport("listener"), Inbox()
    listener.subscribe("dms/object/*/pose", box.push)
    pub = TrackPublisher(Tracker(cal, [parse_object(RED + f"@{DISK_Z}")], geometry(world)),
                         hub.transport("tracker"), start=100.0)
    v = (150.0, -80.0)  # mm/s
    rate = 30.0
    for k in range(12):
        t = k / rate
        place(world, "disk", 150.0 + v[0] * t, 300.0 + v[1] * t, DISK_Z)
        pub.step(frame(world, cam, seed=k), 100.0 + t)
    poses = [decode(ObjectPose, m.payload) for m in box.drain()]
    assert len(poses) == 12 and all(p.name == "disk" for p in poses)
    assert [p.t for p in poses] == pytest.approx([k / rate for k in range(12)])
    for p in poses[5:]:  # the window (0.15 s) full
        err = math.hypot(p.vel[0] - v[0], p.vel[1] - v[1]) / math.hypot(*v)
        assert err < 0.1, (p.vel, err)
    place(world, "disk", 240.0, 240.0, DISK_Z)


def test_an_object_not_in_the_frame_publishes_nothing_and_says_so(world, caplog) -> None:
    cam, cal = far_camera()
    hub = MemoryHub()
    box = Inbox()
    hub.transport("listener").subscribe("dms/object/*/pose", box.push)
    green = parse_object("ball:50,120,60-70,255,255")  # nothing green on the array
    pub = TrackPublisher(Tracker(cal, [green], geometry(world)), hub.transport("tracker"))
    with caplog.at_level(logging.WARNING, logger="sim.tracking"):
        for k in range(3):
            obs = pub.step(frame(world, cam, seed=k), k / 30)
    assert box.drain() == [] and pub.published == 0
    assert "ball" in obs.missing and "50,120,60-70,255,255" in obs.missing["ball"]
    said = [r.getMessage() for r in caplog.records if "ball" in r.getMessage()]
    assert len(said) == 1 and "nothing published" in said[0]  # once, not every frame


@pytest.mark.parametrize(("text", "named"), [
    ("disk", "NAME:H,S,V-H,S,V"), ("disk:0,0-10,255,255", "NAME:H,S,V-H,S,V"),
    ("disk:0,0,0-180,255,255", "H 0..179"), ("disk:0,200,0-10,100,255", "low S and V"),
    ("disk:0,0,0-10,255,255@x", "NAME:H,S,V-H,S,V")])
def test_bad_hsv_is_one_clear_error(text, named) -> None:
    with pytest.raises(ParamError, match="is not allowed") as e:
        parse_object(text)
    assert named in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize(("data", "named"), [
    ({"points": [[0, 0, 0, 0], [1, 0, 1, 0], [2, 0, 2, 0], [0, 1, 0, 1]]}, "no 3 of them"),
    ({"points": [[0, 0, 0, 0]] * 3}, "4 or more"),
    ({"homography": [[1, 0], [0, 1]]}, "invertible 3x3"),
    ({"scale": -1, "origin": [0, 0]}, "0 < scale <= 100"),
    ({"scale": 1, "origin": [0, "a"]}, "a finite number"),
    ({"camera": [0, 0, 10], "z": 70, "scale": 1}, "z above the plane"),
    ({"size": 3}, '{"points"')])
def test_bad_calibration_is_one_clear_error(data, named) -> None:
    with pytest.raises(ParamError, match="is not allowed") as e:
        Calibration.from_dict(data)
    assert named in str(e.value) and "\n" not in str(e.value)


def test_the_command_line_rejects_bad_flags_in_one_line(tmp_path, capsys) -> None:
    from sim.cli import main

    cal = tmp_path / "cal.json"
    cal.write_text("{not json")
    assert main(["track", "--camera", "0", "--calibration", str(cal), "--object", RED]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sim track: error: calibration=") and "line 1" in err
    cal.write_text(json.dumps({"scale": 2.0}))
    assert main(["track", "--camera", str(tmp_path / "none.mp4"), "--calibration", str(cal),
                 "--object", RED]) == 2
    assert "camera index (0, 1, ...) or a readable video file" in capsys.readouterr().err


def test_sim_track_publishes_a_video_over_zenoh(world, tmp_path) -> None:
    """A recorded video of the disk crossing tile (1, 1) eastwards at 120 mm/s, tracked by
    ``sim track`` into a Zenoh router on loopback."""
    import cv2
    import zenoh

    from sim.cli import main
    from sim.spawn import free_port
    from tilenode.runtime.zconfig import ZenohOptions

    cam, cal = far_camera()
    video = tmp_path / "disk.mp4"
    out = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 30, (cam.width, cam.rows))
    n = 15
    for k in range(n):
        place(world, "disk", 200.0 + 120.0 * k / 30, 240.0, DISK_Z)
        out.write(frame(world, cam, seed=k))
    out.release()
    place(world, "disk", 240.0, 240.0, DISK_Z)
    (tmp_path / "cal.json").write_text(json.dumps(cal.to_dict()))
    ep = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohOptions(mode="router", listen=(ep,), connect=()).to_config())
    got: list[ObjectPose] = []
    lock = threading.Lock()

    def sink(sample) -> None:
        with lock:
            got.append(decode(ObjectPose, bytes(sample.payload)))

    sub = router.declare_subscriber("dms/object/disk/pose", sink)
    try:
        t0 = time.monotonic()
        code = main(["track", "--camera", str(video), "--calibration", str(tmp_path / "cal.json"),
                     "--object", RED + f"@{DISK_Z}", "--rate", "30", "--connect", ep])
        wall = time.monotonic() - t0
        time.sleep(0.3)
    finally:
        sub.undeclare()
        router.close()
    assert code == 0
    assert wall >= (n - 1) / 30  # a file is paced at --rate
    with lock:
        poses = list(got)
    assert len(poses) >= n - 2  # best-effort puts: at most a couple lost at the start
    last = poses[-1]
    assert abs(last.pos[0] - (200.0 + 120.0 * (n - 1) / 30)) < 2 * MM_PER_PX
    assert abs(last.vel[0] - 120.0) < 0.15 * 120.0 and abs(last.vel[1]) < 15.0
