"""Make the photograph of a person that the simulated cameras show:
``sarw_edge/data/people/astronaut_upper.png`` (RGBA, the person cut out of
the background) and ``astronaut_upper.json`` (where her eyes, nose, ears
and neck are in it, and how large a pixel is).

The photograph is scikit-image's ``astronaut.png`` (Eileen Collins, NASA,
public domain), the upper body facing the camera. The outline is a polygon
read off the photograph once; the points are hand labels read off a 16x
zoom with a grid drawn over it (an eye: the centre of its iris; the nose:
its tip; an ear: the middle of its visible edge; the neck: the base of the
throat above the collar). The person's right eye is on the image's left.
The scale comes from the eyes: 63 mm apart (the adult mean interpupillary
distance, Dodgson 2004).

Usage: ``.venv/bin/python tools/make_person_photo.py`` (needs scikit-image,
a test dependency). ``--check`` exits 1 when the shipped files differ.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import cv2
import numpy as np
from skimage import data

OUT = Path(__file__).resolve().parents[1] / "sarw_edge" / "data" / "people"
#: the outline of the person in astronaut.png (x, y), clockwise from the top of the hair
OUTLINE = [
    (228, 14), (262, 18), (290, 42), (301, 78), (298, 112), (280, 128), (268, 140), (265, 165), (292, 178),
    (303, 205), (305, 245), (330, 270), (350, 295), (360, 335), (20, 335), (22, 300), (30, 275), (55, 258),
    (100, 240), (112, 215), (115, 190), (135, 165), (180, 160), (172, 125), (153, 100), (155, 62), (178, 30),
    (200, 18),
]  # fmt: skip
#: hand labels in astronaut.png (x, y)
LABELS = {
    "right_eye": (203.0, 101.0),
    "left_eye": (247.0, 103.0),
    "nose": (223.0, 127.0),
    "right_ear": (181.0, 122.0),
    "left_ear": (271.0, 125.0),
    "neck": (225.0, 200.0),
}
EYE_DISTANCE_M = 0.063


def make() -> tuple[bytes, str]:
    rgb = data.astronaut()
    mask = np.zeros(rgb.shape[:2], np.uint8)
    cv2.fillPoly(mask, [np.array(OUTLINE, np.int32)], 255)
    x0, y0, w, h = cv2.boundingRect(mask)
    rgba = np.dstack([rgb, mask])[y0 : y0 + h, x0 : x0 + w]
    ok, png = cv2.imencode(".png", cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA))
    assert ok
    eyes = math.dist(LABELS["right_eye"], LABELS["left_eye"])
    meta = {
        "source": "scikit-image data/astronaut.png (Eileen Collins, NASA; public domain)",
        "crop": {"x": x0, "y": y0, "width": w, "height": h},
        "metres_per_pixel": round(EYE_DISTANCE_M / eyes, 7),
        "points": {k: [x - x0, y - y0] for k, (x, y) in LABELS.items()},
    }
    return png.tobytes(), json.dumps(meta, indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 when the shipped files differ")
    ns = ap.parse_args(argv)
    png, meta = make()
    files = {OUT / "astronaut_upper.png": png, OUT / "astronaut_upper.json": meta.encode()}
    if ns.check:
        stale = [str(p) for p, b in files.items() if not p.exists() or p.read_bytes() != b]
        print("\n".join(f"stale: {s}" for s in stale) or "up to date")
        return 1 if stale else 0
    OUT.mkdir(parents=True, exist_ok=True)
    for p, b in files.items():
        p.write_bytes(b)
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
