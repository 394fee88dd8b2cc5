//! Planning a study before its first infant: a population of infants to draw virtual ones
//! from ([`population`]), the power of a design against the number of infants ([`plan`],
//! with the tests a lab applies in [`hypothesis`]), and the partition of that work into
//! shards that merge into exactly what one run writes ([`shard`]).

pub mod hypothesis;
pub mod plan;
pub mod population;
pub mod shard;

/// The built-in population (`fixtures/population.toml`): the paper's 8 infants with the
/// default response priors, what `contingency population` writes with its defaults.
pub const BUILT_IN_POPULATION: &str = include_str!("../../fixtures/population.toml");

impl population::Population {
    /// The built-in population; the file is checked by a test, so a broken one cannot ship.
    pub fn built_in() -> population::Population {
        population::Population::parse(BUILT_IN_POPULATION, "the built-in population")
            .unwrap_or_else(|e| panic!("{e}"))
    }
}
