"""BlazePose and the tracker on real photographs (scikit-image's).

Hand labels on ``astronaut.png`` (512 x 512): each point was read off a 16x
nearest-neighbour zoom of the photograph with a 2 px grid drawn over it (file
viewer, not a detector): an eye is the centre of its dark iris, the nose its
tip (the bright highlight above the nostrils). The person's right eye is on
the image's left.

Tolerance: 12 px. The model sees this close-up through a region of about
930 px (the hips it expects are far below the frame) resampled to 256, so
one model pixel is about 4.5 image pixels; 12 px is under three of them and
about a quarter of the 44 px between the eyes (swapped eyes would be 44 px
off)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray
from skimage import data

from sarw_edge.people.blazepose import BlazePose, head_keypoints
from sarw_edge.people.tracker import PersonTracker

RIGHT_EYE = (203.0, 101.0)
LEFT_EYE = (247.0, 103.0)
NOSE = (223.0, 127.0)
TOL_PX = 12.0


def _near(got: tuple[float, float, float], want: tuple[float, float], what: str) -> None:
    d = math.dist(got[:2], want)
    assert d <= TOL_PX, f"{what}: {got[:2]} is {d:.1f} px from the hand label {want}"


def shifted(astronaut: NDArray[np.uint8], dx: int) -> NDArray[np.uint8]:
    """A 640 x 480 frame: grey, the photograph's top 480 rows pasted at x = 40 + dx."""
    frame = np.full((480, 640, 3), 90, np.uint8)
    x0 = 40 + dx
    w = min(512, 640 - x0)
    frame[:, x0 : x0 + w] = astronaut[:480, :w]
    return frame


def test_astronaut_one_person_eyes_and_nose_where_labelled(blazepose: BlazePose, astronaut: NDArray[np.uint8]) -> None:
    dets = blazepose.detect(astronaut)
    assert len(dets) == 1 and dets[0].score > 0.5
    pose = blazepose.landmarks(astronaut, dets[0].roi)
    assert pose.score > 0.9
    kp = head_keypoints(pose)
    _near(kp["left_eye"], LEFT_EYE, "left eye")
    _near(kp["right_eye"], RIGHT_EYE, "right eye")
    _near(kp["nose"], NOSE, "nose")
    for name in ("left_eye", "right_eye", "nose", "left_ear", "right_ear", "neck"):
        assert kp[name][2] > 0.9, name  # all seen: she faces the camera
    # the neck (the shoulders' midpoint) is below the face, above the image's bottom
    assert 180 < kp["neck"][1] < 320 and abs(kp["neck"][0] - NOSE[0]) < 40
    # the same pixels in BGR order, said so, give the same landmarks
    bgr = blazepose.landmarks(np.ascontiguousarray(astronaut[..., ::-1]), dets[0].roi, bgr=True)
    assert np.allclose(bgr.points[:, :2], pose.points[:, :2], atol=0.05)


def test_astronaut_beside_its_mirror_image_is_two_people_on_two_tracks(
    blazepose: BlazePose, astronaut: NDArray[np.uint8]
) -> None:
    # the mirror image on the left: the other way round the detector (MediaPipe's too)
    # scores the photograph on the left 0.43, under the 0.5 a person needs
    pair = np.ascontiguousarray(np.concatenate([astronaut[:, ::-1], astronaut], axis=1))
    tracker = PersonTracker(blazepose)
    people = tracker.step(pair, 0.0)
    assert len(people) == 2
    assert len({p.track for p in people}) == 2
    left, right = sorted(people, key=lambda p: p.pose.point("nose")[0])
    kl, kr = head_keypoints(left.pose), head_keypoints(right.pose)
    _near(kr["nose"], (512 + NOSE[0], NOSE[1]), "right person's nose")
    _near(kl["nose"], (511 - NOSE[0], NOSE[1]), "mirrored person's nose")
    # in the mirror the person's left eye is the image of the original's right one
    _near(kl["left_eye"], (511 - RIGHT_EYE[0], RIGHT_EYE[1]), "mirrored person's left eye")
    _near(kl["right_eye"], (511 - LEFT_EYE[0], LEFT_EYE[1]), "mirrored person's right eye")
    again = tracker.step(pair, 0.1)
    assert sorted(p.track for p in again) == sorted(p.track for p in people)


@pytest.mark.parametrize("name", ["coffee", "chelsea", "rocket"])
def test_photographs_without_people_give_no_detection(blazepose: BlazePose, name: str) -> None:
    image = np.ascontiguousarray(getattr(data, name)())
    assert blazepose.detect(image) == []
    assert PersonTracker(blazepose).step(image, 0.0) == []


def test_a_shifting_sequence_keeps_one_track(blazepose: BlazePose, astronaut: NDArray[np.uint8]) -> None:
    tracker = PersonTracker(blazepose)
    tracks = set()
    for i in range(15):  # 4 px a frame at 15 Hz, one second
        people = tracker.step(shifted(astronaut, 4 * i), i / 15)
        assert len(people) == 1, i
        tracks.add(people[0].track)
        _near(head_keypoints(people[0].pose)["nose"], (NOSE[0] + 40 + 4 * i, NOSE[1]), f"frame {i}: nose")
    assert tracks == {1}
    # followed, not found anew: the detector ran at start and every redetect_s (0.5 s)
    assert tracker.counters["detector_runs"] <= 3
    assert tracker.counters["tracks_started"] == 1


def test_two_people_crossing_keep_their_ids(blazepose: BlazePose, astronaut: NDArray[np.uint8]) -> None:
    """The photograph (360 px) walks right in front of its mirror image walking left, 22 px a frame at
    7.5 Hz: the one behind is hidden for about 1.3 s, then taken back on its own track."""
    s, width = 360, 960
    front = cv2.resize(astronaut, (s, s), interpolation=cv2.INTER_AREA)
    behind = np.ascontiguousarray(front[:, ::-1])
    tracker = PersonTracker(blazepose)
    both_seen: list[dict[int, float]] = []
    hidden = 0
    front_id = 0
    for i in range(28):
        frame = np.full((480, width, 3), 90, np.uint8)
        for img, x in ((behind, width - s - 22 * i), (front, 22 * i)):  # the front one pasted last
            x0, x1 = max(0, x), min(width, x + s)
            frame[480 - s :, x0:x1] = img[:, x0 - x : x1 - x]
        people = tracker.step(frame, i / 7.5)
        noses = {p.track: p.pose.point("nose")[0] for p in people}
        if i == 0:  # the one in front starts on the left
            front_id = min(noses, key=lambda k: noses[k])
        if len(people) == 2:
            both_seen.append(noses)
        else:
            hidden += 1
            assert list(noses) == [front_id], (i, noses)  # only the one in front, on its own track
    assert hidden >= 5  # the one behind really was out of sight
    first, last = both_seen[0], both_seen[-1]
    behind_id = 3 - front_id
    assert first[front_id] < first[behind_id] and last[front_id] > last[behind_id]  # they swapped sides ...
    assert set(first) == set(last) == {1, 2}  # ... and kept their ids
    assert tracker.counters["tracks_started"] == 2 and tracker.counters["tracks_revived"] >= 1
