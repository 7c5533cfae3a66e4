//! Which of the authors' layouts a team task uses: the simulated one of
//! the paper's tables, or the one of its hardware runs (Herding: a thick
//! wall; Delivery: four ground boxes and a no-fly zone for the drones).
//! Specs pick one with `env herding { variant = "hardware" }`.

/// A task's layout.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Variant {
    /// The simulated task.
    #[default]
    Sim,
    /// The hardware task's layout, same dynamics.
    Hardware,
}

impl Variant {
    /// The names a spec writes.
    pub const NAMES: [&'static str; 2] = ["sim", "hardware"];

    /// The variant a spec names, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "sim" => Some(Variant::Sim),
            "hardware" => Some(Variant::Hardware),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Variant::Sim => "sim",
            Variant::Hardware => "hardware",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for n in Variant::NAMES {
            assert_eq!(Variant::from_name(n).map(Variant::name), Some(n));
        }
        assert_eq!(Variant::from_name("Hardware"), None);
    }
}
