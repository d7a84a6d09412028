//! The three stiffness estimators per component on the main job's data: Eq. (5)'s series
//! of each of the K = 5 components, from the demonstrations and the model of a run of
//! `pipelines/assembly.ron` (read as its fit stage reads them: 100 Hz, two frames).
//!
//!   cargo run --release -- run pipelines/assembly.ron          (once: writes out/assembly)
//!   cargo bench -p supple-tpgmm --bench estimators
//!   SUPPLE_BENCH_RUN=DIR cargo bench -p supple-tpgmm --bench estimators   (another run's folder)
//!
//! Without the run's folder it says so and measures nothing.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::PathBuf;
use supple_plugin_api::ComponentData;
use supple_stiffness::sdp::{sdp, Objective, SdpOptions};
use supple_tpgmm::fit_job::{read_mcap_demo, FitArgs, Select};
use supple_tpgmm::model::TpGmm;
use supple_tpgmm::stiffness::{component_series, ComponentSeries};
use supple_tpgmm::TaskData;

fn series() -> Option<Vec<ComponentSeries>> {
    let run = std::env::var("SUPPLE_BENCH_RUN")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../out/assembly"));
    let model = run.join("fit/model.ron");
    if !model.exists() {
        eprintln!(
            "{}: no main-job run here (run `cargo run --release -- run pipelines/assembly.ron` first); nothing measured",
            model.display()
        );
        return None;
    }
    // the fit stage's reading of the demonstrations (pipelines/assembly.ron)
    let args = FitArgs {
        components: "5".into(),
        select: Select::Bic,
        frames: 2,
        wrench_topic: "/load/spring".into(),
        frame_topics: vec!["/scene/leg".into()],
        sample_hz: Some(100.0),
        max_frame_age_s: Some(0.1),
        ..FitArgs::default()
    };
    let mut demos: Vec<PathBuf> = std::fs::read_dir(run.join("demos"))
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path().join("demo.mcap")))
        .filter(|f| f.exists())
        .collect();
    demos.sort();
    let mut data = TaskData::new(0, 2);
    for d in &demos {
        read_mcap_demo(d, &args, &mut data).unwrap();
    }
    let model = TpGmm::load(&model).unwrap();
    let s = component_series(&model, &data, args.force_vars).unwrap();
    eprintln!("{}: {} demonstrations, {} points, K = {}", run.display(), demos.len(), data.len(), s.len());
    Some(s)
}

fn bench(c: &mut Criterion) {
    let Some(series) = series() else { return };
    let mut g = c.benchmark_group("estimators");
    for (i, s) in series.iter().enumerate() {
        let data = ComponentData { offsets: &s.offsets, forces: &s.forces, weights: &s.weights, covariances: &s.covariances };
        // how each sdp solve went, once, beside the timings
        for (label, o) in
            [("sdp", SdpOptions::default()), ("sdp-spectral", SdpOptions { objective: Objective::Spectral, ..SdpOptions::default() })]
        {
            let r = sdp(&data, &o).unwrap();
            eprintln!(
                "component {i} {label}: {:?}, {} rounds, {} cuts, {} interior-point iterations",
                r.status, r.rounds, r.cuts, r.iterations
            );
        }
        g.bench_function(format!("component {i}/wls-higham"), |b| b.iter(|| supple_stiffness::wls_higham(black_box(&data)).unwrap()));
        g.bench_function(format!("component {i}/inverse-covariance"), |b| {
            b.iter(|| supple_stiffness::inverse_covariance(black_box(&data), 0.01).unwrap())
        });
        g.bench_function(format!("component {i}/sdp"), |b| b.iter(|| sdp(black_box(&data), &SdpOptions::default()).unwrap()));
        let spectral = SdpOptions { objective: Objective::Spectral, ..SdpOptions::default() };
        g.bench_function(format!("component {i}/sdp-spectral"), |b| b.iter(|| sdp(black_box(&data), &spectral).unwrap()));
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(300));
    targets = bench
}
criterion_main!(benches);
