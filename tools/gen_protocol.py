"""Regenerate protocols/schema.json, the golden vectors in protocols/vectors/ and the
tables at the end of protocols/SPEC.md.

Run after adding or changing a frame: ``.venv/bin/python tools/gen_protocol.py``.
``--check`` writes nothing and exits 1 when a file is stale or missing. The
content comes from :func:`sarw_edge.protocol.schema.generated_files` (the frame
registry and the example frames of :mod:`sarw_edge.protocol.examples`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sarw_edge.protocol.schema import generated_files, splice_spec

ROOT = Path(__file__).resolve().parent.parent / "protocols"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only report stale files (exit 1 if any)")
    args = ap.parse_args(argv)
    files = generated_files()
    spec = ROOT / "SPEC.md"
    files["SPEC.md"] = splice_spec(spec.read_text()).encode()  # its tables section is generated
    stale = [p for p, data in files.items() if not (ROOT / p).is_file() or (ROOT / p).read_bytes() != data]
    extra = [
        str(p.relative_to(ROOT))
        for p in sorted((ROOT / "vectors").glob("*"))
        if p.suffix in (".msgpack", ".json") and str(p.relative_to(ROOT)) not in files
    ]
    if args.check:
        for p in stale:
            print(f"stale: protocols/{p}")
        for p in extra:
            print(f"not generated: protocols/{p}")
        return 1 if stale or extra else 0
    for p in stale:
        (ROOT / p).parent.mkdir(parents=True, exist_ok=True)
        (ROOT / p).write_bytes(files[p])
        print(f"wrote protocols/{p}")
    for p in extra:
        (ROOT / p).unlink()
        print(f"removed protocols/{p}")
    print(f"{len(files)} files, {len(stale)} written, {len(extra)} removed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
