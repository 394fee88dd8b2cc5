use super::*;
use crate::shimmer::{Command, CrcMode, Device, DeviceConfig, MagChip, op};

/// A device and a decoder, the decoder told of every command the host sends.
struct Pair {
    device: Device,
    decoder: Decoder,
}

impl Pair {
    fn new() -> Pair {
        Pair {
            device: Device::new(DeviceConfig::new(MagChip::Ahtr)),
            decoder: Decoder::new(),
        }
    }

    /// Sends `command`, feeds the answer, returns the events as owned strings.
    fn send(&mut self, command: Command) -> Vec<String> {
        let mut out = Vec::new();
        self.device.feed(&command.to_bytes(), &mut out);
        self.decoder.expect(command.opcode());
        self.decode(&out)
    }

    fn decode(&mut self, bytes: &[u8]) -> Vec<String> {
        let mut events = Vec::new();
        let mut rest = bytes;
        loop {
            let n = self.decoder.push(rest);
            rest = &rest[n..];
            while let Some(e) = self.decoder.next_event() {
                events.push(format!("{e:?}"));
            }
            if rest.is_empty() {
                return events;
            }
        }
    }

    fn stream(&mut self, packets: u32) -> Vec<u8> {
        let layout = self.device.config.layout();
        let mut out = Vec::new();
        for k in 0..packets {
            let values: Vec<i32> = (0..layout.channels().len() as i32)
                .map(|c| c * 100 + k as i32)
                .collect();
            self.device.packet(
                &layout,
                0xFF_F000u32.wrapping_add(k * 640) & 0xFF_FFFF,
                &values,
                &mut out,
            );
        }
        out
    }

    fn start(&mut self) {
        let events = self.send(Command::Inquiry);
        assert!(
            events[0].starts_with("Response { command: 1, code: 2"),
            "{events:?}"
        );
        let layout = self.device.config.layout();
        self.decoder.set_layout(layout, self.device.config.divider);
        assert_eq!(self.send(Command::StartStreaming), ["Ack { command: 7 }"]);
    }
}

#[test]
fn a_session_of_commands_and_packets_decodes_unit_by_unit() {
    let mut p = Pair::new();
    assert_eq!(
        p.send(Command::StatusAckPrefix(false)),
        ["Ack { command: 163 }"]
    );
    let fw = p.send(Command::GetFirmwareVersion);
    assert_eq!(
        fw,
        ["Response { command: 46, code: 47, payload: [3, 0, 0, 0, 16, 0] }"]
    );
    p.start();
    let bytes = p.stream(5);
    let events = p.decode(&bytes);
    assert_eq!(events.len(), 5, "{events:?}");
    assert!(events[4].contains("timestamp: 16775680"), "{}", events[4]);
    assert_eq!(p.decoder.stats().packets, 5);
    assert_eq!(
        p.send(Command::SetSamplingRate(128)),
        ["Nack { command: 5 }"]
    );
    assert_eq!(p.send(Command::StopStreaming), ["Ack { command: 32 }"]);
}

#[test]
fn chunking_does_not_change_the_events() {
    let mut whole = Pair::new();
    whole.start();
    let mut bytes = whole.stream(12);
    let mut status = Vec::new();
    whole.device.status_packet(&mut status);
    let len = bytes.len() / 12;
    bytes.splice(2 * len..2 * len, status.iter().copied());
    let one = whole.decode(&bytes);
    for cut in [1, 2, 7, 13] {
        let mut p = Pair::new();
        p.start();
        let mut events = Vec::new();
        for chunk in bytes.chunks(cut) {
            events.extend(p.decode(chunk));
        }
        assert_eq!(events, one, "chunks of {cut}");
    }
}

#[test]
fn damage_costs_only_the_damaged_packets() {
    let mut p = Pair::new();
    p.start();
    let mut bytes = p.stream(20);
    let len = bytes.len() / 20;
    // From the end, so that each index is the undamaged stream's.
    bytes.insert(16 * len, 0x00); // a stray zero before packet 16
    bytes.drain(11 * len + 6..11 * len + 8); // two value bytes of packet 11 gone
    bytes[5 * len + 1] ^= 0x5A; // packet 5's timestamp
    let events = p.decode(&bytes);
    let packets: Vec<&String> = events.iter().filter(|e| e.starts_with("Packet")).collect();
    // Packet 5 is refused; packet 11 is taken with two bytes of packet 12 (no CRC can tell),
    // so packet 12 is lost; the stray zero costs nothing.
    assert_eq!(packets.len(), 18, "{events:#?}");
    assert!(packets[14].contains("values: [16, "), "{}", packets[14]);
    assert!(p.decoder.stats().corrupt >= 2);
    let s = p.decoder.stats();
    assert_eq!(s.unit_bytes + s.skipped_bytes, p.decoder.offset);
}

#[test]
fn in_crc_mode_a_flipped_value_is_refused() {
    let mut p = Pair::new();
    assert_eq!(
        p.send(Command::SetCrcMode(CrcMode::Two)),
        ["Ack { command: 139 }"]
    );
    p.decoder.set_crc(CrcMode::Two);
    p.start();
    let mut bytes = p.stream(6);
    let len = bytes.len() / 6;
    bytes[2 * len + 6] ^= 0x01;
    let events = p.decode(&bytes);
    assert_eq!(events.iter().filter(|e| e.starts_with("Packet")).count(), 5);
    assert!(
        events.iter().any(|e| e.contains("reason: Crc")),
        "{events:?}"
    );
}

#[test]
fn unsolicited_status_with_and_without_the_prefix() {
    let mut p = Pair::new();
    let mut out = Vec::new();
    p.device.status_packet(&mut out);
    assert_eq!(out[0], op::ACK);
    assert_eq!(p.decode(&out), ["Status { status: 32 }"]);
    p.send(Command::StatusAckPrefix(false));
    let mut out = Vec::new();
    p.device.status_packet(&mut out);
    assert_eq!(p.decode(&out), ["Status { status: 32 }"]);
    let battery = p.send(Command::GetBattery);
    assert_eq!(
        battery,
        ["Response { command: 149, code: 148, payload: [109, 10, 64] }"]
    );
}

#[test]
fn stray_bytes_are_skipped_and_reported_once() {
    let mut p = Pair::new();
    let events = p.decode(&[0x11, 0x22, 0xFE, 0x00, 0x33]);
    assert!(events.is_empty());
    p.decoder.finish();
    let events = p.decode(&[]);
    assert_eq!(events, ["Skipped { offset: 0, len: 5 }"]);
}
