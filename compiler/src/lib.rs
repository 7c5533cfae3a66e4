//! dvgc: compiles temporal-logic task specs (`.tl`) into decomposed Value
//! graphs. Data flows one way: text → [`spec`] (AST, checked) →
//! [`logic`] (normal form) → [`valtr`] (decomposition) → [`dvg`].

pub mod dvg;
pub mod gen;
pub mod logic;
pub mod spec;
pub mod valtr;

pub use dvg::{Dvg, NodeId, NodeKind};
pub use spec::{parse_spec, Source, Spec, SpecError};

/// Parses, checks and decomposes a `.tl` source.
pub fn spec_to_dvg(source: &Source) -> Result<(Spec, Dvg), SpecError> {
    let spec = parse_spec(source)?;
    let dvg = valtr::decompose(&spec)?;
    Ok((spec, dvg))
}
