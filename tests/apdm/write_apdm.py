"""Writes an APDM Opal recording of synthetic infant kicks, in the layout the APDM software
writes (file format 5), with h5py: `/Sensors/<case id>/{Accelerometer, Gyroscope,
Magnetometer, Temperature, Time}`, `/Sensors/<case id>/Configuration` with the attributes
`Label 0` (fixed-length, padded with NUL bytes) and `Sample Rate`, and the groups `Processed`
and `Annotations` beside `Sensors`.

Two sensors: "Right Foot" kicks with known peaks (|a| - g at the top of each kick) and has a
gap of missing samples; "Left Foot" kicks less. Prints, as JSON, what the file holds:
{"right": {"case_id", "peaks": [..], "t_peak_us": [..]}, "left": {...}}.

    python3 write_apdm.py OUT.h5 [--start-unix-s S] [--kicks N] [--seed K]
                              [--drop DATASET] [--left-label LABEL]
                              [--chunked] [--old-layout] [--libver earliest|v110|latest]

`--drop` leaves a dataset of the right foot out (a broken file); `--left-label` gives the
left sensor another label ("Right Foot" makes the label ambiguous). `--chunked` stores every
dataset in chunks compressed with gzip (Time shuffled first), as the APDM software may;
`--old-layout` writes file format 3's layout instead: `/<case id>/Calibrated/
{Accelerometers, Gyroscopes, Magnetometers}`, `/<case id>/Time`, the attributes on the case
group; `--libver` the HDF5 format's version bounds (`latest`: HDF5 2.0's newest layout).
"""

import argparse
import json

import h5py
import numpy as np

G = 9.80665
RATE = 128
KICK_S = 0.30


def kicks(rng, n, seconds):
    """Kick centres (sample indices, 3 s apart at least) and their peaks, m/s^2."""
    centres = np.arange(n) * (seconds * RATE // (n + 1)) + 2 * RATE
    peaks = np.round(rng.uniform(4.0, 40.0, n), 3)
    return centres.astype(int), peaks


def padded(size):
    """A fixed-length ASCII string type of `size` bytes, padded with NUL bytes."""
    tid = h5py.h5t.C_S1.copy()
    tid.set_size(size)
    tid.set_strpad(h5py.h5t.STR_NULLPAD)
    return h5py.Datatype(tid)


def store(group, name, data, chunked):
    """A dataset, in chunks compressed with gzip when `chunked`."""
    if chunked:
        rows = (min(256, len(data)),) + data.shape[1:]
        group.create_dataset(
            name, data=data, chunks=rows, compression="gzip", shuffle=name == "Time"
        )
    else:
        group.create_dataset(name, data=data)


def sensor(group, case_id, label, n_samples, t0_us, centres, peaks, gap, opts):
    """One sensor's datasets: gravity on z plus a half-sine kick on z at each centre, whose
    top sample is exactly g + peak; `gap` = (first, count) samples left out of every
    dataset, as a radio dropout leaves them out."""
    i = np.arange(n_samples)
    accel = np.zeros((n_samples, 3))
    accel[:, 2] = G
    gyro = np.zeros((n_samples, 3))
    half = int(KICK_S * RATE / 2)
    for c, p in zip(centres, peaks):
        k = np.arange(c - half, c + half + 1)
        shape = np.cos((k - c) / half * np.pi / 2)
        accel[k, 2] += p * shape
        gyro[k, 0] = 2.0 * shape
    accel[:, 0] += 0.05 * np.sin(i / 7.0)
    accel[centres, 0] = 0.0
    t = (t0_us + i * 1_000_000 // RATE).astype(np.uint64)
    keep = np.ones(n_samples, bool)
    if gap is not None:
        keep[gap[0] : gap[0] + gap[1]] = False
    s = group.create_group(case_id)
    mag = np.full((keep.sum(), 3), 30.0)
    if opts.old_layout:
        cal = s.create_group("Calibrated")
        store(cal, "Accelerometers", accel[keep], opts.chunked)
        store(cal, "Gyroscopes", gyro[keep], opts.chunked)
        store(cal, "Magnetometers", mag, opts.chunked)
        conf = s
    else:
        store(s, "Accelerometer", accel[keep], opts.chunked)
        store(s, "Gyroscope", gyro[keep], opts.chunked)
        store(s, "Magnetometer", mag, opts.chunked)
        store(s, "Temperature", np.full(keep.sum(), 31.5), opts.chunked)
        conf = s.create_group("Configuration")
    store(s, "Time", t[keep], opts.chunked)
    conf.attrs.create("Label 0", np.array(label.encode(), dtype="S32"), dtype=padded(32))
    conf.attrs["Sample Rate"] = np.uint16(RATE)
    conf.attrs["Case ID"] = np.bytes_(case_id.encode())
    return {"case_id": case_id, "peaks": peaks.tolist(), "t_peak_us": t[centres].tolist()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--start-unix-s", type=int, default=1_767_225_600)
    ap.add_argument("--kicks", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--drop")
    ap.add_argument("--left-label", default="Left Foot")
    ap.add_argument("--chunked", action="store_true")
    ap.add_argument("--old-layout", action="store_true")
    ap.add_argument("--libver", default="earliest")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    seconds = 4 * args.kicks
    n = seconds * RATE
    t0 = args.start_unix_s * 1_000_000
    with h5py.File(args.out, "w", libver=args.libver) as f:
        if args.old_layout:
            f.attrs["FileFormatVersion"] = np.int32(3)
            sensors = f
        else:
            f.attrs["FileFormatVersion"] = np.int32(5)
            sensors = f.create_group("Sensors")
            f.create_group("Processed")
            f.create_group("Annotations")
        right_c, right_p = kicks(rng, args.kicks, seconds)
        # The gap: two seconds missing between the first two kicks.
        gap = (int(right_c[0] + RATE // 2), 2 * RATE)
        right = sensor(
            sensors, "XI-000101", "Right Foot", n, t0, right_c, right_p, gap, args
        )
        left_c, left_p = kicks(rng, args.kicks // 4, seconds)
        left = sensor(
            sensors, "XI-000102", args.left_label, n, t0, left_c, left_p, None, args
        )
        if args.drop:
            del sensors["XI-000101"][args.drop]
    print(json.dumps({"right": right, "left": left}))


if __name__ == "__main__":
    main()
