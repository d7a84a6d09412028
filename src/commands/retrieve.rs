//! `supple retrieve`: TP-GMR. A model and the frames of a new situation (a CSV file laid
//! out as a demonstration's) give the output variables' conditional mean and covariance
//! at each row, written to a CSV file whole or not at all.

use super::{EXIT_INVALID, EXIT_OK};
use std::path::Path;
use supple_tpgmm::gmr::{input_variables, read_frames_csv, retrieve, trajectory_csv};

pub(super) fn cmd_retrieve(model: &Path, frames: &Path, input: &str, out: &Path) -> i32 {
    let m = match supple_tpgmm::TpGmm::load(model) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    let inputs = match input_variables(&m, input) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("error: --input {input}: {e}");
            return EXIT_INVALID;
        }
    };
    let data = match read_frames_csv(frames, &m, &inputs) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    let r = match retrieve(&m, &inputs, &data) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {}: {e}", frames.display());
            return EXIT_INVALID;
        }
    };
    if let Err(e) = supple_plugin_api::fs::write_atomic(out, trajectory_csv(&m, &data.t, &r).as_bytes()) {
        eprintln!("error: {e}");
        return super::EXIT_FAILURE;
    }
    let names: Vec<&str> = r.outputs.iter().map(|&c| m.variables[c].as_str()).collect();
    let ins: Vec<&str> = inputs.iter().map(|&c| m.variables[c].as_str()).collect();
    println!("retrieved {} steps of {} from {} into {}", data.len(), names.join(", "), ins.join(", "), out.display());
    EXIT_OK
}
