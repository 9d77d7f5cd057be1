"""The camera source (issue 14): hands in metres where the truth is known, its settings, real
footage, and a never-ending stream that publishes, reports its loss and stops cleanly."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from pipelines.engines.catalog import make_node
from pipelines.evaluation.camera_views import errors, make_views
from runtime.codec import decode
from runtime.config import ConfigError
from runtime.service import load_service_config
from schemas import CameraImage, HandFrame
from services.hand_source.camera import _unmirrored
from services.hand_source.camera_geometry import Intrinsics
from services.hand_source.mediapipe_source import Detection
from services.hand_source.node import DEFAULT_CAMERA, HandSourceConfig

ROOT = Path(__file__).resolve().parent.parent
K = Intrinsics.from_fov(640, 480, 60.0)


# ----------------------------------------------------------------------------- geometry

def test_noise_free_landmarks_give_the_hand_exactly():
    views = make_views(30, K, 640, 480, px_noise=0.0, world_noise_m=0.0, seed=3)
    e = errors(views, K)
    assert e["palm_m"].max() < 1e-6 and e["ray_deg"].max() < 1e-3


@pytest.mark.parametrize("pose", ["pointing", "shown"])
def test_palm_and_pointing_ray_within_the_targets_at_half_a_metre(pose):
    """2 px on the image landmarks, 5 mm per coordinate on the world landmarks, the world shape
    turned 12 deg against the camera as MediaPipe's is: palm <= 3 cm, ray <= 5 deg (median)."""
    views = make_views(200, K, 640, 480, world_tilt_deg=12.0, pose=pose, seed=5)
    e = errors(views, K)
    assert np.mean(e["palm_m"]) <= 0.03
    assert np.median(e["ray_deg"]) <= 5.0
    if pose == "pointing":
        assert np.mean(e["ray_deg"]) <= 5.0


def test_with_exact_world_landmarks_a_shown_hand_ray_is_as_good_as_the_image():
    """The ray of a hand held fingers up errs by the world landmarks' depth noise, not the fit: with
    2 px on the image landmarks alone it is within 2.5 deg (mean), turned world shape and all."""
    views = make_views(200, K, 640, 480, world_noise_m=0.0, world_tilt_deg=12.0, pose="shown", seed=5)
    assert np.mean(errors(views, K)["ray_deg"]) <= 2.5


def test_a_world_shape_turned_against_the_camera_needs_the_rotation_fit():
    views = make_views(200, K, 640, 480, world_tilt_deg=12.0, pose="shown", seed=6)
    assert np.mean(errors(views, K, rotate=True)["ray_deg"]) < 0.8 * np.mean(errors(views, K, rotate=False)["ray_deg"])


def fist_landmarks(thumb_depth_behind: float, thumb_straight: bool = True) -> np.ndarray:
    """21 optical-frame landmarks of a fist 0.5 m away seen from the thumb side, hand size 9 cm:
    the thumb's tip on the image ray of the index PIP, ``thumb_depth_behind`` m behind it."""
    P = np.tile([0.0, 0.0, 0.5], (21, 1))
    P[0] = [0.0, 0.05, 0.5]                                   # wrist below
    P[9] = [0.0, -0.04, 0.5]                                  # middle knuckle above
    P[6] = [0.01, -0.05, 0.48]                                # index PIP, the front of the fist
    P[2] = [0.005, 0.01, 0.5]                                 # thumb MCP
    P[4] = P[6] * (P[6, 2] + thumb_depth_behind) / P[6, 2]    # the tip on the PIP's ray
    P[3] = (P[2] + P[4]) / 2 + ([0.0, 0.0, 0.0] if thumb_straight else [0.03, 0.0, 0.0])
    return P


def test_a_thumb_hidden_behind_a_fist_is_laid_on_its_fingers():
    """MediaPipe gives a fist seen from the side a thumb pointing away from the camera, its tip
    on the fingers in the image and 5-10 cm behind them: the tip is brought onto the fingers, on
    its own image ray; a thumb near them in depth, or a folded one, keeps its landmarks."""
    from services.hand_source.camera_geometry import rest_hidden_thumb

    P = fist_landmarks(0.07)
    out = rest_hidden_thumb(P)
    assert out[4, 2] == pytest.approx(P[6, 2])                         # on the fingers' front
    assert np.allclose(out[4, :2] / out[4, 2], P[4, :2] / P[4, 2])     # where the image shows it
    assert np.allclose(out[3, :2] / out[3, 2], P[3, :2] / P[3, 2])     # the IP joint on its ray too,
    assert min(P[2, 2], out[4, 2]) <= out[3, 2] <= max(P[2, 2], out[4, 2])   # between MCP and tip
    assert np.array_equal(out[:3], P[:3]) and np.array_equal(out[5:], P[5:])
    for kept in (fist_landmarks(0.015), fist_landmarks(0.07, thumb_straight=False)):
        assert np.array_equal(rest_hidden_thumb(kept), kept)


def test_a_raised_fist_seen_from_its_little_finger_side_stays_a_fist():
    """Rendered fists raised fingers up, the thumb side to the user (the sample footage's view),
    through the camera geometry and the shipped static model."""
    from pipelines.evaluation.camera_views import classified

    views = make_views(120, K, 640, 480, world_tilt_deg=12.0, pose="fist_raised", seed=7)
    fists = np.array(views.gestures) == "grab"
    assert fists.sum() > 30 and np.mean(classified(views, K)[fists] == "grab") >= 0.95


def test_intrinsics_from_the_field_of_view():
    k = Intrinsics.from_fov(640, 480, 90.0)
    assert (k.fx, k.cx, k.cy) == pytest.approx((320.0, 320.0, 240.0))
    with pytest.raises(ValueError, match="field of view"):
        Intrinsics.from_fov(640, 480, 200.0)


def test_a_mirrored_image_is_seen_as_the_camera_saw_it():
    det = Detection(label="Left", image=np.array([[10.0, 5.0]] * 21), world=np.array([[0.01, 0.02, 0.03]] * 21),
                    score=0.9)
    side, uv, world = _unmirrored(det, 640)
    assert side == "right" and uv[0].tolist() == [630.0, 5.0] and world[0].tolist() == [-0.01, 0.02, 0.03]


# ----------------------------------------------------------------------------- settings

def settings(*pairs: str) -> HandSourceConfig:
    return load_service_config(HandSourceConfig, None, list(pairs), "hand_source")


def test_camera_targets_from_the_command_line():
    assert settings("source=camera", "path=0").camera_settings().target == 0          # a webcam index
    assert settings("source=camera", "device=2").camera_settings().target == 2
    assert settings("source=camera").camera_settings().target == 0                    # the first webcam
    assert settings("source=camera", "path=rtsp://cam/1").camera_settings().target == "rtsp://cam/1"
    assert settings("source=camera").sensor_pose() == DEFAULT_CAMERA


@pytest.mark.parametrize("pairs, message", [
    (["source=camera", "device=0", "path=a.mp4"], "not both"),
    (["source=camera", "hfov_deg=5"], "hfov_deg"),
    (["source=camera", "max_hands=9"], "max_hands"),
    (["source=camera", "search_every=0"], "search_every"),
    (["source=mediapipe", "path=0"], "needs path"),
])
def test_bad_camera_settings_are_refused(pairs, message):
    with pytest.raises(ConfigError, match=message):
        settings(*pairs)


def test_a_missing_video_is_refused_before_anything_starts(tmp_path):
    with pytest.raises(ValueError, match="no video file"):
        make_node("hand_source", {"source": "camera", "path": str(tmp_path / "none.mp4")})


def test_the_mediapipe_source_reads_landmark_csvs_only(tmp_path):
    with pytest.raises(ValueError, match="source=camera"):
        make_node("hand_source", {"source": "mediapipe", "path": str(tmp_path / "clip.mp4")})


# ----------------------------------------------------------------------------- real footage

@pytest.mark.shared_data
@pytest.mark.parametrize("video", ["hand_landmarker_test_video.mp4",
                                   pytest.param("gesture_recognizer_test_video.mp4", marks=pytest.mark.slow)])
def test_held_gestures_on_real_footage_are_recognised(shared_data, video):
    from pipelines.evaluation.camera_footage import run_footage

    run = run_footage(video, shared_data / "mediapipe_samples")
    assert run.frames in (195, 202)                          # every frame, none skipped
    for seg in run.segments():
        if seg["kind"] == "held":
            assert seg["rate"] >= 0.95, seg


@pytest.mark.shared_data
def test_the_raised_fist_of_the_sample_footage_is_no_longer_a_thumbs_up(shared_data):
    """MediaPipe's own landmarks of the sample videos (mediapipe_landmarks.csv), through the camera
    geometry and the static model: folding the hidden thumb turns most of the raised fist (frames
    24-51, 7 of 28 recognised without it; 27 with it) into a fist and changes nothing where the thumbs up and
    the open palm are held."""
    from pipelines.evaluation.camera_footage import landmark_rows_recognised

    csv_path = shared_data / "mediapipe_samples" / "mediapipe_landmarks.csv"
    before = landmark_rows_recognised(csv_path, fold_hidden_thumb=False)
    after = landmark_rows_recognised(csv_path, fold_hidden_thumb=True)
    fist = "gesture_recognizer_test_video.mp4:24-51:grab"
    assert before[fist][0] <= 8 and after[fist][0] >= 25
    for held in ("gesture_recognizer_test_video.mp4:64-194:thumbsup", "hand_landmarker_test_video.mp4:40-201:five"):
        assert after[held] == before[held] and after[held][0] == after[held][1]


@pytest.mark.shared_data
def test_a_second_hand_is_found_within_search_every_frames_and_let_go(shared_data):
    """Real MediaPipe on the sample still: one hand tracked alone (no palm detection per frame),
    its mirror image added beside it is found at the next search, and when it goes the one-hand
    tracker takes over again."""
    import cv2

    from services.hand_source.mediapipe_source import LandmarkDetector

    image = cv2.cvtColor(cv2.imread(str(shared_data / "mediapipe_samples" / "hand_landmarker_test_image.jpg")),
                         cv2.COLOR_BGR2RGB)
    one, both = np.concatenate([image, np.zeros_like(image)], 1), np.concatenate([image, image[:, ::-1]], 1)
    detector = LandmarkDetector(max_hands=2, search_every=5)
    try:
        frames = [one] * 6 + [both] * 8 + [one] * 3
        seen = [len(detector.detect(frame, 40 * i)) for i, frame in enumerate(frames)]
    finally:
        detector.close()
    found = seen.index(2)
    assert seen[:6] == [1] * 6 and 6 <= found <= 6 + 5 and seen[found:14] == [2] * (14 - found)
    assert seen[14:] == [1] * 3


# ----------------------------------------------------------------------------- a never-ending stream

def test_a_never_ending_stream_publishes_reports_its_loss_and_the_service_stops(bus_config):
    """An MJPEG stream on loopback (generated frames: no hands) through the service on the bus:
    hand frames with increasing capture stamps and seq, camera images; the stream stopping is a
    lost camera (exit 1, said in the log); a SIGTERM before that stops it with exit 0."""
    from pipelines.evaluation.mjpeg_stream import MjpegStream
    from runtime.bus import Bus

    env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port), PYTHONPATH=str(ROOT))
    got: dict[str, list] = {"hand/frame": [], "camera/image": []}
    enough = threading.Event()

    def on(topic: str, payload: bytes) -> None:
        got[topic].append(decode(payload, {"hand/frame": HandFrame, "camera/image": CameraImage}[topic]))
        if len(got["hand/frame"]) >= 10 and got["camera/image"]:
            enough.set()

    def start(url: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", "pipelines.cli", "service", "hand_source", "--clock", "wall",
                                 "--set", "source=camera", "--set", f"path={url}"],
                                env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

    with Bus(bus_config) as bus, MjpegStream(fps=30.0) as stream:
        for topic in got:
            bus.subscribe_topic(topic, on)
        proc = start(stream.url)
        try:
            assert enough.wait(60), f"hand frames: {len(got['hand/frame'])}, images: {len(got['camera/image'])}"
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 0, err[-2000:]
        frames = got["hand/frame"]
        assert all(f.source == "camera" and not f.hands for f in frames)
        assert all(b.stamp > a.stamp and b.seq > a.seq for a, b in zip(frames, frames[1:]))
        image = got["camera/image"][0]
        assert image.data[:2] == b"\xff\xd8" and (image.width, image.height) == (320, 240)

        enough.clear()
        got["hand/frame"].clear()
        proc = start(stream.url)
        try:
            assert enough.wait(60)
            stream.stop()                                    # the camera goes away
            _, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 1 and "camera lost" in err, err[-2000:]


# ----------------------------------------------------------------------------- calibration

def test_touched_points_place_the_camera_in_the_world():
    from runtime.geometry import quat_to_matrix
    from services.hand_source.camera_calibration import pose_settings, rigid_fit

    R = quat_to_matrix(DEFAULT_CAMERA.orientation)
    t = np.array(DEFAULT_CAMERA.position)
    world = np.array([[0.3, -0.3, 0.0], [0.3, 0.3, 0.0], [0.8, 0.0, 0.0], [0.6, 0.2, 0.1]])
    camera = (world - t) @ R                                  # the same points seen from the camera
    noisy = camera + np.random.default_rng(0).normal(0, 0.003, camera.shape)
    R_fit, t_fit, rms = rigid_fit(noisy, world)
    assert np.degrees(np.arccos((np.trace(R_fit.T @ R) - 1) / 2)) < 2.0 and np.linalg.norm(t_fit - t) < 0.02
    assert rms < 0.01
    pose = pose_settings(R_fit, t_fit)
    assert np.allclose(quat_to_matrix(pose["sensor_orientation"]), R_fit, atol=1e-3)
    with pytest.raises(ValueError, match="one line"):
        rigid_fit(camera[:1].repeat(3, 0) + np.outer([0, 1, 2], [0.1, 0, 0]), world[:3])


def test_a_touch_counts_once_the_fingertip_is_still_long_enough():
    from services.hand_source.camera_calibration import StillPoint

    still = StillPoint(hold_s=1.0, radius=0.01)
    moving = [still.add(i / 30, (0.01 * i, 0.0, 0.5)) for i in range(30)]      # sliding 1 cm a frame
    assert all(m is None for m in moving)
    held = [still.add(1 + i / 30, (0.3 + 0.002 * (i % 2), 0.1, 0.5)) for i in range(40)]
    done = [(i, h) for i, h in enumerate(held) if h is not None]
    assert len(done) == 1 and np.allclose(done[0][1], (0.3, 0.1, 0.5), atol=0.003)
    assert done[0][0] >= 29                                   # not before a second of stillness


def test_the_end_of_a_video_is_reported_and_stops_the_source(tmp_path, caplog):
    """A generated 12-frame video (no hands): 12 hand frames stamped at the file's rate, then the
    source says the file ended (log, status) and asks the service to stop with exit code 0."""
    import time

    import cv2

    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (160, 120))
    for k in range(12):
        writer.write(np.full((120, 160, 3), 20 * k, np.uint8))
    writer.release()
    src = make_node("hand_source", {"source": "camera", "path": str(path), "realtime": False, "image_hz": 0})
    frames = []
    try:
        deadline = time.monotonic() + 60
        while src.exit_code is None and time.monotonic() < deadline:
            frames += [m for topic, m in src.tick(time.time()) if topic == "hand/frame"]
            time.sleep(0.002)
        status = src.service_status()
    finally:
        src.close()
    assert src.exit_code == 0 and status["state"] == "ended" and "end of" in status["detail"]
    assert [f.seq for f in frames] == list(range(12)) and not any(f.hands for f in frames)
    gaps = np.diff([f.stamp for f in frames])  # the file's 20 fps (a frame may be re-anchored to the
    assert abs(np.median(gaps) - 0.05) < 1e-3 and np.allclose(gaps, 0.05, atol=5e-3)  # run's clock by ms)
    assert any("end of" in r.getMessage() for r in caplog.records)
