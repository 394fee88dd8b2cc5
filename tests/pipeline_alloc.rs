//! The per-sample path (ring, signal, detector, gate, segments) allocates nothing once built.
//! A counting global allocator sees every allocation of this test binary.

// The only unsafe code of the project: a global allocator must implement an unsafe trait.
#![allow(unsafe_code)]

use contingency::pipeline::synth::kicking_session;
use contingency::pipeline::{
    Movement, Outcome, Pipeline, PipelineConfig, PipelineSink, RewardCommand, SegmentRecord,
    SignalConfig, sample_ring,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards every call to the system allocator unchanged; it only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Counts what comes out, without storing it.
#[derive(Default)]
struct Tally {
    movements: u64,
    rewards: u64,
    segments: u64,
}

impl PipelineSink for Tally {
    fn movement(&mut self, _: &Movement, _: Option<Outcome>, _: Option<u32>) {
        self.movements += 1;
    }
    fn reward(&mut self, _: &RewardCommand) {
        self.rewards += 1;
    }
    fn segment(&mut self, _: &SegmentRecord) {
        self.segments += 1;
    }
    fn gap(&mut self, _: u16, _: u64, _: u32) {}
}

#[test]
fn the_steady_state_path_allocates_nothing_per_sample() {
    let samples = kicking_session(4, 600);
    let config = PipelineConfig {
        target_sensor: 0,
        signal: SignalConfig {
            lowpass_hz: Some(20.0),
            ..SignalConfig::default()
        },
        segment_us: 40_000_000,
        ..PipelineConfig::default()
    };
    let mut pipeline = Pipeline::new(config, &[0, 1, 2, 3]);
    let (mut tx, mut rx) = sample_ring(1024);
    let mut sink = Tally::default();
    let mut policy = 7.0f32;
    pipeline.start_contingency(0, 12, 7.0);

    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut robot_done_at = None;
    for chunk in samples.chunks(512) {
        for s in chunk {
            assert!(tx.push(*s));
        }
        while let Some(s) = rx.pop() {
            if robot_done_at.is_some_and(|t| s.t_us >= t) {
                pipeline.robot_done(s.t_us);
                robot_done_at = None;
            }
            let rewards = sink.rewards;
            pipeline.on_sample(&s, &mut policy, &mut sink);
            if sink.rewards > rewards {
                robot_done_at = Some(s.t_us + 1_200_000);
            }
        }
    }
    let allocated = ALLOCATIONS.load(Ordering::Relaxed) - before;

    assert!(sink.movements > 1500, "{}", sink.movements);
    assert!(sink.rewards > 100, "{}", sink.rewards);
    assert_eq!(sink.segments, 12);
    assert_eq!(allocated, 0, "allocations over {} samples", samples.len());
}
