//! dvgc: compiles temporal-logic task specs (`.tl`) into decomposed Value
//! graphs. Data flows one way: text → [`spec`] (AST, checked) →
//! [`logic`] (normal form) → [`valtr`] (decomposition) → [`dvg`].

pub mod blob;
pub mod dvg;
pub mod gen;
pub mod logic;
pub mod quant;
pub mod solve;
pub mod spec;
pub mod valtr;

pub use dvg::{Dvg, NodeId, NodeKind};
pub use spec::{Source, Spec, SpecError};

use spec::ErrorKind;

/// Stack for the recursive passes. Nesting is bounded by
/// [`spec::MAX_NESTING`]; this covers the deepest accepted input in debug
/// builds (only the pages touched are committed).
const STACK_BYTES: usize = 256 << 20;

/// Runs `f` on a thread with a stack large enough for the deepest input
/// the parser accepts, whatever thread the caller is on.
fn with_stack<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|s| {
        match std::thread::Builder::new()
            .name("dvgc".into())
            .stack_size(STACK_BYTES)
            .spawn_scoped(s, f)
        {
            Ok(handle) => match handle.join() {
                Ok(v) => v,
                Err(panic) => std::panic::resume_unwind(panic),
            },
            Err(e) => panic!("cannot start the compiler thread: {e}"),
        }
    })
}

/// Parses and checks a whole `.tl` file.
pub fn parse_spec(source: &Source) -> Result<Spec, SpecError> {
    with_stack(|| spec::parse_spec(source))
}

/// Parses, checks and decomposes a `.tl` source.
/// Refuses a DVG with tableau groups (`valtr::tableau`) for VDPPO
/// training, and so for anything made of networks (a checkpoint's
/// evaluation, a blob with trained or random networks): the learner's
/// nodes are the Value Decomposition Rules' ones. The error points at the
/// subformula outside the rules' shapes. Exact DP solves such a spec on a
/// grid, and its composed policy, blob and rollouts run through ranked
/// members (`Kind::RankedReachAvoid`).
pub fn require_rules_nodes(spec: &Spec, dvg: &Dvg) -> Result<(), SpecError> {
    if !dvg.has_tableau_groups() {
        return Ok(());
    }
    let gap = dvg.rules_gaps.first();
    let span = gap.and_then(|g| g.span).unwrap_or(spec.formula.span);
    let (message, label, help) = match gap {
        Some(g) => (g.message.as_str(), g.label.as_str(), g.help.as_str()),
        None => (
            "the rules' decomposition of this formula comes back to an obligation",
            "decomposed by tableau groups",
            "",
        ),
    };
    Err(spec.error(
        ErrorKind::OutsideClass,
        span,
        format!("VDPPO trains the Value Decomposition Rules' nodes only: {message}"),
        label,
        Some(format!(
            "{help}; exact DP solves such a formula on a grid (`dvgc solve`, `dvgc compile` \
             without networks) (docs/spec-language.md)"
        )),
    ))
}

pub fn spec_to_dvg(source: &Source) -> Result<(Spec, Dvg), SpecError> {
    with_stack(|| {
        let spec = spec::parse_spec(source)?;
        let dvg = valtr::decompose(&spec)?;
        Ok((spec, dvg))
    })
}
