#!/usr/bin/env python3
"""The latency bench's Python peer: the whole job as a lab would write it, single-threaded
with blocking reads. It does the access point's handshake (identify, list sensors,
configure, time sync, start: docs/imu-protocol.md), reads the stream, parses each 68-byte
sample frame with `struct`, checks its CRC-32C with the `crc32c` package, and when the
rewarded sensor's |a| - g first crosses theta in a movement writes the pre-encoded qi
`angleInterpolation` Call to the robot's pty.

    lab_loop.py IMU_PTY ROBOT_PTY CALL_FILE THETA SENSOR_ID
"""
import os
import struct
import sys
import termios
import tty

import crc32c

SYNC = b"\xA7\x4F"
GRAVITY = 9.80665
SAMPLE, REPLY, DEVICE_LIST = 0x01, 0x03, 0x05


def frame(kind, payload):
    covered = SYNC + struct.pack("<BBH", 1, kind, len(payload)) + payload
    return covered + struct.pack("<I", crc32c.crc32c(covered))


def open_raw(path):
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)
    attrs = termios.tcgetattr(fd)
    attrs[6][termios.VMIN] = 1
    attrs[6][termios.VTIME] = 0
    termios.tcsetattr(fd, termios.TCSANOW, attrs)
    return fd


class Frames:
    """Frames from a blocking fd: resyncs on the sync bytes, drops a frame whose CRC fails."""

    def __init__(self, fd):
        self.fd = fd
        self.buf = b""

    def next(self):
        while True:
            start = self.buf.find(SYNC)
            if start < 0:
                self.buf = self.buf[-1:]
            else:
                self.buf = self.buf[start:]
                if len(self.buf) >= 6:
                    _, kind, length = struct.unpack_from("<BBH", self.buf, 2)
                    end = 6 + length + 4
                    if len(self.buf) >= end:
                        covered, crc = self.buf[: end - 4], self.buf[end - 4 : end]
                        if struct.unpack("<I", crc)[0] == crc32c.crc32c(covered):
                            self.buf = self.buf[end:]
                            return kind, covered[6:]
                        self.buf = self.buf[2:]
                        continue
            self.buf += os.read(self.fd, 4096)


def handshake(fd, frames):
    """The session flow; returns the sensors the access point lists."""
    os.write(fd, frame(0x81, struct.pack("<H", 1)))
    os.write(fd, frame(0x82, struct.pack("<H", 2)))
    sensors = []
    while not sensors:
        kind, payload = frames.next()
        if kind == DEVICE_LIST:
            count = payload[2]
            sensors = [struct.unpack_from("<H", payload, 3 + 5 * i)[0] for i in range(count)]
    configure = struct.pack("<HHB", 3, 128, len(sensors)) + struct.pack(f"<{len(sensors)}H", *sensors)
    os.write(fd, frame(0x83, configure))
    os.write(fd, frame(0x86, struct.pack("<HQ", 4, 1_767_225_600_000_000)))
    os.write(fd, frame(0x84, struct.pack("<H", 5)))
    while True:
        kind, payload = frames.next()
        if kind == REPLY and struct.unpack_from("<HBB", payload) == (5, 0x84, 0):
            return sensors


def main():
    imu_path, robot_path, call_file, theta, target = sys.argv[1:6]
    theta, target = float(theta), int(target)
    with open(call_file, "rb") as f:
        call = f.read()
    imu = open_raw(imu_path)
    robot = open_raw(robot_path)
    frames = Frames(imu)
    handshake(imu, frames)
    print("streaming", flush=True)
    above = False
    while True:
        kind, payload = frames.next()
        if kind != SAMPLE:
            continue
        sensor_id, _, _, _, ax, ay, az = struct.unpack_from("<HHIQ3f", payload)
        if sensor_id != target:
            continue
        signal = (ax * ax + ay * ay + az * az) ** 0.5 - GRAVITY
        if signal > theta and not above:
            os.write(robot, call)
        above = signal > theta


if __name__ == "__main__":
    main()
