//! Writes the seed corpora: the Motive 2.1 captures, and frames and model definitions of
//! the four versions with 0 to 4 rigid bodies, as the simulator encodes them; RDT records
//! and requests; an FRI measurement and command.

use natnet::{DataSet, FrameOfData, FrameTiming, ModelDef, RawSection, RigidBody, RigidBodyDef, Version};
use std::path::Path;

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus");
    let (nat, rdt) = (dir.join("natnet"), dir.join("rdt"));
    std::fs::create_dir_all(&nat).unwrap();
    std::fs::create_dir_all(&rdt).unwrap();
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/natnet-motive21");
    if let Ok(rd) = std::fs::read_dir(&shared) {
        for e in rd.flatten() {
            std::fs::copy(e.path(), nat.join(e.file_name())).unwrap();
        }
    }
    for (major, minor) in [(3, 0), (3, 1), (4, 0), (4, 1)] {
        let v = Version::new(major, minor, 0, 0);
        for n in 0..=4 {
            let empty = || RawSection { count: 0, payload: Vec::new() };
            let f = FrameOfData {
                frame_number: 1000 + n,
                marker_sets: Vec::new(),
                other_markers: vec![[0.1, 0.2, 0.3]; n as usize],
                rigid_bodies: (0..n)
                    .map(|i| RigidBody {
                        id: i,
                        position: [0.1 * i as f32, 1.5, -0.2],
                        orientation: [0.0, 0.0, 0.0, 1.0],
                        mean_marker_error: 0.0002,
                        params: 1,
                    })
                    .collect(),
                skeletons: empty(),
                assets: empty(),
                labeled_markers: Vec::new(),
                force_plates: empty(),
                devices: empty(),
                timing: FrameTiming {
                    timecode: 0,
                    timecode_subframe: 0,
                    timestamp: 1.5,
                    camera_mid_exposure: 100,
                    camera_data_received: 150,
                    transmit: 200,
                    precision_timestamp_secs: 0,
                    precision_timestamp_fractional_secs: 0,
                },
                params: 0,
            };
            std::fs::write(nat.join(format!("frame_{major}{minor}_{n}.bin")), f.to_datagram(v).unwrap()).unwrap();
        }
        let m = ModelDef {
            datasets: vec![DataSet::RigidBody(RigidBodyDef {
                name: "leg".into(),
                id: 1,
                parent_id: -1,
                offset: [0.0; 3],
                tail: 0i32.to_le_bytes().to_vec(),
            })],
        };
        std::fs::write(nat.join(format!("modeldef_{major}{minor}.bin")), m.to_datagram(v).unwrap()).unwrap();
    }
    for k in 1..=3usize {
        let r: Vec<u8> = (0..k)
            .flat_map(|i| {
                supple_netft::rdt::Record { rdt_sequence: i as u32 + 1, ft_sequence: 7, status: 0, counts: [1, -2, 3, -4, 5, -6] }.encode()
            })
            .collect();
        std::fs::write(rdt.join(format!("records_{k}.bin")), r).unwrap();
    }
    std::fs::write(
        rdt.join("start.bin"),
        supple_netft::rdt::Request { command: supple_netft::rdt::Command::StartRealTime, sample_count: 0 }.encode(),
    )
    .unwrap();
    let fri = dir.join("fri");
    std::fs::create_dir_all(&fri).unwrap();
    let mut m = supple_fri::packet::Measurement::default();
    m.interface.state = supple_fri::packet::State::Command;
    m.interface.quality = supple_fri::packet::Quality::Perfect;
    m.msr_jnt_pos = [0.1, -0.4, 0.2, 1.2, 0.0, -0.6, 0.3];
    let mut b = [0u8; supple_fri::packet::MEASUREMENT_LEN];
    m.encode(&mut b);
    std::fs::write(fri.join("measurement.bin"), b).unwrap();
    let mut c = [0u8; supple_fri::packet::COMMAND_LEN];
    supple_fri::packet::Command::default().encode(&mut c);
    std::fs::write(fri.join("command.bin"), c).unwrap();
    println!("seeds in {}", dir.display());
}
