"""The tracker's bookkeeping with a fake pose model (pure code, no network):
people crossing keep their ids, people who leave and come back get new ones,
and the SSD / region arithmetic it stands on."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from sarw_edge.people.blazepose import BodyPose, PoseDetection
from sarw_edge.people.roi import Roi, iou, roi_from_alignment
from sarw_edge.people.ssd import Candidates, decode, ssd_anchors, weighted_nms
from sarw_edge.people.tracker import PersonTracker, TrackerParams, carry, similarity

W, H = 640, 480
#: a fixed body layout: landmark i sits at centre + LAYOUT[i] * size (the head near the top)
LAYOUT = np.random.default_rng(0).uniform(-0.3, 0.3, (33, 2)) + np.array([0.0, -0.1])


@dataclass
class FakePerson:
    """A person as the fake model sees it: a region, a depth order (smaller in front)."""

    name: str
    roi: Roi
    z: float = 1.0


class FakeModel:
    """Detects every person that is inside the image and not mostly hidden
    behind a nearer one; landmarks the nearest person overlapping a region
    (as BlazePose locks onto the person in front)."""

    def __init__(self) -> None:
        self.people: list[FakePerson] = []
        self.ghosts: list[FakePerson] = []  # the landmark model "sees" them, the detector does not
        self.detect_calls = 0

    def _inside(self, p: FakePerson) -> bool:
        return 0 <= p.roi.cx < W and 0 <= p.roi.cy < H

    def _visible(self, p: FakePerson) -> bool:
        return self._inside(p) and not any(q.z < p.z and iou(q.roi, p.roi) > 0.5 for q in self.people)

    def detect(self, image: np.ndarray, bgr: bool = False) -> list[PoseDetection]:
        self.detect_calls += 1
        return [PoseDetection(0.9, p.roi.box(), p.roi) for p in self.people if self._visible(p)]

    def landmarks(self, image: np.ndarray, roi: Roi, bgr: bool = False) -> BodyPose:
        near = [p for p in self.people + self.ghosts if self._inside(p) and iou(p.roi, roi) > 0.3]
        if not near:
            z = np.zeros((33, 3), np.float32)
            return BodyPose(z, np.zeros(33, np.float32), np.zeros(33, np.float32), 0.0, roi, roi)
        p = min(near, key=lambda q: q.z)
        xy = np.array([p.roi.cx, p.roi.cy]) + LAYOUT * p.roi.size
        pts = np.concatenate([xy, np.zeros((33, 1))], axis=1).astype(np.float32)
        ones = np.ones(33, np.float32)
        return BodyPose(pts, ones, ones, 0.99, roi, p.roi)


def _run(model: FakeModel, tracker: PersonTracker, frames: int, move, fps: float = 15.0, t0: float = 0.0):
    """Step ``frames`` frames; ``move(i)`` places the people; returns, per frame, {person name: track id}."""
    seen = []
    image = np.zeros((H, W, 3), np.uint8)
    for i in range(frames):
        move(i)
        out = tracker.step(image, t0 + i / fps)
        by_track = {}
        for person in out:
            nose = np.asarray(person.pose.points[0, :2])
            owner = min(
                model.people + model.ghosts,
                key=lambda p: math.dist(nose, (p.roi.cx, p.roi.cy) + LAYOUT[0] * p.roi.size),
            )
            by_track[owner.name] = person.track
        seen.append(by_track)
    return seen


def test_two_people_crossing_keep_their_ids() -> None:
    model = FakeModel()
    a = FakePerson("a", Roi(100, 260, 200), z=1.0)  # walks right, in front
    b = FakePerson("b", Roi(540, 260, 200), z=2.0)  # walks left, behind: hidden while they pass
    model.people = [a, b]
    tracker = PersonTracker(model)

    def move(i: int) -> None:
        a.roi = Roi(100 + 11 * i, 260, 200)
        b.roi = Roi(540 - 11 * i, 260, 200)

    seen = _run(model, tracker, 40, move)
    assert seen[0] == {"a": 1, "b": 2}
    assert seen[-1] == {"a": 1, "b": 2}, seen  # they swapped sides, each kept its id
    assert any("b" not in s for s in seen[10:30])  # b really was hidden for a while
    assert all(s.get("a") == 1 for s in seen)  # a was never given another id
    assert tracker.counters["tracks_revived"] >= 1 and tracker.counters["tracks_started"] == 2


def test_leaving_and_coming_back_is_a_new_person() -> None:
    model = FakeModel()
    a = FakePerson("a", Roi(300, 260, 200))
    model.people = [a]
    tracker = PersonTracker(model)

    def walk_out_and_back(i: int) -> None:
        # right out of the image by frame 20, back in from frame 30
        x = 300 + 20 * i if i < 20 else 700 - 20 * (i - 30) if i >= 30 else 900
        a.roi = Roi(x, 260, 200)

    seen = _run(model, tracker, 45, walk_out_and_back)
    assert seen[0] == {"a": 1}
    assert {} in seen[18:31]
    assert seen[-1] == {"a": 2}
    assert tracker.counters["tracks_ended"] == 1


def test_hidden_longer_than_wait_is_a_new_person_and_shorter_is_not() -> None:
    for gap, expected in ((5, 1), (25, 2)):  # frames hidden at 15 Hz: 0.33 s and 1.7 s (wait_s 1.0)
        model = FakeModel()
        a = FakePerson("a", Roi(300, 260, 200))
        tracker = PersonTracker(model, TrackerParams(wait_s=1.0))

        def blink(i: int, gap: int = gap, a: FakePerson = a, model: FakeModel = model) -> None:
            model.people = [] if 10 <= i < 10 + gap else [a]

        seen = _run(model, tracker, 40, blink)
        assert seen[-1] == {"a": expected}, (gap, seen)


def test_detector_runs_only_every_redetect_s_while_everyone_is_followed() -> None:
    model = FakeModel()
    model.people = [FakePerson("a", Roi(300, 260, 200))]
    tracker = PersonTracker(model, TrackerParams(redetect_s=0.5))
    seen = _run(model, tracker, 30, lambda i: None)  # 2 s at 15 Hz
    assert all(s == {"a": 1} for s in seen)
    assert model.detect_calls == 4  # t = 0, 0.53, 1.07, 1.6
    assert tracker.counters["landmark_runs"] == 30  # the first detection's, then one per followed frame


def test_a_track_the_detector_no_longer_confirms_ends() -> None:
    model = FakeModel()
    a = FakePerson("a", Roi(300, 260, 200))
    model.people = [a]
    tracker = PersonTracker(model, TrackerParams(confirm_s=1.5, wait_s=1.0))

    def leave_a_ghost(i: int) -> None:
        if i == 5:  # she walks off; her region of background still looks like a person to the landmarks
            model.people, model.ghosts = [], [a]

    seen = _run(model, tracker, 60, leave_a_ghost)  # 4 s
    assert all(s == {"a": 1} for s in seen[:5])
    gone = next(i for i, s in enumerate(seen) if not s)
    # unconfirmed confirm_s after the detector last saw her (at frame 0, 5 or fewer frames before she left)
    assert 1.5 * 15 < gone <= 5 + 1.5 * 15 + 1
    assert all(not s for s in seen[gone:]) and tracker.tracks == []
    assert tracker.counters["tracks_unconfirmed"] == 1


def test_max_people_and_a_reset_when_time_goes_back() -> None:
    model = FakeModel()
    model.people = [FakePerson(str(i), Roi(60 + 130 * i, 260, 120)) for i in range(5)]
    tracker = PersonTracker(model, TrackerParams(max_people=3))
    out = tracker.step(np.zeros((H, W, 3), np.uint8), 5.0)
    assert len(out) == 3 and tracker.counters["people_over_max"] == 2
    out = tracker.step(np.zeros((H, W, 3), np.uint8), 1.0)  # a replay restarted: everyone anew
    assert sorted(p.track for p in out) == [4, 5, 6]


def test_similarity_recovers_shift_scale_turn_and_carries_a_region() -> None:
    rng = np.random.default_rng(1)
    src = rng.uniform(0, 100, (6, 2))
    s, th, t = 1.3, 0.2, np.array([5.0, -7.0])
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    dst = (s * (R @ src.T)).T + t
    fit = similarity(src, dst)
    assert fit is not None
    assert fit[0] == pytest.approx(s) and fit[1] == pytest.approx(th) and np.allclose(fit[2], t)
    moved = carry(Roi(50.0, 50.0, 40.0, 0.1), *fit)
    assert np.allclose([moved.cx, moved.cy], s * R @ [50.0, 50.0] + t)
    assert moved.size == pytest.approx(52.0) and moved.angle == pytest.approx(0.3)
    assert similarity(src[:1], dst[:1]) is None


def test_ssd_anchors_decode_and_weighted_nms() -> None:
    anchors = ssd_anchors()
    assert anchors.shape == (2254, 2)  # 28*28*2 + 14*14*2 + 7*7*6, as the model's outputs
    assert np.allclose(anchors[0], [0.5 / 28, 0.5 / 28]) and np.allclose(anchors[-1], [6.5 / 7, 6.5 / 7])
    raw = np.zeros((1, 2254, 12), np.float32)
    logits = np.full((1, 2254, 1), -10.0, np.float32)
    # anchor 30 (row 0, cell 15 of the 28 grid): a box 22.4 px (0.1) wide, shifted 2.24 px right
    raw[0, 30, :4] = [2.24, 0.0, 22.4, 22.4]
    raw[0, 30, 4:6] = [0.0, 11.2]  # first keypoint 0.05 below the anchor
    logits[0, 30, 0] = 3.0
    raw[0, 31, :4] = [4.48, 2.24, 22.4, 22.4]  # the cell's second anchor, nearly the same box:
    logits[0, 31, 0] = 2.0  # merged by the suppression
    c = decode(raw, logits, anchors, 0.5)
    assert len(c) == 2
    cx = anchors[30, 0] + 0.01
    assert np.allclose(c.boxes[0], [cx - 0.05, anchors[30, 1] - 0.05, cx + 0.05, anchors[30, 1] + 0.05], atol=1e-6)
    assert np.allclose(c.keypoints[0, 0], [anchors[30, 0], anchors[30, 1] + 0.05], atol=1e-6)
    kept = weighted_nms(c)
    assert len(kept) == 1 and kept.scores[0] == pytest.approx(1 / (1 + math.exp(-3.0)))
    w = c.scores / c.scores.sum()
    assert np.allclose(kept.boxes[0], (c.boxes * w[:, None]).sum(axis=0), atol=1e-6)
    empty = weighted_nms(Candidates(c.boxes[:0], c.keypoints[:0], c.scores[:0]))
    assert len(empty) == 0


def test_region_from_alignment_points_is_upright_for_an_upright_person() -> None:
    # hip centre at (100, 200), the size-and-rotation point straight above it
    roi = roi_from_alignment(np.array([100.0, 200.0]), np.array([100.0, 120.0]), 1.25)
    assert roi.angle == pytest.approx(0.0) and roi.size == pytest.approx(200.0)
    top = roi.to_image(np.array([[0.5, 0.0]]))[0]
    assert np.allclose(top, [100.0, 100.0])  # the crop's top edge is above the hips
    lying = roi_from_alignment(np.array([100.0, 200.0]), np.array([180.0, 200.0]), 1.0)  # head to the right
    assert np.allclose(lying.to_image(np.array([[0.5, 0.0]]))[0], [180.0, 200.0])
