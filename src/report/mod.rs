//! `contingency report`: what a session's record says to a researcher, from the record
//! alone. Did the infant kick more when kicks were rewarded than in the baseline, and less
//! again in extinction; where did the threshold go; were the data clean; how fast was the
//! reward. Several sessions of one infant get a longitudinal section.
//!
//! [`record`] reads a session directory, [`timeline`] puts a resumed session's runs on one
//! clock, [`outcome`] computes the numbers, [`figures`] draws them and [`page`] writes the
//! self-contained `report.html`.

pub mod figures;
pub mod outcome;
pub mod page;
pub mod record;
pub mod timeline;
