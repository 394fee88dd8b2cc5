"""The other side of the LSL tests, in pylsl (whose wheel bundles liblsl).

outlet:  streams an IMU at a nominal rate in real time, the leg at rest (gravity on z)
         with half-sine kicks of known peaks added on z, so that |a| - g is the kick
         exactly; writes what it pushed (the LSL time of every kick's samples) as JSON.
         It can leave out samples (--gap-at-s) or go away and come back (--away-at-s:
         the outlet is destroyed and made again, with the same source id). SIGTERM
         writes what was pushed so far and ends it.
markers: subscribes to a marker stream and writes every marker with its LSL timestamp.

Both run inside the test's network namespace (unshare -n, only lo up, ResolveScope =
machine), so nothing leaves the machine.
"""

import argparse
import json
import math
import signal
import sys
import time

import pylsl

G = 9.80665


def kicks_of(args):
    """Kick start times (s from the first sample) and peaks, m/s^2, cycling the peaks."""
    peaks = [float(p) for p in args.peaks.split(",")]
    kicks = []
    t = args.first_kick_s
    i = 0
    while t + args.kick_s < args.seconds:
        kicks.append((t, peaks[i % len(peaks)]))
        t += args.every_s
        i += 1
    return kicks


def info_of(args):
    info = pylsl.StreamInfo(args.name, "Accelerometer", 6, args.rate, "float32", args.source_id)
    if not args.no_meta:
        channels = info.desc().append_child("channels")
        for label in ["AccX", "AccY", "AccZ"]:
            c = channels.append_child("channel")
            c.append_child_value("label", label)
            c.append_child_value("unit", args.units)
            c.append_child_value("type", "Accel")
        for label in ["GyrX", "GyrY", "GyrZ"]:
            c = channels.append_child("channel")
            c.append_child_value("label", label)
            c.append_child_value("unit", "deg/s")
            c.append_child_value("type", "Gyro")
    return info


def outlet(args):
    kicks = kicks_of(args)
    scale = 1.0 / G if args.units == "g" else 1.0
    out = pylsl.StreamOutlet(info_of(args))
    if args.wait_consumer_s > 0:
        out.wait_for_consumers(args.wait_consumer_s)
    n = int(args.seconds * args.rate)
    start = pylsl.local_clock() + 0.05
    pushed = {"rate": args.rate, "start": start, "kicks": [], "samples": 0}
    for t_kick, peak in kicks:
        pushed["kicks"].append({"t_start": start + t_kick, "peak": peak, "samples": []})
    def write_and_exit(*_):
        with open(args.out, "w") as f:
            json.dump(pushed, f)
        sys.exit(0)

    # Stopped early (the test is done with it): what was pushed so far.
    signal.signal(signal.SIGTERM, write_and_exit)
    gap = None
    if args.gap_at_s is not None:
        gap = (int(args.gap_at_s * args.rate), int((args.gap_at_s + args.gap_s) * args.rate))
    away = None
    if args.away_at_s is not None:
        away = (int(args.away_at_s * args.rate), int((args.away_at_s + args.away_s) * args.rate))
    k = 0
    for i in range(n):
        if away and i == away[0]:
            del out
            time.sleep(max(0.0, start + away[1] / args.rate - pylsl.local_clock() - 0.02))
            out = pylsl.StreamOutlet(info_of(args))
        if away and away[0] <= i < away[1]:
            continue
        t = i / args.rate
        stamp = start + t
        delay = stamp - pylsl.local_clock()
        if delay > 0:
            time.sleep(delay)
        z = 0.0
        while k < len(kicks) and t > kicks[k][0] + args.kick_s:
            k += 1
        if k < len(kicks) and kicks[k][0] <= t <= kicks[k][0] + args.kick_s:
            phase = (t - kicks[k][0]) / args.kick_s
            z = kicks[k][1] * math.sin(math.pi * phase)
            pushed["kicks"][k]["samples"].append([stamp, z])
        if gap and gap[0] <= i < gap[1]:
            continue
        out.push_sample([0.0, 0.0, (G + z) * scale, 0.0, 0.0, 0.0], stamp)
        pushed["samples"] += 1
    with open(args.out, "w") as f:
        json.dump(pushed, f)
    time.sleep(args.linger_s)


def markers(args):
    found = pylsl.resolve_byprop("name", args.name, timeout=args.resolve_s)
    if not found:
        raise SystemExit(f"no marker stream {args.name}")
    inlet = pylsl.StreamInlet(found[0], recover=False)
    info = inlet.info(timeout=5)
    got = {
        "type": info.type(),
        "channels": info.channel_count(),
        "format": info.channel_format(),
        "srate": info.nominal_srate(),
        "markers": [],
    }
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        try:
            sample, stamp = inlet.pull_sample(timeout=0.2)
        except pylsl.LostError:
            break
        if sample is not None:
            got["markers"].append([stamp, sample[0]])
            with open(args.out, "w") as f:
                json.dump(got, f)
    with open(args.out, "w") as f:
        json.dump(got, f)


def main():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="role", required=True)
    o = sub.add_parser("outlet")
    o.add_argument("--name", required=True)
    o.add_argument("--source-id", default="test-imu")
    o.add_argument("--rate", type=float, default=128.0)
    o.add_argument("--seconds", type=float, required=True)
    o.add_argument("--peaks", default="12,20,30")
    o.add_argument("--first-kick-s", type=float, default=1.0)
    o.add_argument("--every-s", type=float, default=2.0)
    o.add_argument("--kick-s", type=float, default=0.3)
    o.add_argument("--units", default="m/s^2")
    o.add_argument("--no-meta", action="store_true")
    o.add_argument("--gap-at-s", type=float)
    o.add_argument("--gap-s", type=float, default=0.5)
    o.add_argument("--away-at-s", type=float)
    o.add_argument("--away-s", type=float, default=3.0)
    o.add_argument("--wait-consumer-s", type=float, default=0.0)
    o.add_argument("--linger-s", type=float, default=0.5)
    o.add_argument("--out", required=True)
    m = sub.add_parser("markers")
    m.add_argument("--name", default="contingency-markers")
    m.add_argument("--seconds", type=float, required=True)
    m.add_argument("--resolve-s", type=float, default=20.0)
    m.add_argument("--out", required=True)
    args = p.parse_args()
    {"outlet": outlet, "markers": markers}[args.role](args)


if __name__ == "__main__":
    main()
