"""``gesturebot bench camera``: the webcam path, measured.

1. Geometry, where the truth is known (pipelines/evaluation/camera_views.py): hands of the
   kinematic model 0.5 m in front of a 640x480, 60 deg pinhole camera, 2 px noise on the image
   landmarks, 5 mm per coordinate on the world landmarks; palm position and pointing-ray direction
   error of the PnP fit (and of a translation-only fit, for comparison), with the world landmarks
   aligned with the camera and turned 12 deg against it (as MediaPipe's are on real footage).
   Where the ray error comes from: the same hands with only one of the two noises.
   Raised fists and thumbs up seen from the little finger's side (pose ``fist_raised``): classes
   with and without folding a thumb hidden behind its fist.
2. Real footage (../shared/data/mediapipe_samples, skipped when absent): shown static gestures
   recognised per labelled segment (pipelines/evaluation/camera_footage.py), frames per second as
   fast as possible, tracker and classifier time per frame; and MediaPipe's own landmarks of the
   footage (mediapipe_landmarks.csv) through the geometry and the classifier, hidden thumb folded
   or not.
3. A never-ending source (an MJPEG stream on loopback: the open-palm sample looped at 25 fps, or
   generated frames without it): time to the first hand frame, frames tracked per second, frames
   skipped, capture-to-hand-frame latency, time to stop.

Everything runs pinned to one CPU core (``--cores`` to change) so the fps figures are one core's.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from pipelines.bench._report import emit, table

WIDTH, HEIGHT, FOV = 640, 480, 60.0


def geometry(n: int) -> tuple[list, dict]:
    from pipelines.evaluation.camera_views import errors, make_views
    from services.hand_source.camera_geometry import Intrinsics

    K = Intrinsics.from_fov(WIDTH, HEIGHT, FOV)
    rows, result = [], {}
    for pose in ("pointing", "shown"):
        for tilt in (0.0, 12.0):
            views = make_views(n, K, WIDTH, HEIGHT, world_tilt_deg=tilt, pose=pose, seed=1)
            for rotate in (True, False):
                e = errors(views, K, rotate=rotate)
                fit = "PnP (R, t)" if rotate else "translation only"
                palm, ray = e["palm_m"] * 100, e["ray_deg"]
                rows.append((pose, tilt, fit, float(np.median(palm)), float(np.mean(palm)),
                             float(np.percentile(palm, 90)), float(np.median(ray)), float(np.mean(ray)),
                             float(np.percentile(ray, 90))))
                if rotate:
                    result[f"{pose}_tilt{int(tilt)}"] = {"palm_cm_mean": float(np.mean(palm)),
                                                         "palm_cm_median": float(np.median(palm)),
                                                         "ray_deg_mean": float(np.mean(ray)),
                                                         "ray_deg_median": float(np.median(ray))}
    return rows, result


def noise_sources(n: int) -> tuple[list, dict]:
    from pipelines.evaluation.camera_views import errors, make_views
    from services.hand_source.camera_geometry import Intrinsics

    K = Intrinsics.from_fov(WIDTH, HEIGHT, FOV)
    rows, result = [], {}
    for pose in ("pointing", "shown"):
        for px, world_mm in ((2.0, 5.0), (2.0, 0.0), (0.0, 5.0), (2.0, 2.5)):
            views = make_views(n, K, WIDTH, HEIGHT, px_noise=px, world_noise_m=world_mm / 1000, world_tilt_deg=12.0,
                               pose=pose, seed=1)
            ray = errors(views, K)["ray_deg"]
            rows.append((pose, px, world_mm, float(np.median(ray)), float(np.mean(ray)), float(np.percentile(ray, 90))))
            result[f"{pose}_px{px:g}_world{world_mm:g}mm_ray_deg_mean"] = float(np.mean(ray))
    return rows, result


def raised_fists(n: int) -> tuple[list, dict]:
    from pipelines.evaluation.camera_views import classified, make_views
    from services.hand_source.camera_geometry import Intrinsics

    K = Intrinsics.from_fov(WIDTH, HEIGHT, FOV)
    views = make_views(n, K, WIDTH, HEIGHT, world_tilt_deg=12.0, pose="fist_raised", seed=1)
    truth = np.array(views.gestures)
    rows, result = [], {}
    for folded in (False, True):
        labels = classified(views, K, fold_hidden_thumb=folded)
        for gesture in ("grab", "thumbsup"):
            rate = float(np.mean(labels[truth == gesture] == gesture))
            rows.append(("folded" if folded else "as MediaPipe gives it", gesture, int(np.sum(truth == gesture)), rate))
            result[f"{gesture}_{'folded' if folded else 'kept'}"] = rate
    return rows, result


def footage_landmarks() -> tuple[list, dict]:
    from pipelines.evaluation.camera_footage import SAMPLES, landmark_rows_recognised

    csv_path = SAMPLES / "mediapipe_landmarks.csv"
    if not csv_path.is_file():
        return [], {}
    rows, result = [], {}
    for folded in (False, True):
        for key, (hits, n) in landmark_rows_recognised(csv_path, fold_hidden_thumb=folded).items():
            rows.append(("folded" if folded else "as MediaPipe gives it", key, n, hits, hits / n))
            result[f"{key}:{'folded' if folded else 'kept'}"] = hits / n
    return rows, result


def footage() -> tuple[list, list, dict]:
    from pipelines.evaluation.camera_footage import SAMPLES, SEGMENTS, run_footage

    if not SAMPLES.is_dir():
        return [], [], {}
    seg_rows, speed_rows, result = [], [], {}
    for video in SEGMENTS:
        run = run_footage(video)
        for seg in run.segments():
            seg_rows.append((video, seg["frames"], seg["gesture"], seg["kind"], seg["n"], seg["with_hand"],
                             seg["recognised"], seg["rate"]))
            result[f"{video}:{seg['frames']}:{seg['gesture']}"] = seg["rate"]
        speed_rows.append((video, run.frames, run.fps, run.cpu_ms, 1000.0 / run.cpu_ms, run.track_ms, run.classify_ms))
        result[f"{video}:fps"] = run.fps
        result[f"{video}:cpu_ms"] = run.cpu_ms
        result[f"{video}:track_ms"] = run.track_ms
    return seg_rows, speed_rows, result


def endless(seconds: float) -> dict:
    from pipelines.engines.catalog import make_node
    from pipelines.evaluation.camera_footage import SAMPLES
    from pipelines.evaluation.mjpeg_stream import MjpegStream

    video = SAMPLES / "hand_landmarker_test_video.mp4"
    with MjpegStream(str(video) if video.is_file() else None, fps=25.0, width=640, height=360) as stream:
        t0 = time.time()
        src = make_node("hand_source", {"source": "camera", "path": stream.url})
        built = time.time()
        first, latencies, frames, with_hands = None, [], 0, 0
        while time.time() - built < seconds:
            now = time.time()
            for topic, msg in src.tick(now):
                if topic != "hand/frame":
                    continue
                first = time.time() - t0 if first is None else first
                frames += 1
                with_hands += bool(msg.hands)
                latencies.append(now - msg.stamp)          # wall clock: stamps are capture times
            time.sleep(0.002)
        status = src.service_status()
        s0 = time.time()
        src.close()
        stop_s = time.time() - s0
    lat = np.array(latencies) * 1000 if latencies else np.array([np.nan])
    return {"source": "sample video looped" if video.is_file() else "generated frames",
            "first_frame_s": first, "open_s": built - t0, "frames": frames, "with_hands": with_hands,
            "fps": frames / seconds, "skipped": status["skipped"], "read": status["frames"],
            "latency_ms_median": float(np.median(lat)), "latency_ms_p90": float(np.percentile(lat, 90)),
            "stop_s": stop_s}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gesturebot bench camera")
    p.add_argument("--hands", type=int, default=600, help="synthetic hands per condition")
    p.add_argument("--seconds", type=float, default=8.0, help="how long the never-ending stream runs")
    p.add_argument("--cores", default="0", help="CPU cores to pin to (comma-separated)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    os.sched_setaffinity(0, {int(c) for c in args.cores.split(",")})
    rows, result = geometry(args.hands)
    text = [table(("pose", "world tilt deg", "fit", "palm cm median", "mean", "p90", "ray deg median", "mean", "p90"),
                  rows, title=f"Hands 0.5 m from a {WIDTH}x{HEIGHT} {FOV:.0f} deg pinhole, 2 px / 5 mm noise, "
                              f"{args.hands} hands per row (targets: ray <= 5 deg, palm <= 3 cm)")]
    noise_rows, noise = noise_sources(args.hands)
    text.append(table(("pose", "image px", "world mm", "ray deg median", "mean", "p90"), noise_rows,
                      title="The pointing ray with one noise at a time (world shape turned 12 deg): the error of "
                            "a hand shown fingers up is the world landmarks' depth noise on the index"))
    fist_rows, fists = raised_fists(args.hands)
    text.append(table(("hidden thumb", "shown", "n", "recognised"), fist_rows,
                      title=f"Raised fists and thumbs up, the little finger's side to the camera, 0.5 m, "
                            f"2 px / 5 mm noise, {args.hands} hands"))
    csv_rows, csv_seen = footage_landmarks()
    if csv_rows:
        text.append(table(("hidden thumb", "video:frames:shown", "n", "recognised", "rate"), csv_rows,
                          title="MediaPipe's landmarks of the sample footage (mediapipe_landmarks.csv) through "
                                "the camera geometry and the static model"))
    seg_rows, speed_rows, seen = footage()
    if seg_rows:
        text.append(table(("video", "frames", "gesture", "kind", "n", "with hand", "recognised", "rate"), seg_rows,
                          title="Real footage (mediapipe_samples): top class per frame (target: >= 95 % of held frames)"))
        text.append(table(("video", "frames", "fps", "CPU ms/frame", "fps of a free core", "tracker ms",
                           "classifier ms"), speed_rows,
                          title=f"As fast as possible on core(s) {args.cores} (target: >= 25 fps; wall-clock "
                                f"figures shrink with the machine's load, CPU time much less)"))
    else:
        text.append("Real footage: ../shared/data/mediapipe_samples not present, skipped")
    live = endless(args.seconds)
    text.append(table(("source", "first frame s", "frames/s", "read", "skipped", "latency ms median", "p90",
                       "stop s"),
                      [(live["source"], live["first_frame_s"], live["fps"], live["read"], live["skipped"],
                        live["latency_ms_median"], live["latency_ms_p90"], live["stop_s"])],
                      title=f"Never-ending MJPEG stream at 25 fps, {args.seconds:.0f} s (target: first frame < 1 s)"))
    emit({"geometry": result, "noise_sources": noise, "raised_fists": fists, "footage_landmarks": csv_seen, "footage": seen, "endless": live, "cores": args.cores}, args.json, "\n\n".join(text))
    return 0
