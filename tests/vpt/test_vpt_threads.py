"""VPT workers run numeric code on one thread (threadpoolctl), and importing
the node (the lockstep study imports every kind) changes nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from sarw_testkit.procs import REPO

PROBE = """
import json, os
before = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
from threadpoolctl import threadpool_info
import sarw_edge.kinds.vpt_worker as w
after_import = [i["num_threads"] for i in threadpool_info()]
env_after = {k: os.environ.get(k) for k in before}
n = w.limit_blas_threads()
print(json.dumps({"env": [before, env_after], "import": after_import, "pools": n,
                  "limited": [i["num_threads"] for i in threadpool_info()]}))
"""


def test_a_worker_limits_blas_to_one_thread_and_its_import_does_not() -> None:
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, cwd=REPO, capture_output=True, text=True, timeout=120, check=True
    )
    got = json.loads(out.stdout.strip().splitlines()[-1])
    before, after = got["env"]
    assert before == after  # importing the node kind set nothing
    assert got["pools"] >= 1 and len(got["import"]) == got["pools"]
    assert got["limited"] == [1] * got["pools"]
