//! A picture of a recorded scene (`/view/scene` of a reproduction) at a time, as SVG:
//!
//! cargo run -p supple-scene-view --example snapshot -- out/reproduce/reproduction.mcap 5.0 scene.svg
//!
//! (the time is seconds from the recording's first scene; the topic is `/view/scene`
//! unless a fourth argument names another).

use std::path::Path;
use supple_msgs::Msg;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        eprintln!("usage: snapshot RECORDING.mcap SECONDS OUT.svg [TOPIC]");
        std::process::exit(2);
    }
    let topic = args.get(4).map_or("/view/scene", String::as_str);
    let t: f64 = args[2].parse().unwrap_or_else(|_| {
        eprintln!("error: `{}`: expected the seconds from the first scene, e.g. 5.0", args[2]);
        std::process::exit(2)
    });
    let rec = supple_recording::read_recording(Path::new(&args[1])).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let Some(ti) = rec.topic(topic) else {
        let have: Vec<&str> = rec.topics.iter().map(|t| t.name.as_str()).collect();
        eprintln!("error: {} has no topic {topic}; it has {}", args[1], have.join(", "));
        std::process::exit(2)
    };
    let scenes: Vec<(u64, &supple_msgs::SceneUpdate)> = rec
        .of_topic(ti)
        .filter_map(|(t, m)| match m {
            Msg::SceneUpdate(s) => Some((t, s)),
            _ => None,
        })
        .collect();
    let Some(&(t0, _)) = scenes.first() else {
        eprintln!("error: {topic} holds no scene");
        std::process::exit(2)
    };
    let want = t0 + (t.max(0.0) * 1e9) as u64;
    let (at, scene) = scenes.iter().rev().find(|(ts, _)| *ts <= want).copied().unwrap_or(scenes[0]);
    let name = Path::new(&args[1]).file_name().map_or(args[1].clone(), |n| n.to_string_lossy().into_owned());
    let title = format!(
        "{name}, {topic} at {:.2} s: the arm, its stiffness, the forces, the model's Gaussians, the table",
        (at - t0) as f64 * 1e-9
    );
    let (centre, extent) = supple_scene_view::snapshot::framing(scene);
    let svg = supple_scene_view::snapshot::svg(scene, centre, extent, &title);
    std::fs::write(&args[3], svg).unwrap_or_else(|e| {
        eprintln!("error: cannot write {}: {e}", args[3]);
        std::process::exit(1)
    });
    println!("wrote {}", args[3]);
}
