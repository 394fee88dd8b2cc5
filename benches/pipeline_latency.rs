//! Latency from pushing a threshold-crossing sample into the ring to the reward command being
//! available to the robot side, over two threads on two cores. Prints p50, p99 and max, and the
//! same for a bare round trip through the two rings without the pipeline (the floor).
//!
//! `cargo bench --bench pipeline_latency`

use contingency::pipeline::{
    ImuSample, Movement, Outcome, Pipeline, PipelineConfig, PipelineSink, RewardCommand,
    sample_ring,
};
use contingency_model::segment::SegmentRecord;
use std::time::{Duration, Instant};

const KICKS: usize = 20_000;
/// Quiet samples between kicks: enough for the movement to end (min pause 80 ms at 128 Hz).
const QUIET: u32 = 16;

/// Hands every reward to the robot side's ring.
struct ToRobot {
    tx: rtrb::Producer<RewardCommand>,
    fired: bool,
}

impl PipelineSink for ToRobot {
    fn movement(&mut self, _: &Movement, _: Option<Outcome>, _: Option<u32>) {}
    fn reward(&mut self, command: &RewardCommand) {
        let _ = self.tx.push(*command);
        self.fired = true;
    }
    fn segment(&mut self, _: &SegmentRecord) {}
    fn gap(&mut self, _: &contingency::pipeline::Gap) {}
}

fn sample(counter: u32, signal: f32) -> ImuSample {
    ImuSample {
        sensor_id: 0,
        counter,
        t_us: u64::from(counter) * 7812,
        accel: [0.0, 0.0, 9.806_65 + signal],
        gyro: [0.1, 0.0, 0.0],
    }
}

/// Runs `KICKS` kicks; `with_pipeline` false forwards each sample straight to the robot ring.
fn measure(with_pipeline: bool) -> Vec<Duration> {
    let (mut tx, mut rx) = sample_ring(1024);
    let (reward_tx, mut reward_rx) = rtrb::RingBuffer::<RewardCommand>::new(64);
    let processing = std::thread::spawn(move || {
        let config = PipelineConfig::default();
        let mut pipeline = Pipeline::new(config, &[0]);
        // Segments enough for every kick: the gate must stay open to the end.
        pipeline.start_contingency(0, 0, u32::MAX, 5.0);
        let mut sink = ToRobot {
            tx: reward_tx,
            fired: false,
        };
        let mut policy = 5.0f32;
        loop {
            match rx.pop() {
                Some(s) if with_pipeline => {
                    pipeline.on_sample(&s, &mut policy, &mut sink);
                    if sink.fired {
                        sink.fired = false;
                        pipeline.robot_done(s.t_us);
                    }
                }
                Some(s) => {
                    if s.accel[2] > 12.0 {
                        sink.reward(&RewardCommand {
                            trigger_us: s.t_us,
                            sensor_id: 0,
                            signal_mps2: 0.0,
                            threshold_mps2: 0.0,
                        });
                    }
                }
                None if rx.is_abandoned() => return,
                None => std::hint::spin_loop(),
            }
        }
    });
    let mut latencies = Vec::with_capacity(KICKS);
    let mut counter = 0u32;
    for _ in 0..KICKS {
        for _ in 0..QUIET {
            while !tx.push(sample(counter, 0.0)) {}
            counter += 1;
        }
        let start = Instant::now();
        while !tx.push(sample(counter, 8.0)) {}
        counter += 1;
        loop {
            if reward_rx.pop().is_ok() {
                latencies.push(start.elapsed());
                break;
            }
            std::hint::spin_loop();
        }
    }
    drop(tx);
    processing.join().expect("processing thread");
    latencies
}

fn report(name: &str, mut latencies: Vec<Duration>) {
    latencies.sort_unstable();
    let at = |q: f64| latencies[((latencies.len() - 1) as f64 * q) as usize];
    println!(
        "{name:<28} n={} p50={:>7.2?} p99={:>7.2?} max={:>7.2?}",
        latencies.len(),
        at(0.50),
        at(0.99),
        latencies[latencies.len() - 1]
    );
}

fn main() {
    // `cargo test --benches` runs bench binaries with `--bench` absent: keep that quick.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    report("ring only (floor)", measure(false));
    report("ring + pipeline", measure(true));
}
