"""A libqi (PyPI `qi` 3.1.5) client driving a robot the way NAOqi users do.

Usage: python3 nao_client.py tcp://HOST:PORT
Prints `RESULT ` and one JSON object (libqi's own log lines may come before): the services, the right knee's limits, how long a blocking kick took,
and the error a kick beyond the knee's limit raised.
"""

import json
import os
import sys
import time

import qi


def main():
    session = qi.Session()
    session.connect(sys.argv[1])
    result = {"services": sorted(s["name"] for s in session.services())}
    motion = session.service("ALMotion")
    result["limits"] = motion.getLimits("RKneePitch")
    motion.wakeUp()
    start = time.monotonic()
    motion.angleInterpolation(["RKneePitch"], [[1.2, 0.0]], [[0.4, 0.8]], True)
    result["kick_s"] = time.monotonic() - start
    try:
        motion.angleInterpolation(["RKneePitch"], [[2.5]], [[0.5]], True)
        result["out_of_limit_error"] = None
    except RuntimeError as e:
        result["out_of_limit_error"] = str(e)
    result["knee"] = motion.getAngles("RKneePitch", False)
    print("RESULT " + json.dumps(result), flush=True)
    # libqi's shutdown can linger; nothing is left to do.
    os._exit(0)


if __name__ == "__main__":
    main()
