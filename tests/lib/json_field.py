#!/usr/bin/env python3
"""json_field.py FILE KEY [KIND]: print FILE's top-level KEY, or exit 1 naming what is wrong.

KIND: number (default; a finite number, never null), string, bool. A check that reads a value
through this cannot pass on a missing, null or non-finite one.
"""
import json
import math
import sys


def main() -> int:
    if len(sys.argv) not in (3, 4):
        print(__doc__, file=sys.stderr)
        return 2
    path, key = sys.argv[1], sys.argv[2]
    kind = sys.argv[3] if len(sys.argv) == 4 else "number"
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError) as e:
        print(f"json_field: {path}: {e}", file=sys.stderr)
        return 1
    if not isinstance(doc, dict) or key not in doc:
        print(f"json_field: {path}: no '{key}'", file=sys.stderr)
        return 1
    v = doc[key]
    ok = {
        "number": isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v),
        "string": isinstance(v, str),
        "bool": isinstance(v, bool),
    }.get(kind)
    if ok is None:
        print(f"json_field: unknown kind '{kind}'", file=sys.stderr)
        return 2
    if not ok:
        print(f"json_field: {path}: '{key}' is {json.dumps(v)}, not a {kind}", file=sys.stderr)
        return 1
    print(str(v).lower() if kind == "bool" else v)
    return 0


if __name__ == "__main__":
    sys.exit(main())
