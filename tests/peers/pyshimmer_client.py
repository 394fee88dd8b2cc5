"""pyshimmer 1.0.0 as the client of a Shimmer3 on a serial port (tests/shimmer_pyshimmer.rs).

Usage: pyshimmer_client.py PORT RATE_HZ SENSORS PACKETS
SENSORS is a comma list of pyshimmer's ESensorGroup names (ACCEL_WR,GYRO,...).

Initialises (firmware version, status ACK off), sets the rate and the sensors, reads the
inquiry, streams until PACKETS packets arrived, stops, and prints one JSON object: the
firmware, the rate read back, the inquiry's rate and channels, every packet as
[timestamp, value, ...] in the inquiry's order, and the status updates seen.
"""
import json
import sys
import threading

from serial import Serial
from pyshimmer import ShimmerBluetooth, DEFAULT_BAUDRATE
from pyshimmer.dev.channels import ESensorGroup, EChannelType


def main():
    port, rate, sensors, wanted = sys.argv[1], float(sys.argv[2]), sys.argv[3], int(sys.argv[4])
    serial = Serial(port, DEFAULT_BAUDRATE, timeout=None)
    shim = ShimmerBluetooth(serial)
    shim.initialize()
    fw_type, fw_version = shim.get_firmware_version()
    shim.set_sampling_rate(rate)
    shim.set_sensors([ESensorGroup[s] for s in sensors.split(",")])
    inquiry_rate, buffer_size, channels = shim.get_inquiry()
    read_rate = shim.get_sampling_rate()
    packets, statuses = [], []
    enough = threading.Event()

    def on_packet(pkt):
        packets.append([pkt[c] for c in pkt.channels])
        if len(packets) >= wanted:
            enough.set()

    shim.add_stream_callback(on_packet)
    shim.add_status_callback(lambda s: statuses.append(s))
    shim.start_streaming()
    got = enough.wait(timeout=60)
    shim.stop_streaming()
    shim.shutdown()
    print(json.dumps({
        "firmware": [fw_type.name, fw_version.major, fw_version.minor, fw_version.rel],
        "rate": read_rate,
        "inquiry_rate": inquiry_rate,
        "channels": [c.name for c in channels],
        "packets": packets[:wanted] if got else packets,
        "statuses": len(statuses),
    }))


if __name__ == "__main__":
    main()
