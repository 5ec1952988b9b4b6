"""A fake robot for the external problem's tests: reads the gains JSON on stdin, simulates
a damped second-order system ``x'' = -kp (x - 1) - kd x'`` for 300 steps, prints metrics
JSON. Every received JSON line is appended to the file named by ``FAKE_ROBOT_LOG``;
``FAKE_ROBOT_FAIL=1`` makes it exit 1 with a message on stderr."""

import json
import os
import sys

import numpy as np


def main() -> int:
    line = sys.stdin.read()
    log = os.environ.get("FAKE_ROBOT_LOG")
    if log:
        with open(log, "a", encoding="utf-8") as f:
            f.write(line.strip() + "\n")
    if os.environ.get("FAKE_ROBOT_SLEEP"):
        import time

        time.sleep(float(os.environ["FAKE_ROBOT_SLEEP"]))
    if os.environ.get("FAKE_ROBOT_FAIL") == "1":
        sys.stderr.write("motor driver fault on the left knee\n")
        return 1
    msg = json.loads(line)
    if msg["purpose"] != "episode":
        return 0  # apply the gains, run nothing
    kp, kd = float(msg["gains"]["kp"]), float(msg["gains"]["kd"])
    dt, x, v, err = 0.01, 0.0, 0.0, []
    for _ in range(300):
        v += dt * (-kp * (x - 1.0) - kd * v)
        x += dt * v
        err.append(x - 1.0)
    err = np.asarray(err)
    rms = float(np.sqrt(np.mean(err**2)))
    overshoot = float(max(0.0, -err.min()))
    print(json.dumps({"rms": rms, "overshoot": overshoot, "score": -rms - overshoot}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
