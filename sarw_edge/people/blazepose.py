"""BlazePose on LiteRT: find people, then 33 body landmarks per person.

MediaPipe's two-stage pipeline (``pose_detection_cpu.pbtxt``,
``pose_landmark_by_roi_cpu.pbtxt``, ``tensors_to_pose_landmarks_and_segmentation.pbtxt``),
written here against the models' inputs and outputs because MediaPipe itself
cannot be installed beside this project's dependencies (it pins protobuf 4,
numpy 1 and a second OpenCV):

1. *detect* (:meth:`BlazePose.detect`): the whole image letterboxed to 224 x 224
   on MediaPipe's sampling grid (:mod:`sarw_edge.people.roi`), SSD anchors
   decoded (:mod:`sarw_edge.people.ssd`), weighted NMS; each
   detection's hip centre and its size-and-rotation point give the person's
   region (scaled 1.25);
2. *landmarks* (:meth:`BlazePose.landmarks`): that region, turned upright,
   resampled to 256 x 256; 39 landmarks (33 body points and 2 auxiliary
   ones), refined on the heatmaps (7 x 7 kernel), mapped back to the image;
   the auxiliary pair gives the region to look in on the next frame
   (scaled 1.25), so a tracked person needs no detection.

The models are package data (``sarw_edge/data/blazepose``, Apache-2.0, see its
NOTICE.md), checked by hash when loaded; nothing is downloaded.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ConfigError, ModelError
from sarw_edge.people.roi import Roi, crop, roi_from_alignment, whole_image
from sarw_edge.people.ssd import POSE_SSD, decode, ssd_anchors, weighted_nms

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]

#: BlazePose's 33 landmarks, in the model's order
LANDMARKS: tuple[str, ...] = (
    "nose",
    "left_eye_inner",
    "left_eye",
    "left_eye_outer",
    "right_eye_inner",
    "right_eye",
    "right_eye_outer",
    "left_ear",
    "right_ear",
    "mouth_left",
    "mouth_right",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_pinky",
    "right_pinky",
    "left_index",
    "right_index",
    "left_thumb",
    "right_thumb",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_heel",
    "right_heel",
    "left_foot_index",
    "right_foot_index",
)
INDEX = {n: i for i, n in enumerate(LANDMARKS)}
AUX_CENTRE, AUX_SCALE = 33, 34  # the auxiliary landmarks: hip centre, size-and-rotation point

MODEL_DIR = "data/blazepose"
DETECTOR_FILE = "pose_detection.tflite"
LANDMARK_FILE = "pose_landmark_full.tflite"
SHA256 = {
    DETECTOR_FILE: "9ba9dd3d42efaaba86b4ff0122b06f29c4122e756b329d89dca1e297fd8f866c",
    LANDMARK_FILE: "e9a5c5cb17f736fafd4c2ec1da3b3d331d6edbe8a0d32395855aeb2cdfd64b9f",
}
INSTALL_HINT = "pip install 'sarw-edge[detector]' (the LiteRT runtime, ai-edge-litert)"


@dataclass(frozen=True)
class BlazePoseParams:
    """MediaPipe's values, except ``min_detection_score`` (MediaPipe's graph
    keeps 0.2 and takes the first detection; with several people we keep
    those above 0.5, the pose landmarker's default)."""

    min_detection_score: float = 0.5
    nms_iou: float = 0.3
    max_detections: int = 8
    detection_roi_scale: float = 1.25
    tracking_roi_scale: float = 1.25
    heatmap_kernel: int = 7
    min_refine_confidence: float = 0.5


@dataclass(frozen=True)
class PoseDetection:
    """A person found by the detector: its score, its face box (x0, y0, x1, y1
    pixels) and the region its landmarks are looked for in."""

    score: float
    box: tuple[float, float, float, float]
    roi: Roi


@dataclass(frozen=True)
class BodyPose:
    """33 landmarks of one person: ``points (33, 3)`` (x, y pixels, z the
    relative depth in pixels, smaller nearer), ``visibility (33,)`` and
    ``presence (33,)`` in 0..1; ``score`` the model's pose presence;
    ``roi`` the region they were found in, ``next_roi`` the region for the
    next frame."""

    points: F32
    visibility: F32
    presence: F32
    score: float
    roi: Roi
    next_roi: Roi

    def point(self, name: str) -> tuple[float, float]:
        p = self.points[INDEX[name]]
        return float(p[0]), float(p[1])


#: one model invocation: input tensor -> output tensors by name
Invoke = Callable[[F32], dict[str, F32]]


def _sigmoid(x: F32) -> F32:
    out: F32 = (1.0 / (1.0 + np.exp(-np.clip(x, -80.0, 80.0)))).astype(np.float32)
    return out


def _read_model(name: str) -> bytes:
    try:
        data = resources.files("sarw_edge").joinpath(f"{MODEL_DIR}/{name}").read_bytes()
    except (OSError, ModuleNotFoundError) as err:
        raise ModelError(f"BlazePose model {name!r}: missing from the package data ({MODEL_DIR})", field=name) from err
    digest = hashlib.sha256(data).hexdigest()
    if digest != SHA256[name]:
        raise ModelError(f"BlazePose model {name!r}: expected sha256 {SHA256[name]}, got {digest}", field=name)
    return data


def litert_model(data: bytes, input_shape: tuple[int, ...], num_threads: int = 1) -> Invoke:
    """A LiteRT interpreter of the model ``data`` as a function; checks the input shape."""
    try:
        from ai_edge_litert.interpreter import Interpreter
    except ImportError as err:
        raise ConfigError(f"the human detector needs the LiteRT runtime: {INSTALL_HINT}", field="runtime") from err
    it = Interpreter(model_content=data, num_threads=num_threads)
    it.allocate_tensors()
    (inp,) = it.get_input_details()
    if tuple(int(d) for d in inp["shape"]) != input_shape:
        raise ModelError(f"model input: expected shape {input_shape}, got {tuple(inp['shape'])}", field="input")
    index = int(inp["index"])
    outputs = [(str(d["name"]), int(d["index"])) for d in it.get_output_details()]

    def run(x: F32) -> dict[str, F32]:
        it.set_tensor(index, x)
        it.invoke()
        return {name: it.get_tensor(i) for name, i in outputs}

    return run


def _tensor(patch: U8, bgr: bool, lo: float, hi: float) -> F32:
    """A uint8 crop (s, s, 3) as the model's (1, s, s, 3) RGB float tensor in [lo, hi]."""
    x = patch[..., ::-1] if bgr else patch
    t = x.astype(np.float32) * np.float32((hi - lo) / 255.0) + np.float32(lo)
    return t[None]


class BlazePose:
    """The two BlazePose models behind :meth:`detect` and :meth:`landmarks`.

    ``detector`` and ``landmarker`` are injectable (tests, other runtimes);
    by default both are LiteRT interpreters of the shipped models with
    ``num_threads`` threads each."""

    DETECT_SIZE = 224
    LANDMARK_SIZE = 256

    def __init__(
        self,
        params: BlazePoseParams | None = None,
        num_threads: int = 1,
        detector: Invoke | None = None,
        landmarker: Invoke | None = None,
    ) -> None:
        self.params = params or BlazePoseParams()
        d, s = self.DETECT_SIZE, self.LANDMARK_SIZE
        self._detector = detector or litert_model(_read_model(DETECTOR_FILE), (1, d, d, 3), num_threads)
        self._landmarker = landmarker or litert_model(_read_model(LANDMARK_FILE), (1, s, s, 3), num_threads)
        self._anchors = ssd_anchors(POSE_SSD)

    def detect(self, image: U8, bgr: bool = False) -> list[PoseDetection]:
        """Every person the detector finds in ``image`` (h, w, 3), best first."""
        p = self.params
        h, w = image.shape[:2]
        frame = whole_image(w, h)
        x = _tensor(crop(image, frame, self.DETECT_SIZE, replicate=False), bgr, -1.0, 1.0)
        out = self._detector(x)
        cands = decode(out["Identity"], out["Identity_1"], self._anchors, p.min_detection_score)
        kept = weighted_nms(cands, p.nms_iou, p.max_detections)
        found = []
        for i in range(len(kept)):
            corners = frame.to_image(kept.boxes[i].reshape(2, 2))
            kps = frame.to_image(kept.keypoints[i])
            roi = roi_from_alignment(kps[0], kps[1], p.detection_roi_scale)
            if not (roi.size >= 1.0 and math.isfinite(roi.cx) and math.isfinite(roi.cy)):
                continue  # degenerate keypoints (coincident, or not numbers)
            box = (float(corners[0, 0]), float(corners[0, 1]), float(corners[1, 0]), float(corners[1, 1]))
            found.append(PoseDetection(float(kept.scores[i]), box, roi))
        return found

    def landmarks(self, image: U8, roi: Roi, bgr: bool = False) -> BodyPose:
        """The landmarks of the person in ``roi`` of ``image``; check ``score``
        (the model's belief that a person is there) before trusting them."""
        s = self.LANDMARK_SIZE
        x = _tensor(crop(image, roi, s, replicate=True), bgr, 0.0, 1.0)
        out = self._landmarker(x)
        raw = out["Identity"].reshape(39, 5)
        score = float(out["Identity_1"].reshape(-1)[0])
        n = raw[:, :3] / np.float32(s)  # normalised to the crop (z as x)
        n[:, :2] = self._refine(n[:, :2], out["Identity_3"][0])
        xy = roi.to_image(n[:, :2]).astype(np.float32)
        z = n[:, 2:3] * np.float32(roi.size)
        pts = np.concatenate([xy, z], axis=1)
        nxt = roi_from_alignment(
            pts[AUX_CENTRE, :2].astype(np.float64),
            pts[AUX_SCALE, :2].astype(np.float64),
            self.params.tracking_roi_scale,
        )
        return BodyPose(pts[:33], _sigmoid(raw[:33, 3]), _sigmoid(raw[:33, 4]), score, roi, nxt)

    def _refine(self, n: F32, heatmap: F32) -> F32:
        """MediaPipe's ``RefineLandmarksFromHeatmapCalculator``: each landmark
        moves to the sigmoid-weighted mean cell of its kernel when the kernel's
        best cell is confident enough (vectorised over landmarks)."""
        hh, hw, k = heatmap.shape
        off = (self.params.heatmap_kernel - 1) // 2
        col = np.floor(n[:, 0] * hw).astype(np.int64)  # C++'s int() truncation, for points inside
        row = np.floor(n[:, 1] * hh).astype(np.int64)
        inside = (col >= 0) & (col < hw) & (row >= 0) & (row < hh)
        d = np.arange(-off, off + 1)
        cols = col[:, None, None] + d[None, None, :]
        rows = row[:, None, None] + d[None, :, None]
        valid = (cols >= 0) & (cols < hw) & (rows >= 0) & (rows < hh)
        lm = np.arange(k)[:, None, None]
        conf = _sigmoid(heatmap[np.clip(rows, 0, hh - 1), np.clip(cols, 0, hw - 1), lm])
        conf = np.where(valid, conf, np.float32(0.0))
        total = conf.sum(axis=(1, 2))
        best = conf.max(axis=(1, 2))
        use = inside & (best >= self.params.min_refine_confidence) & (total > 0)
        safe = np.where(total > 0, total, 1.0)
        out = n.copy()
        out[:, 0] = np.where(use, (conf * cols).sum(axis=(1, 2)) / safe / hw, n[:, 0])
        out[:, 1] = np.where(use, (conf * rows).sum(axis=(1, 2)) / safe / hh, n[:, 1])
        return out


def head_keypoints(pose: BodyPose) -> dict[str, tuple[float, float, float]]:
    """The keypoints the head frame takes, as ``name -> (u, v, score)``: eyes,
    nose and ears as the model gives them, the neck as the shoulders' midpoint
    (its score the lesser shoulder's). A keypoint's score is its visibility."""
    out: dict[str, tuple[float, float, float]] = {}
    for name in ("left_eye", "right_eye", "nose", "left_ear", "right_ear"):
        i = INDEX[name]
        out[name] = (float(pose.points[i, 0]), float(pose.points[i, 1]), float(pose.visibility[i]))
    ls, rs = INDEX["left_shoulder"], INDEX["right_shoulder"]
    mid = 0.5 * (pose.points[ls, :2] + pose.points[rs, :2])
    out["neck"] = (float(mid[0]), float(mid[1]), float(min(pose.visibility[ls], pose.visibility[rs])))
    return out


def body_box(pose: BodyPose, min_visibility: float = 0.5) -> tuple[float, float, float, float]:
    """The axis-aligned box (x0, y0, x1, y1) of the landmarks seen with at least
    ``min_visibility`` (all of them when none is)."""
    seen = pose.visibility >= min_visibility
    pts = pose.points[seen if bool(seen.any()) else slice(None), :2]
    x0, y0 = pts.min(axis=0)
    x1, y1 = pts.max(axis=0)
    return float(x0), float(y0), float(x1), float(y1)
