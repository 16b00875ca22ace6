"""Benchmark of the human detector (BlazePose on LiteRT, one thread).

* ``detector_ms``: one 640 x 480 frame of a person (scikit-image's astronaut,
  shifted 4 px a frame) through :class:`~sarw_edge.people.tracker.PersonTracker`:
  landmarks in the region followed from the last frame, the detector every
  0.5 s of frames (15 Hz here); against running BlazePose from scratch on
  every frame (the detector, then the landmarks of each detection: no
  tracking between frames), in the same run. Goal: 15 Hz (66.7 ms) or better.
* ``detector_people_scaling``: time per frame, tracked, with 1, 2 and 4 people
  in the frame (the astronaut at 160 px, side by side, alternately mirrored).

Median of the frames, in CPU time of this process with every library on one
thread (LiteRT ``num_threads=1``, OpenCV and BLAS at 1): the figure one core
gives. One JSON object per line.

Run: .venv/bin/python tools/bench/detector.py
"""

from __future__ import annotations

import json
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402
from skimage import data  # noqa: E402

from sarw_edge.people.blazepose import BlazePose  # noqa: E402
from sarw_edge.people.tracker import PersonTracker  # noqa: E402

FRAMES = 60
FPS = 15.0
U8 = NDArray[np.uint8]


def emit(name: str, value: float, unit: str, **extra: Any) -> None:
    print(json.dumps({"name": name, "value": round(value, 3), "unit": unit, **extra}), flush=True)


def one_person(astronaut: U8, i: int) -> U8:
    frame = np.full((480, 640, 3), 90, np.uint8)
    x0 = 40 + (4 * i) % 80
    frame[:, x0 : x0 + 512] = astronaut[:480, : min(512, 640 - x0)]
    return frame


def row_of(astronaut: U8, n: int, i: int) -> U8:
    """``n`` people, 160 px each, along the bottom of a 640 x 480 frame, drifting 2 px a frame."""
    small = cv2.resize(astronaut, (160, 160), interpolation=cv2.INTER_AREA)
    frame = np.full((480, 640, 3), 90, np.uint8)
    for k in range(n):
        x0 = k * 160 + (2 * i) % 20 - 10 if k else (2 * i) % 20
        x0 = max(0, min(480, x0))
        frame[320:480, x0 : x0 + 160] = small[:, ::-1] if k % 2 else small
    return frame


def _per_frame_ms(frames: list[U8], fn: Callable[[U8, float], int]) -> tuple[float, float]:
    """Median CPU ms per frame and mean people found per frame."""
    times, found = [], []
    for i, f in enumerate(frames):
        t0 = time.process_time()
        found.append(fn(f, i / FPS))
        times.append((time.process_time() - t0) * 1e3)
    return statistics.median(times[2:]), float(np.mean(found))


def main() -> None:
    cv2.setNumThreads(1)
    model = BlazePose(num_threads=1)
    astronaut = np.ascontiguousarray(data.astronaut())
    frames = [one_person(astronaut, i) for i in range(FRAMES)]

    tracker = PersonTracker(model)
    ours, people = _per_frame_ms(frames, lambda f, t: len(tracker.step(f, t)))

    def scratch(f: U8, t: float) -> int:
        dets = model.detect(f)
        return sum(model.landmarks(f, d.roi).score >= 0.5 for d in dets)

    base, base_people = _per_frame_ms(frames, scratch)
    emit(
        "detector_ms",
        ours,
        "ms",
        baseline=round(base, 3),
        ratio=round(base / ours, 2),
        hz=round(1000.0 / ours, 1),
        people=people,
        baseline_people=base_people,
        detector_runs=tracker.counters.get("detector_runs", 0.0),
        frames=FRAMES,
    )
    for n in (1, 2, 4):
        seq = [row_of(astronaut, n, i) for i in range(FRAMES)]
        tr = PersonTracker(model)
        ms, found = _per_frame_ms(seq, lambda f, t, tr=tr: len(tr.step(f, t)))
        emit("detector_people_scaling", ms, "ms", people=n, found=found, hz=round(1000.0 / ms, 1))


if __name__ == "__main__":
    main()
