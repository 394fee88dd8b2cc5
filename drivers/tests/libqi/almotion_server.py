"""A libqi (PyPI `qi` 3.1.5) server hosting a fake ALMotion with NAOqi's signatures.

Usage: python3 almotion_server.py PORT [--dynamic-get-limits]
Prints `READY` once it listens on tcp://127.0.0.1:PORT, then `CALL ` and a JSON list per call
it receives, with the arguments as libqi decoded them (libqi's own log lines may come
between). Exits when standard input closes. With `--dynamic-get-limits` it binds
`getLimits::(m)` instead of NAOqi's `getLimits::(s)`, as a service written against libqi's
dynamic values may: a libqi client still calls it with a string.
"""

import json
import os
import sys

import qi

LIMITS = {"RKneePitch": [-0.103083, 2.120198, 6.40239, 1.0]}


def report(*call):
    print("CALL " + json.dumps(list(call)), flush=True)


class FakeMotion:
    @qi.bind(qi.Void, ())
    def wakeUp(self):
        report("wakeUp")

    @qi.bind(qi.Void, ())
    def rest(self):
        report("rest")

    @qi.bind(qi.Void, (qi.Dynamic, qi.Dynamic))
    def setStiffnesses(self, names, stiffnesses):
        report("setStiffnesses", names, stiffnesses)

    @qi.bind(qi.Dynamic, (qi.String,))
    def getLimits(self, name):
        report("getLimits", name)
        return [LIMITS[name]]

    @qi.bind(qi.Void, (qi.Dynamic, qi.Dynamic, qi.Dynamic, qi.Bool))
    def angleInterpolation(self, names, angles, times, absolute):
        report("angleInterpolation", names, angles, times, absolute)


class DynamicLimitsMotion(FakeMotion):
    @qi.bind(qi.Dynamic, (qi.Dynamic,))
    def getLimits(self, name):
        report("getLimits", name)
        return [LIMITS[name]]


def main():
    port = int(sys.argv[1])
    app = qi.Application(["almotion-server"])
    session = qi.Session()
    session.listenStandalone("tcp://127.0.0.1:%d" % port)
    dynamic = "--dynamic-get-limits" in sys.argv[2:]
    session.registerService("ALMotion", DynamicLimitsMotion() if dynamic else FakeMotion())
    print("READY", flush=True)
    sys.stdin.read()
    # libqi's shutdown can linger; nothing is left to do.
    os._exit(0)


if __name__ == "__main__":
    main()
