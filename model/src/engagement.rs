//! The engagement models the program's tools and the simulator offer by name, with the
//! calibrated parameters (docs/adaptation.md).

use crate::infant::{Engagement, Frustration, Learning, RarelyRewarded, Steady};
use serde::{Deserialize, Serialize};

/// How the simulated infant's engagement responds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EngagementModel {
    /// Never changes.
    None,
    /// Gives up (a fiftieth of the rate) after 30 unrewarded movements in a row, until a
    /// reward or a minute's rest.
    RarelyRewarded,
    /// Frustration builds with unrewarded movements and eases with rewarded ones.
    Frustration,
    /// Kicks harder when reward is selective (up to 1.6 × the excess over the floor when half
    /// the movements are rewarded), and gives up like `rarely-rewarded`.
    Learning,
}

impl EngagementModel {
    /// Every model, in the order of the docs.
    pub const ALL: [EngagementModel; 4] = [
        EngagementModel::None,
        EngagementModel::RarelyRewarded,
        EngagementModel::Frustration,
        EngagementModel::Learning,
    ];

    /// The spelling on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            EngagementModel::None => "none",
            EngagementModel::RarelyRewarded => "rarely-rewarded",
            EngagementModel::Frustration => "frustration",
            EngagementModel::Learning => "learning",
        }
    }

    /// The model with the calibrated parameters (docs/adaptation.md).
    pub fn build(self) -> ModelEngagement {
        let gives_up = || RarelyRewarded::new(30, 0.02, 60.0);
        match self {
            EngagementModel::None => ModelEngagement::None(Steady),
            EngagementModel::RarelyRewarded => ModelEngagement::RarelyRewarded(gives_up()),
            EngagementModel::Frustration => {
                ModelEngagement::Frustration(Frustration::new(0.08, 0.5, 0.05))
            }
            EngagementModel::Learning => {
                ModelEngagement::Learning((Learning::new(0.6, 0.1), gives_up()))
            }
        }
    }
}

impl std::fmt::Display for EngagementModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for EngagementModel {
    type Err = String;

    fn from_str(text: &str) -> Result<EngagementModel, String> {
        EngagementModel::ALL
            .into_iter()
            .find(|m| m.name() == text)
            .ok_or_else(|| {
                format!("`{text}` is not an engagement model: none, rarely-rewarded, frustration or learning")
            })
    }
}

/// One of the engagement models `train` and `sim` offer, dispatched by a `match` rather than
/// a virtual call, since the simulated infant asks it several questions per movement.
#[derive(Debug, Clone, Copy)]
pub enum ModelEngagement {
    /// [`EngagementModel::None`].
    None(Steady),
    /// [`EngagementModel::RarelyRewarded`].
    RarelyRewarded(RarelyRewarded),
    /// [`EngagementModel::Frustration`].
    Frustration(Frustration),
    /// [`EngagementModel::Learning`].
    Learning((Learning, RarelyRewarded)),
}

/// Runs `$body` with `$e` bound to whichever model `$self` holds.
macro_rules! each_model {
    ($self:expr, $e:ident => $body:expr) => {
        match $self {
            ModelEngagement::None($e) => $body,
            ModelEngagement::RarelyRewarded($e) => $body,
            ModelEngagement::Frustration($e) => $body,
            ModelEngagement::Learning($e) => $body,
        }
    };
}

impl Engagement for ModelEngagement {
    #[inline]
    fn rate_factor(&self) -> f64 {
        each_model!(self, e => e.rate_factor())
    }
    #[inline]
    fn vigor(&self) -> f64 {
        each_model!(self, e => e.vigor())
    }
    #[inline]
    fn movement(&mut self, rewarded: bool) {
        each_model!(self, e => e.movement(rewarded))
    }
    #[inline]
    fn steady_for_s(&self) -> f64 {
        each_model!(self, e => e.steady_for_s())
    }
    #[inline]
    fn elapsed(&mut self, seconds: f64) {
        each_model!(self, e => e.elapsed(seconds))
    }
    #[inline]
    fn reset(&mut self) {
        each_model!(self, e => e.reset())
    }
}
