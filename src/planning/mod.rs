//! Planning a study before its first infant: a population of infants to draw virtual ones
//! from ([`population`]), the power of a design against the number of infants ([`plan`],
//! with the tests a lab applies in [`hypothesis`]), and the partition of that work into
//! shards that merge into exactly what one run writes ([`merge`]).

pub mod hypothesis;
pub mod merge;
pub mod plan;
pub mod population;

pub use crate::adaptation::first_visit::BUILT_IN_POPULATION;
