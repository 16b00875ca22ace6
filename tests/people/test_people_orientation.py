"""A photograph and its mirror image: both found, the person's keypoints mirrored,
and both as MediaPipe's own pipeline finds them.

The crops the two models see are sampled as MediaPipe's ``ImageToTensorCalculator``
samples them (the region's ``cv::boxPoints`` corners onto the tensor's corner
coordinates 0 and ``size`` by a perspective warp): the person detector's score on
scikit-image's ``camera.png`` (a man in profile) swings between 0.46 and 0.65 as the
sampling grid moves by up to two pixels, and the pixel-centre grid, half a tensor
pixel off MediaPipe's, scores him 0.46, under the 0.5 a person needs.

``MEDIAPIPE``: MediaPipe 0.10.14 on the same photographs (RGB, the camera's grey in
all three channels), in its own pixels (normalised coordinates times the image's
side): the ``PoseDetectionCpu`` graph's detection (score and face box) and
``mediapipe.solutions.pose.Pose(static_image_mode=True, model_complexity=1)``'s nose
and eyes. Ours agree within 0.004 in score, 0.2 px on the box and 1.2 px on the
eyes and nose, letterboxed (640 x 480) or not; the tolerances leave room for other
CPUs' arithmetic (the landmarks move by up to 8 px when the region moves by 0.3 px
on these photographs).

A mirrored photograph is mirrored pixels (``x`` to ``w - 1 - x``), and the person in
it has left and right swapped. Neither MediaPipe's grid (half a pixel off the
mirror's) nor the models are mirror-symmetric: the detector's guess of the hips below
a head-and-shoulders photograph, which sets the region the landmarks are looked for
in, differs by up to a fifth of that region's size between the two. MediaPipe itself
puts the mirrored eyes, nose and ears 3 - 11 px from the original's (10 px on the
640 x 480 frame) and the neck (the shoulders' midpoint) 9 - 24 px; ours: 3 - 10 px
and 11 - 14 px. ``MIRROR_TOL_PX``: 12 px for the face, as the hand labels' tolerance
in ``test_people_blazepose.py`` (a quarter of the 44 px between the astronaut's eyes:
swapped eyes would be far off), 18 px for the neck.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray
from skimage import data

from sarw_edge.people.blazepose import BlazePose, head_keypoints
from sarw_edge.people.roi import Roi, crop, whole_image
from sarw_edge.people.tracker import PersonTracker

U8 = NDArray[np.uint8]

#: how far the mirror image's keypoints may be from the photograph's (see above)
MIRROR_TOL_PX = {"left_eye": 12.0, "right_eye": 12.0, "nose": 12.0, "left_ear": 12.0, "right_ear": 12.0, "neck": 18.0}
#: MediaPipe 0.10.14's detection score, face box (x0, y0, x1, y1) and nose and eyes (see above)
MEDIAPIPE = {
    "astronaut": (
        0.807,
        (159.0, 133.3, 261.3, 235.6),
        {"nose": (222.7, 128.0), "left_eye": (248.9, 112.5), "right_eye": (205.0, 103.3)},
    ),
    "astronaut-mirrored": (
        0.830,
        (252.6, 129.1, 354.9, 231.4),
        {"nose": (291.8, 129.2), "left_eye": (309.2, 102.3), "right_eye": (266.5, 110.2)},
    ),
    "astronaut-640x480": (
        0.864,
        (191.5, 108.6, 319.5, 236.5),
        {"nose": (261.6, 130.0), "left_eye": (287.2, 112.7), "right_eye": (241.6, 105.9)},
    ),
    "astronaut-640x480-mirrored": (
        0.908,
        (322.9, 119.0, 450.8, 246.9),
        {"nose": (385.1, 124.0), "left_eye": (404.3, 100.5), "right_eye": (358.6, 104.9)},
    ),
    "camera": (
        0.614,
        (130.0, 116.1, 232.3, 218.4),
        {"nose": (247.0, 169.6), "left_eye": (250.8, 152.4), "right_eye": (236.6, 151.7)},
    ),
    "camera-mirrored": (
        0.709,
        (283.1, 127.0, 385.4, 229.4),
        {"nose": (264.2, 174.9), "left_eye": (268.4, 155.1), "right_eye": (261.0, 155.9)},
    ),
}
#: the mirror image's name for each keypoint
SWAP = {
    "left_eye": "right_eye",
    "right_eye": "left_eye",
    "nose": "nose",
    "left_ear": "right_ear",
    "right_ear": "left_ear",
    "neck": "neck",
}


def camera_bgr() -> U8:
    """``camera.png`` (512 x 512 greyscale) as the node takes a ``mono8`` image: grey to BGR."""
    return np.asarray(cv2.cvtColor(data.camera(), cv2.COLOR_GRAY2BGR), dtype=np.uint8)


def photographs() -> dict[str, tuple[U8, bool]]:
    """The photographs of people the tests use: pixels and whether they are BGR; the
    astronaut also as the 640 x 480 frames the tracker tests paste her in (grey, at
    x = 40: letterboxed for the detector)."""
    astronaut = np.ascontiguousarray(data.astronaut())
    frame = np.full((480, 640, 3), 90, np.uint8)
    frame[:, 40:552] = astronaut[:480]
    return {"astronaut": (astronaut, False), "astronaut-640x480": (frame, False), "camera": (camera_bgr(), True)}


def mirrored(image: U8) -> U8:
    return np.ascontiguousarray(image[:, ::-1])


def mediapipe_crop(image: U8, roi: Roi, size: int, replicate: bool) -> U8:
    """``ImageToTensorCalculator``'s OpenCV crop, step by step (before its value scaling)."""
    rect = ((roi.cx, roi.cy), (roi.size, roi.size), math.degrees(roi.angle))
    src = cv2.boxPoints(rect).astype(np.float32)
    dst = np.array([[0, size], [0, 0], [size, 0], [size, size]], np.float32)
    m = cv2.getPerspectiveTransform(src, dst)
    border = cv2.BORDER_REPLICATE if replicate else cv2.BORDER_CONSTANT
    out = cv2.warpPerspective(image, m, (size, size), flags=cv2.INTER_LINEAR, borderMode=border)
    return np.asarray(out, dtype=np.uint8)


@pytest.mark.parametrize(
    ("shape", "roi", "size", "replicate"),
    [
        ((512, 512), None, 224, False),  # the detector's input, a square image
        ((480, 640), None, 224, False),  # letterboxed: black bands above and below
        ((512, 512), Roi(200.3, 300.7, 700.0, 0.6), 256, True),  # a landmark region, turned, out of the image
        ((512, 512), Roi(311.8, 140.2, 300.0, -2.6), 256, True),
    ],
)
def test_crops_are_sampled_as_mediapipe_samples_them(
    shape: tuple[int, int], roi: Roi | None, size: int, replicate: bool
) -> None:
    h, w = shape
    image = np.zeros((h, w, 3), np.uint8)
    image[: min(h, 512), : min(w, 512)] = data.astronaut()[: min(h, 512), : min(w, 512)]
    region = roi or whole_image(w, h)
    ours, theirs = crop(image, region, size, replicate).astype(int), mediapipe_crop(image, region, size, replicate)
    diff = np.abs(ours - theirs.astype(int))
    # the affine and the perspective warp round their fixed-point weights apart on a few pixels
    assert diff.max() <= 1 and np.count_nonzero(diff) <= 1e-3 * diff.size
    # normalised 0..1 across the image is pixels 0..w
    assert np.allclose(
        whole_image(w, h).to_image(np.array([[0.0, 0.0], [1.0, 1.0]])), [[0, (h - w) / 2], [w, (h + w) / 2]]
    )


@pytest.mark.parametrize("mirror", [False, True], ids=["as-taken", "mirrored"])
def test_the_man_in_profile_is_found_facing_either_way(blazepose: BlazePose, mirror: bool) -> None:
    image = camera_bgr()
    if mirror:
        image = mirrored(image)
    dets = blazepose.detect(image, bgr=True)
    assert len(dets) == 1 and dets[0].score >= 0.5, [d.score for d in dets]
    people = PersonTracker(blazepose).step(image, 0.0, bgr=True)
    assert len(people) == 1
    kp = head_keypoints(people[0].pose)
    # on the head the detector found (on a profile its box sits back over the hair:
    # half a box's margin around it)
    x0, y0, x1, y1 = dets[0].box
    m = 0.5 * (x1 - x0)
    for name in ("left_eye", "right_eye", "nose"):
        u, v, score = kp[name]
        assert x0 - m <= u <= x1 + m and y0 - m <= v <= y1 + m and score > 0.9, (name, kp[name], dets[0].box)


@pytest.mark.parametrize("name", ["astronaut", "astronaut-640x480", "camera"])
def test_a_mirrored_photograph_gives_the_mirrored_keypoints(blazepose: BlazePose, name: str) -> None:
    image, bgr = photographs()[name]
    w = image.shape[1]
    seen = []
    for im in (image, mirrored(image)):
        tracker = PersonTracker(blazepose)
        for i in range(3):  # found, then followed on the region carried from the last frame
            people = tracker.step(im, i / 15, bgr=bgr)
            assert len(people) == 1, (name, i, len(people))
        seen.append(head_keypoints(people[0].pose))
    kp, back = seen
    for part, other in SWAP.items():
        u, v, _ = back[other]
        d = math.dist(kp[part][:2], (w - 1 - u, v))
        assert d <= MIRROR_TOL_PX[part], (
            f"{name}: {part} at {kp[part][:2]}, mirrored {(w - 1 - u, v)}: {d:.1f} px apart"
        )


@pytest.mark.parametrize("name", sorted(MEDIAPIPE))
def test_detections_and_landmarks_are_mediapipes(blazepose: BlazePose, name: str) -> None:
    base = name.removesuffix("-mirrored")
    image, bgr = photographs()[base]
    if base != name:
        image = mirrored(image)
    score, box, points = MEDIAPIPE[name]
    dets = blazepose.detect(image, bgr=bgr)
    assert len(dets) == 1
    assert abs(dets[0].score - score) <= 0.02, dets[0].score
    assert np.allclose(dets[0].box, box, atol=1.0), dets[0].box
    pose = blazepose.landmarks(image, dets[0].roi, bgr=bgr)
    for part, want in points.items():
        d = math.dist(pose.point(part), want)
        assert d <= 3.0, f"{name}: {part} at {pose.point(part)}, MediaPipe's at {want}: {d:.1f} px apart"
