//! The simulators that stand in for a lab's devices when `supple lab check --rehearse`
//! runs: the simulated KRC (in command mode once the link is perfect, as after friStart),
//! the simulated Motive streaming each body of the lab at rest, the simulated Net F/T
//! reading the payload's weight, each on the rehearsal's loopback address. The session's
//! own rehearsal runs them as nodes of its pipelines instead, driven by the scene.

use super::file::Lab;
use supple_fri_sim::krc::{Krc, KrcConfig};
use supple_netft::simulator::{Drive, SimConfig, Simulator};
use supple_optitrack::server::{Motion, Server, ServerConfig, ServerData};

/// The running simulators; stopped when dropped.
pub struct Simulators {
    _krc: Krc,
    _motive: Server,
    _netft: Simulator,
}

/// Starts them on the rehearsal's addresses (an error names the one that did not start).
pub fn start(lab: &Lab) -> Result<Simulators, String> {
    let d = &lab.rehearsal.devices;
    let (urdf, payload) = &lab.rehearsal.urdf;
    let mut k = KrcConfig::new("127.0.0.1:0".parse().map_err(|_| "127.0.0.1:0")?, d.krc.listen, urdf.clone());
    k.payload = Some(payload.clone());
    k.cycle_s = d.krc.cycle_ms / 1000.0;
    k.strategy = match d.krc.strategy.as_str() {
        "CartesianImpedance" => supple_fri::packet::Strategy::CartesianImpedance,
        _ => supple_fri::packet::Strategy::JointImpedance,
    };
    let krc = Krc::start(k).map_err(|e| format!("the simulated KRC: {e}"))?;
    let command = supple_optitrack::client::server_addr(&d.motive.server).map_err(|e| format!("the simulated Motive: {e}"))?;
    let std::net::SocketAddr::V4(command) = command else { return Err("the simulated Motive: an IPv4 command address".into()) };
    let bodies: Vec<(String, i32)> = d.motive.bodies.iter().enumerate().map(|(i, b)| (b.clone(), i as i32 + 1)).collect();
    let n = bodies.len();
    let mut m = ServerConfig::new(command, d.motive.local, bodies);
    if let Some(g) = d.motive.multicast {
        m.data = ServerData::Multicast { group: g, interface: d.motive.local, ttl: 0 };
    }
    m.rate_hz = d.motive.rate_hz;
    // each body at rest, a metre apart, 1 m up in Motive's frame (Y up)
    let at_rest = move |_t: f64| (0..n).map(|i| Some(([i as f32, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]))).collect();
    let motive = Server::start(m, Motion::Signal(Box::new(at_rest))).map_err(|e| format!("the simulated Motive: {e}"))?;
    let sensor = supple_netft::client::sensor_addr(&d.netft.sensor).map_err(|e| format!("the simulated Net F/T: {e}"))?;
    let mut f = SimConfig::new(sensor);
    f.page = d
        .netft
        .page
        .as_deref()
        .map(|p| p.parse().map_err(|_| format!("the simulated Net F/T's page {p:?}: expected ip:port")))
        .transpose()?;
    f.rate_hz = d.netft.rate_hz;
    // the table on the wrist, untared: its weight along the sensor's −z
    let weight = lab.payload.0 * 9.81;
    let netft = Simulator::start(f, Drive::Signal(Box::new(move |_| [0.0, 0.0, -weight, 0.0, 0.0, 0.0])))
        .map_err(|e| format!("the simulated Net F/T: {e}"))?;
    Ok(Simulators { _krc: krc, _motive: motive, _netft: netft })
}
