"""Benchmarks of the geometry the holograms and poses use. One JSON object per line.

* ``minimal_sphere_models_ms``: the circumscribed spheres of the six game
  models' hull vertices (what loading a model computes), ours (the pivoting
  method, ``sarw_edge/holograms/sphere.py``). Baseline: the library a user
  would reach for, ``trimesh.nsphere.minimum_nsphere``.
* ``minimal_sphere_5000_ms``: 5,000 points on a sphere's surface (every point
  on the hull: the hard case), same baseline.
* ``matrix_from_quat_1000_us`` / ``_1_us``: rotation matrices of 1,000 (one)
  quaternions, ours (scipy's ``Rotation``); baseline: the closed-form
  numpy formula (``sarw_testkit/quat_numpy.py``).
* ``quat_rotate_1000_us``: 1,000 vectors by 1,000 quaternions, ours (scipy's
  ``apply``); baseline: the same closed-form numpy formula.
* ``quat_multiply_1000_us``, ``quat_from_matrix_1000_us``, ``quat_slerp_1000_us``:
  ours (numpy); baseline: scipy's ``Rotation`` (``r0 * exp(t log(r0^-1 r1))`` through rotation vectors
  for the slerp), the peer a user would reach for.

``ratio`` is baseline over ours (above 1: ours is faster). Each figure is the
best of 40 short runs, taken in turns with its baseline. Run: ``.venv/bin/python tools/bench/geometry.py``.
"""

from __future__ import annotations

import json
import os
import timeit
from collections.abc import Callable

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from trimesh.nsphere import minimum_nsphere  # noqa: E402

from sarw_edge.data.models import load_game_models  # noqa: E402
from sarw_edge.geometry import quaternions as q  # noqa: E402
from sarw_edge.holograms.sphere import minimal_sphere  # noqa: E402
from sarw_testkit import quat_numpy  # noqa: E402


def compare(
    name: str, ours: Callable[[], object], baseline: Callable[[], object], number: int, unit: str, **extra: object
) -> None:
    """One line: seconds per call of ``ours`` and ``baseline``, each the best of
    40 short runs taken in turns (a shared machine interrupts some runs; the
    fastest is the undisturbed figure, and both meet the same load)."""
    scale = {"ms": 1e3, "us": 1e6}[unit]
    ours()
    baseline()
    a = b = float("inf")
    for _ in range(40):
        a = min(a, timeit.timeit(ours, number=number) / number)
        b = min(b, timeit.timeit(baseline, number=number) / number)
    out = {"name": name, "value": round(a * scale, 3), "unit": unit, "baseline": round(b * scale, 3)}
    print(json.dumps({**out, "ratio": round(b / a, 2), **extra}), flush=True)


def main() -> None:
    models = load_game_models()
    hulls = [np.asarray(trimesh.Trimesh(m.vertices, m.faces).convex_hull.vertices) for m in models.values()]
    compare(
        "minimal_sphere_models_ms",
        lambda: [minimal_sphere(h) for h in hulls],
        lambda: [minimum_nsphere(h) for h in hulls],
        1,
        "ms",
        points=sum(len(h) for h in hulls),
    )
    rng = np.random.default_rng(0)
    shell = rng.normal(size=(5000, 3))
    shell /= np.linalg.norm(shell, axis=1, keepdims=True)
    compare("minimal_sphere_5000_ms", lambda: minimal_sphere(shell), lambda: minimum_nsphere(shell), 1, "ms")

    a = q.check_quat(rng.normal(size=(1000, 4)))
    b = q.check_quat(rng.normal(size=(1000, 4)))
    v = rng.normal(size=(1000, 3))
    t = rng.random(1000)
    m = quat_numpy.matrix_from_quat(a)
    r0, r1 = Rotation.from_quat(a), Rotation.from_quat(b)
    compare("matrix_from_quat_1000_us", lambda: q.matrix_from_quat(a), lambda: quat_numpy.matrix_from_quat(a), 10, "us")
    compare(
        "matrix_from_quat_1_us", lambda: q.matrix_from_quat(a[0]), lambda: quat_numpy.matrix_from_quat(a[0]), 200, "us"
    )
    compare("quat_rotate_1000_us", lambda: q.quat_rotate(a, v), lambda: quat_numpy.quat_rotate(a, v), 10, "us")
    compare(
        "quat_multiply_1000_us",
        lambda: q.quat_multiply(a, b),
        lambda: (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat(),
        10,
        "us",
    )
    compare(
        "quat_from_matrix_1000_us",
        lambda: q.quat_from_matrix(m),
        lambda: Rotation.from_matrix(m).as_quat(canonical=True),
        10,
        "us",
    )
    compare(
        "quat_slerp_1000_us",
        lambda: q.quat_slerp(a, b, t),
        lambda: (r0 * Rotation.from_rotvec((r0.inv() * r1).as_rotvec() * t[:, None])).as_quat(),
        10,
        "us",
    )


if __name__ == "__main__":
    main()
