//! A lab's session: the lab file that names its devices and plan (`file.rs`), the devices
//! checked (`check.rs`), the simulators that stand in for them (`rehearsal.rs`), the
//! session's state on disk with its kept demonstrations (`session.rs`), a demonstration's
//! summary from its recording (`summary.rs`), and what a demonstration's live figures
//! are made from while it records (`live.rs`). The pipelines it runs are RON files of
//! the lab's (`pipelines/lab/`); this module fills in their devices' addresses, so a lab
//! states each address once, in its lab file.
//!
//! The session's pipelines name their nodes as the lab's devices are named here: `lwr`
//! (the `fri` sink), `mocap` (`optitrack`), `ft` (`netft`), `load` (`load-compensation`),
//! and, when rehearsed, the simulators `krc` (`krc-sim`), `motive` (`natnet-server`) and
//! `ftsim` (`netft-sim`), and a reproduction's `policy` (`tpgmm-policy`).

pub mod check;
pub mod file;
pub mod live;
pub mod rehearsal;
pub mod session;
pub mod summary;

pub use file::{Lab, Take};

/// A string as RON writes it.
fn ron_str(s: &str) -> String {
    format!("{s:?}")
}

/// The `--set` overrides that put a lab's devices, calibration, payload and safe spring
/// into a session pipeline (its client nodes; when rehearsed, also its simulators).
pub fn device_overrides(lab: &Lab, rehearse: bool) -> Vec<String> {
    let (d, _) = lab.setup(rehearse);
    let calibration = format!("File({})", ron_str(&lab.calibration.display().to_string()));
    let (mass, com) = lab.payload;
    let mut o = arm_overrides(lab, rehearse);
    o.extend([
        format!("mocap.server={}", ron_str(&d.motive.server)),
        format!("mocap.local={}", ron_str(&d.motive.local.to_string())),
        match d.motive.multicast {
            Some(g) => format!("mocap.data=Multicast({})", ron_str(&g.to_string())),
            None => "mocap.data=FromServer".into(),
        },
        format!("mocap.calibration={calibration}"),
        format!("ft.sensor={}", ron_str(&d.netft.sensor)),
        format!("ft.calibration_page={}", d.netft.page.as_deref().map_or("None".into(), |p| format!("Some({})", ron_str(p)))),
        format!("load.payload_mass={mass:?}"),
        format!("load.payload_com=[{:?}, {:?}, {:?}]", com[0], com[1], com[2]),
    ]);
    if rehearse {
        let command = match d.motive.server.contains(':') {
            true => d.motive.server.clone(),
            false => format!("{}:1510", d.motive.server),
        };
        o.extend([
            format!("motive.command={}", ron_str(&command)),
            format!("motive.rate_hz={:?}", d.motive.rate_hz),
            format!("motive.calibration={calibration}"),
            format!("ftsim.listen={}", ron_str(&d.netft.sensor)),
            format!("ftsim.page={}", d.netft.page.as_deref().map_or("None".into(), |p| format!("Some({})", ron_str(p)))),
            format!("ftsim.rate_hz={:?}", d.netft.rate_hz),
        ]);
        if let Some(g) = d.motive.multicast {
            o.push(format!(
                "motive.data=Multicast(group: {}, interface: {}, ttl: 0)",
                ron_str(&g.to_string()),
                ron_str(&d.motive.local.to_string())
            ));
        }
    }
    o
}

/// The `--set` overrides of the arm alone (the `fri` sink's address, strategy and safe
/// spring; when rehearsed, the simulated KRC's): what the hold between demonstrations needs.
pub fn arm_overrides(lab: &Lab, rehearse: bool) -> Vec<String> {
    let (d, _) = lab.setup(rehearse);
    let mut o = vec![
        format!("lwr.listen={}", ron_str(&d.krc.listen.to_string())),
        format!("lwr.strategy={}", d.krc.strategy),
        format!("lwr.safe_stiffness={:?}", lab.safe_spring.0),
        format!("lwr.safe_damping={:?}", lab.safe_spring.1),
    ];
    if rehearse {
        o.extend([
            format!("krc.remote={}", ron_str(&d.krc.listen.to_string())),
            "krc.bind=\"127.0.0.1:0\"".into(),
            format!("krc.cycle_ms={:?}", d.krc.cycle_ms),
            format!("krc.strategy={}", d.krc.strategy),
        ]);
    }
    o
}

/// The overrides of one rehearsed demonstration: the rehearsal's `set` with the take's
/// situation, index and seed put in, and its per-take values.
pub fn rehearsal_overrides(lab: &Lab, take: &Take) -> Vec<String> {
    let seed = lab.rehearsal.seed.wrapping_mul(1000).wrapping_add(take.index as u64);
    let mut o: Vec<String> = lab
        .rehearsal
        .set
        .iter()
        .map(|s| s.replace("{situation}", &take.situation).replace("{take}", &take.take.to_string()).replace("{seed}", &seed.to_string()))
        .collect();
    for (key, values) in &lab.rehearsal.takes {
        if !values.is_empty() {
            o.push(format!("{key}={}", values[take.take % values.len()]));
        }
    }
    o
}

/// Parses overrides made here (an error names the override).
pub fn parse_overrides(set: &[String]) -> Result<Vec<supple_runtime::Override>, String> {
    set.iter().map(|s| supple_runtime::Override::parse(s)).collect()
}
