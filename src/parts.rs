//! supple's optional parts (cargo features), what this build holds of them, and what a
//! command line or a pipeline asks for that it does not: a first build leaves out Zenoh
//! and the live view (half of a release build's compile time), and whatever needs them
//! says which feature brings it instead of failing in some other way.

/// One optional part of supple.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// Zenoh: hosts, the Zenoh nodes, ROS 2's wire format, `supple topic` and `router`.
    Distributed,
    /// The live view over the Foxglove WebSocket protocol.
    Live,
    /// The lab's guided session in the terminal (`supple teach`, ratatui).
    Lab,
}

impl Part {
    /// The cargo feature that builds it.
    pub fn feature(self) -> &'static str {
        match self {
            Part::Distributed => "distributed",
            Part::Live => "live",
            Part::Lab => "lab",
        }
    }

    /// How to get a build that holds it.
    pub fn how_to_build(self) -> String {
        let f = self.feature();
        format!("a build with supple's `{f}` feature: `cargo run --release --features {f} -- …` (or `--features full`)")
    }

    /// The message for `what` (a flag, a command, a pipeline's section) in a build without it.
    pub fn needed_by(self, what: &str) -> String {
        format!("{what} needs supple's `{}` part, which this build leaves out; expected {}", self.feature(), self.how_to_build())
    }
}

/// Which optional parts a build holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Parts {
    /// Zenoh (the `distributed` feature).
    pub distributed: bool,
    /// The live view (the `live` feature).
    pub live: bool,
    /// The guided session (the `lab` feature).
    pub lab: bool,
}

impl Parts {
    /// What this build holds.
    pub const BUILT: Parts = Parts { distributed: cfg!(feature = "distributed"), live: cfg!(feature = "live"), lab: cfg!(feature = "lab") };

    /// Whether the build holds `part`.
    pub fn has(self, part: Part) -> bool {
        match part {
            Part::Distributed => self.distributed,
            Part::Live => self.live,
            Part::Lab => self.lab,
        }
    }

    /// The first of `asked` (a part, and what asks for it) this build does not hold, as
    /// the message to print.
    pub fn refuse<'a>(self, asked: impl IntoIterator<Item = (Part, &'a str)>) -> Result<(), String> {
        match asked.into_iter().find(|(p, _)| !self.has(*p)) {
            Some((p, what)) => Err(p.needed_by(what)),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_a_build_leaves_out_is_refused_with_the_feature_that_brings_it() {
        let none = Parts { distributed: false, live: false, lab: false };
        let e = none.refuse([(Part::Live, "--live")]).unwrap_err();
        assert_eq!(
            e,
            "--live needs supple's `live` part, which this build leaves out; expected a build with supple's `live` feature: \
             `cargo run --release --features live -- …` (or `--features full`)"
        );
        let e = none.refuse([(Part::Distributed, "--host control"), (Part::Live, "--live")]).unwrap_err();
        assert!(e.starts_with("--host control needs supple's `distributed` part"), "{e}");
        let only_live = Parts { distributed: false, live: true, lab: false };
        assert!(only_live.refuse([(Part::Live, "--live")]).is_ok());
        assert!(only_live.refuse([(Part::Live, "--live"), (Part::Distributed, "`supple topic`")]).unwrap_err().contains("`distributed`"));
        assert!(none.refuse([]).is_ok());
    }
}
