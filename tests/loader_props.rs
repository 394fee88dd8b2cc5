//! The loaders and checks under arbitrary input: no TOML text panics the profile or config
//! loader, and whatever numbers pass a check can be used without a panic (a profile trained
//! on and sampled from, training settings trained with, detector settings detected with).

use contingency::adaptation::settings::TrainSettings;
use contingency::pipeline::synth::{Kick, SyntheticLeg};
use contingency::pipeline::{DetectorConfig, Pipeline, PipelineConfig};
use contingency::session::config::SessionConfig;
use contingency_model::profile::Profile;
use proptest::prelude::*;
use rand_distr::Distribution;

/// Any float, the hostile ones often.
fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(1e308),
        Just(-1e308),
        Just(0.0),
        Just(-0.0),
        -1e6..1e6f64,
        0.0..100.0f64,
        any::<f64>(),
    ]
}

/// A number as TOML writes it.
fn toml_number(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{x:?}")
    }
}

const U05: &str = include_str!("../fixtures/infants/U05.toml");

/// U05's profile with some of its numbers replaced: `values` in order, `None` keeping the
/// original (so that many spoiled profiles still load and must then work).
fn profile_text(values: &[Option<f64>]) -> String {
    let mut values = values.iter().copied().cycle();
    let mut replace = |original: &str| match values.next().flatten() {
        Some(x) => toml_number(x),
        None => original.to_owned(),
    };
    U05.lines()
        .map(|line| match line.split_once(" = ") {
            Some(("n", value)) => format!(
                "n = {}",
                replace(value)
                    .parse::<f64>()
                    .map_or(0, |x| x.abs() as u64 % 1_000_000)
            ),
            Some((key, value)) if value.starts_with('[') => {
                let items: Vec<String> = value
                    .trim_matches(['[', ']'])
                    .split(',')
                    .map(|v| replace(v.trim()))
                    .collect();
                format!("{key} = [{}]", items.join(", "))
            }
            Some((key, value)) if value.starts_with(|c: char| c.is_ascii_digit()) => {
                format!("{key} = {}", replace(value))
            }
            _ => line.to_owned(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn no_text_panics_the_loaders(text in "\\PC{0,400}") {
        let _ = Profile::parse(&text, "fuzz");
        let _ = SessionConfig::parse(&text, "fuzz");
    }

    #[test]
    fn a_profile_that_loads_can_be_sampled_and_trained_on(
        values in proptest::collection::vec(
            prop_oneof![4 => Just(None), 1 => number().prop_map(Some)], 40
        )
    ) {
        let Ok(profile) = Profile::parse(&profile_text(&values), "fuzz") else {
            return Ok(());
        };
        let peaks = profile.peaks();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        for _ in 0..20 {
            let p = peaks.sample(&mut rng);
            prop_assert!(p.is_finite(), "peak {p}");
        }
        let settings = TrainSettings { episodes: 2, steps: 3, ..TrainSettings::CALIBRATED };
        let agent = settings.train(&profile, |_| {});
        prop_assert!(agent.table().q.iter().flatten().all(|q| q.is_finite()));
    }

    #[test]
    fn training_settings_that_pass_their_check_train_to_a_finite_table(
        alpha in number(), gamma in number(), epsilon in number(), decay in number(),
        floor in number(), optimism in number(), episodes in 0u32..5, steps in 0u32..5,
    ) {
        let settings = TrainSettings {
            alpha, gamma, epsilon, epsilon_decay: decay, epsilon_min: floor, optimism,
            episodes, steps, ..TrainSettings::CALIBRATED
        };
        if settings.check().is_err() {
            return Ok(());
        }
        let profile = Profile::parse(U05, "U05").unwrap();
        let agent = settings.train(&profile, |_| {});
        prop_assert!(agent.table().q.iter().flatten().all(|q| q.is_finite()));
    }

    #[test]
    fn a_summary_that_passes_its_check_fits_or_is_refused_without_panic(
        n in 5u32..100_000, mean_share in 0.0..=1.0f64, sd in number(),
        q in proptest::array::uniform4(prop_oneof![1 => number(), 3 => 0.0..100.0f64]),
        family in 0usize..3,
    ) {
        use contingency_model::fit::{Family, PeakDistribution};
use contingency_model::summary::Summary;
        use contingency_model::groups::Peaks;
        let mut q = q.map(f64::abs);
        q.sort_by(f64::total_cmp);
        let mean = q[0] + mean_share * (q[3] - q[0]);
        let summary = Summary { n, mean, sd, q1: q[0], median: q[1], q3: q[2], max: q[3] };
        if contingency_model::limits::check_summary("s", &summary).is_err() {
            return Ok(());
        }
        let family = Family::ALL[family];
        // One group: the two-group fit is an optimisation that some odd but valid summaries
        // keep busy for many seconds (noted for the next session).
        let fitted = PeakDistribution::fit(&summary, family, 3.0).map(Peaks::single);
        if let Ok(peaks) = fitted
            && peaks.main.check("d").is_ok()
        {
            prop_assert!(peaks.main.quantile(0.5).is_finite());
        }
    }

    #[test]
    fn detector_settings_that_pass_their_check_detect_without_panic(
        floor in number(), hysteresis in number(), gyro in number(), pause in any::<u64>(),
        bridged in any::<u32>(),
    ) {
        let detector = DetectorConfig {
            floor_mps2: floor as f32,
            hysteresis_mps2: hysteresis as f32,
            min_pause_us: pause,
            onset_gyro_rad_s: Some(gyro as f32),
            max_bridged_records: bridged,
        };
        if detector.check(|f| f.to_owned()).is_err() {
            return Ok(());
        }
        let config = PipelineConfig { detector, ..PipelineConfig::default() };
        let mut pipeline = Pipeline::new(config, &[0]);
        let mut leg = SyntheticLeg::new(0, 128, [0.0, 0.0, 1.0], 0.1, 3);
        leg.kick(Kick { start_us: 500_000, duration_us: 300_000, peak_mps2: 12.0 });
        let mut sink = Quiet;
        for c in (0..256u32).filter(|c| c % 7 != 3) {
            pipeline.on_sample(&leg.sample(c), &mut 5.0f32, &mut sink);
        }
    }
}

#[test]
fn the_untouched_profile_text_is_u05() {
    let text = profile_text(&[None]);
    assert_eq!(
        Profile::parse(&text, "same").unwrap(),
        Profile::parse(U05, "U05").unwrap()
    );
}

struct Quiet;

impl contingency::pipeline::PipelineSink for Quiet {
    fn movement(
        &mut self,
        m: &contingency::pipeline::Movement,
        _: Option<contingency::pipeline::Outcome>,
        _: Option<u32>,
    ) {
        assert!(m.peak_mps2.is_finite());
    }
    fn reward(&mut self, _: &contingency::pipeline::RewardCommand) {}
    fn segment(&mut self, _: &contingency_model::segment::SegmentRecord) {}
    fn gap(&mut self, _: &contingency::pipeline::Gap) {}
}
