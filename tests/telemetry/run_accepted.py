#!/usr/bin/env python3
"""run_accepted.py RUN_JSON EXIT_CODE: is a `msvs run` stopped by SIGTERM after a few seconds a good run?

Accepted: exit 0 in CONVERGED, or exit 1 (the contract's "did not reach its goal" under
loop.exit_on_converged) with the JSON saying the signal stopped it while it was still working
(SERVOING or REFERENCE); and the recorder dropped nothing. A missing JSON, a missing field, a FAULT,
any other exit code: refused, with the reason.
"""
import json
import sys


def main() -> int:
    path, rc = sys.argv[1], int(sys.argv[2])
    try:
        with open(path, encoding="utf-8") as f:
            j = json.load(f)
        state, signal = j["state"], j["signal"]
        dropped = j["telemetry"]["record_dropped"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        print(f"FAIL: run JSON {path}: {type(e).__name__} {e}")
        return 1
    ok = (rc == 0 and state == "CONVERGED") or (rc == 1 and signal == "SIGTERM" and state in ("SERVOING", "REFERENCE"))
    if not ok:
        print(f"FAIL: msvs run exited {rc} in state {state} (signal {signal})")
        return 1
    if dropped != 0:
        print(f"FAIL: the recorder dropped {dropped} messages")
        return 1
    print(f"ok: exit {rc}, state {state}, signal {signal}, nothing dropped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
