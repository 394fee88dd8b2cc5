//! The posterior predictive check: the observed sessions' summaries against those of
//! sessions simulated from posterior draws under the same schedules.

use super::sessions::Session;
use serde::Serialize;

/// What is compared, of one session.
#[derive(Debug, Clone, PartialEq)]
struct Summaries {
    baseline_rate: f64,
    contingency_rate: f64,
    extinction_rate: Option<f64>,
    success_share: Vec<Option<f64>>,
    peaks: Option<[f64; 4]>,
}

/// The contingency peak quantiles compared.
const PEAK_QUANTILES: [f64; 4] = [0.25, 0.5, 0.75, 0.9];

impl Summaries {
    fn of(session: &Session) -> Summaries {
        let p = &session.phases;
        let per_segment = |from: f64, to: f64| {
            let n = session
                .movements
                .iter()
                .filter(|m| m.t_s >= from && m.t_s < to)
                .count();
            (to > from).then(|| n as f64 / ((to - from) / 40.0))
        };
        let mut peaks: Vec<f64> = session
            .movements
            .iter()
            .filter(|m| m.t_s >= p.contingency_s && m.t_s < p.contingency_end_s)
            .map(|m| m.peak)
            .collect();
        peaks.sort_by(f64::total_cmp);
        Summaries {
            baseline_rate: per_segment(0.0, p.baseline_end_s).unwrap_or(0.0),
            contingency_rate: per_segment(p.contingency_s, p.contingency_end_s).unwrap_or(0.0),
            extinction_rate: per_segment(p.contingency_end_s, session.end_s),
            success_share: session
                .segments
                .iter()
                .map(|s| (s.hits > 0).then(|| f64::from(s.successes) / f64::from(s.hits)))
                .collect(),
            peaks: (!peaks.is_empty()).then(|| PEAK_QUANTILES.map(|q| quantile(&peaks, q))),
        }
    }

    /// Each compared value by name, averaged over `sessions` where defined.
    fn pooled(sessions: &[Summaries]) -> Vec<(String, Option<f64>)> {
        let mean = |values: Vec<Option<f64>>| {
            let v: Vec<f64> = values.into_iter().flatten().collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let each = |f: &dyn Fn(&Summaries) -> Option<f64>| mean(sessions.iter().map(f).collect());
        let mut out = vec![
            ("baseline_rate".to_owned(), each(&|s| Some(s.baseline_rate))),
            (
                "contingency_rate".to_owned(),
                each(&|s| Some(s.contingency_rate)),
            ),
            ("extinction_rate".to_owned(), each(&|s| s.extinction_rate)),
            (
                "learning_ratio".to_owned(),
                each(&|s| (s.baseline_rate > 0.0).then(|| s.contingency_rate / s.baseline_rate)),
            ),
        ];
        for (i, q) in PEAK_QUANTILES.iter().enumerate() {
            let name = format!("peak_q{:02}", (q * 100.0).round());
            out.push((name, each(&|s| s.peaks.map(|p| p[i]))));
        }
        let segments = sessions
            .iter()
            .map(|s| s.success_share.len())
            .max()
            .unwrap_or(0);
        for k in 0..segments {
            let share = each(&|s| s.success_share.get(k).copied().flatten());
            out.push((format!("success_share_{k}"), share));
        }
        out
    }
}

/// The linear-interpolation quantile `q` of sorted `values`.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let Some(last) = sorted.len().checked_sub(1) else {
        return f64::NAN;
    };
    let at = q.clamp(0.0, 1.0) * last as f64;
    let (i, frac) = (at.floor() as usize, at.fract());
    let next = sorted[(i + 1).min(last)];
    sorted[i] + frac * (next - sorted[i])
}

/// One summary: observed, and as the posterior predicts it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// The observed value (mean over the sessions).
    pub observed: Option<f64>,
    /// The predictive median.
    pub median: f64,
    /// The predictive 90 % interval.
    pub ci90: [f64; 2],
    /// Share of simulated values at or below the observed one (near 0 or 1: the model does
    /// not reproduce it).
    pub p: Option<f64>,
}

/// The check of every summary, by name, in order.
pub type Predictive = serde_json::Map<String, serde_json::Value>;

/// Compares `observed` with `simulated`: one set of sessions per posterior draw.
pub fn check(observed: &[Session], simulated: &[Vec<Session>]) -> Predictive {
    let seen = Summaries::pooled(&observed.iter().map(Summaries::of).collect::<Vec<_>>());
    let predicted: Vec<Vec<(String, Option<f64>)>> = simulated
        .iter()
        .map(|set| Summaries::pooled(&set.iter().map(Summaries::of).collect::<Vec<_>>()))
        .collect();
    let mut out = Predictive::new();
    for (i, (name, value)) in seen.into_iter().enumerate() {
        let mut draws: Vec<f64> = predicted
            .iter()
            .filter_map(|p| p.get(i).and_then(|(_, v)| *v))
            .collect();
        if draws.is_empty() {
            continue;
        }
        draws.sort_by(f64::total_cmp);
        let p =
            value.map(|v| draws.iter().filter(|d| **d <= v).count() as f64 / draws.len() as f64);
        let check = Check {
            observed: value,
            median: quantile(&draws, 0.5),
            ci90: [quantile(&draws, 0.05), quantile(&draws, 0.95)],
            p,
        };
        out.insert(name, serde_json::to_value(check).unwrap_or_default());
    }
    out
}
