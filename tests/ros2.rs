//! ROS 2 sees supple, and supple reads ROS 2, in rmw_zenoh's format: real `supple`
//! processes (a router and a pipeline) on loopback, and in this test a ROS-style node
//! written from the format alone (rmw_zenoh's `docs/design.md` and sources): it discovers
//! the pipeline's topics from their liveliness tokens, subscribes by the data key and
//! decodes `/lwr/tool` with its sequence numbers, and publishes `/ft/wrench` with
//! rmw_zenoh's attachments for the pipeline's `ros2-topic` source. supple's keys and
//! tokens are also read by an independent implementation (the `hiroz-protocol` crate).
//! Multicast scouting is off everywhere; every loop is bounded.

mod support;

use std::net::TcpStream;
use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use support::{finish, free_port, signal, start, text, tmp};
use zenoh::Wait;

const POSE_HASH: &str = "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8";
const WRENCH_HASH: &str = "RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77";
const POSE_DDS: &str = "geometry_msgs::msg::dds_::PoseStamped_";
const WRENCH_DDS: &str = "geometry_msgs::msg::dds_::WrenchStamped_";
const DOMAIN: u32 = 17;

/// A peer session as rmw_zenoh opens one: connected to the router, listening (here on
/// loopback), connecting by itself to the peers the router's gossip tells of (a router
/// does not forward between two peers: they meet directly), no multicast scouting.
fn ros_session(router: &str) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{router}\"]")).unwrap();
    c.insert_json5("listen/endpoints", &format!("[\"tcp/127.0.0.1:{}\"]", free_port())).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    zenoh::open(c).wait().unwrap()
}

/// Waits (bounded) until something listens on a loopback endpoint `tcp/127.0.0.1:P`.
fn wait_listening(endpoint: &str, bound: Duration) {
    let addr = endpoint.trim_start_matches("tcp/");
    let t0 = Instant::now();
    while TcpStream::connect(addr).is_err() {
        assert!(t0.elapsed() < bound, "nothing listens on {endpoint} after {bound:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// rmw_zenoh's attachment, read from the format: i64 LE sequence number, i64 LE source
/// timestamp, the GID's length 16 as one LEB128 byte, the 16 GID bytes.
fn attachment(a: &[u8]) -> (i64, i64, [u8; 16]) {
    assert_eq!(a.len(), 33, "an rmw_zenoh attachment is 33 bytes");
    assert_eq!(a[16], 0x10, "the GID's length, LEB128");
    (i64::from_le_bytes(a[..8].try_into().unwrap()), i64::from_le_bytes(a[8..16].try_into().unwrap()), a[17..].try_into().unwrap())
}

fn attachment_bytes(seq: i64, gid: [u8; 16]) -> Vec<u8> {
    let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_nanos() as i64;
    let mut a = seq.to_le_bytes().to_vec();
    a.extend_from_slice(&now.to_le_bytes());
    a.push(16);
    a.extend_from_slice(&gid);
    a
}

/// rmw_zenoh's GID of an entity: XXH3-128 of its token, low then high 64 bits, LE.
fn gid_of(token: &str) -> [u8; 16] {
    let h = xxhash_rust::xxh3::xxh3_128(token.as_bytes());
    let mut g = [0u8; 16];
    g[..8].copy_from_slice(&(h as u64).to_le_bytes());
    g[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
    g
}

fn pipeline(dir: &Path, seconds: f64) -> std::path::PathBuf {
    let urdf = support::root().join("urdf");
    let f = dir.join("ros.ron");
    std::fs::write(
        &f,
        format!(
            r#"Pipeline(
    name: "lwr_ros",
    clock: Wall(rate_hz: 200, duration_s: Some({seconds})),
    nodes: {{
        "push": (plugin: "signal", params: (shape: Sine, amplitude: [4.0, 0.0, 2.0, 0.0, 0.0, 0.0], frequency_hz: 0.5, frame_id: "base")),
        "lwr": (plugin: "lwr-sim", params: (urdf: "{u}/kuka_lwr4plus.urdf", payload: Some("{u}/table_payload.urdf"))),
        "ft": (plugin: "ros2-topic", params: (topic: "/ft/wrench", type: WrenchStamped)),
    }},
    links: ["push.out -> lwr.external"],
    recordings: [(file: "ros.mcap", ports: ["lwr.tool", "ft.out"])],
    ros2: (domain: {DOMAIN}),
)"#,
            u = urdf.display()
        ),
    )
    .unwrap();
    f
}

#[test]
fn a_ros_style_node_discovers_reads_and_feeds_a_pipeline_in_rmw_zenohs_format() {
    let dir = tmp("ros2", "graph");
    let router_ep = format!("tcp/127.0.0.1:{}", free_port());
    let router = start(&["router", "--listen", &router_ep]);
    wait_listening(&router_ep, Duration::from_secs(10));
    let file = pipeline(&dir, 8.0);
    let own = format!("tcp/127.0.0.1:{}", free_port());
    let out = dir.join("out");
    let run = start(&["run", file.to_str().unwrap(), "--connect", &router_ep, "--listen", &own, "--out", out.to_str().unwrap(), "--quiet"]);
    let ros = ros_session(&router_ep);

    // discovery: the tokens under @ros2_lv/<domain>
    let t0 = Instant::now();
    let tokens: Vec<String> = loop {
        let replies = ros.liveliness().get(format!("@ros2_lv/{DOMAIN}/**")).timeout(Duration::from_millis(500)).wait().unwrap();
        let mut keys = vec![];
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result() {
                keys.push(s.key_expr().as_str().to_string());
            }
        }
        if keys.iter().any(|k| k.contains("/MS/")) && keys.iter().filter(|k| k.contains("/MP/")).count() >= 2 {
            break keys;
        }
        if t0.elapsed() > Duration::from_secs(15) {
            let o = finish(run, Duration::from_secs(20)).0;
            panic!("the pipeline's tokens did not appear: {keys:?}; the run said: {}", text(&o.stderr));
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let parts_of = |k: &String| k.split('/').map(String::from).collect::<Vec<_>>();
    let tool = tokens.iter().find(|k| k.contains("/MP/") && k.contains("/%lwr%tool/")).expect("a publisher token of /lwr/tool");
    let p = parts_of(tool);
    assert_eq!(p.len(), 13, "{tool}");
    assert_eq!((p[0].as_str(), p[1].as_str(), p[5].as_str()), ("@ros2_lv", "17", "MP"), "{tool}");
    assert_eq!((p[6].as_str(), p[7].as_str(), p[8].as_str()), ("%", "%supple", "lwr"), "enclave, namespace, node: {tool}");
    assert_eq!((p[10].as_str(), p[11].as_str()), (POSE_DDS, POSE_HASH), "{tool}");
    let qos: Vec<&str> = p[12].split(':').collect();
    assert_eq!(qos.len(), 6, "{tool}");
    assert_eq!((qos[0], qos[1], qos[2]), ("1", "2", "1,10"), "reliable, volatile, keep last 10, written out: {tool}");
    let zid = p[2].clone();
    for node in ["push", "lwr", "ft"] {
        assert!(
            tokens.iter().any(|k| k.contains("/NN/") && k.ends_with(&format!("/%supple/{node}")) && k.contains(&zid)),
            "node {node}: {tokens:?}"
        );
    }
    let sub_token = tokens.iter().find(|k| k.contains("/MS/")).unwrap();
    assert!(sub_token.contains(&format!("/ft/%ft%wrench/{WRENCH_DDS}/{WRENCH_HASH}/")), "{sub_token}");

    // the independent implementation reads every token, and makes the same data key
    let format = hiroz_protocol::KeyExprFormat::default();
    for k in &tokens {
        let ke = zenoh::key_expr::KeyExpr::try_from(k.as_str()).unwrap();
        format.parse_liveliness(&ke).unwrap_or_else(|e| panic!("hiroz cannot read {k}: {e}"));
    }
    let ke = zenoh::key_expr::KeyExpr::try_from(tool.as_str()).unwrap();
    let data_key = format!("{DOMAIN}/lwr/tool/{POSE_DDS}/{POSE_HASH}");
    match format.parse_liveliness(&ke).unwrap() {
        hiroz_protocol::Entity::Endpoint(e) => {
            assert_eq!(e.topic, "/lwr/tool");
            assert_eq!(e.node.as_ref().unwrap().namespace, "/supple");
            assert_eq!(e.node.as_ref().unwrap().name, "lwr");
            assert_eq!(e.type_info.as_ref().unwrap().hash.to_rihs_string(), POSE_HASH);
            assert_eq!(format.topic_key_expr(&e).unwrap().to_string(), data_key);
        }
        other => panic!("{other:?}"),
    }

    // as rmw_zenoh's peers do, this one connects to the run's session (gossip): wait for
    // that link, so that what follows goes over the link that stays
    let t0 = Instant::now();
    while !ros.info().peers_zid().wait().any(|z| z.to_string() == zid) {
        assert!(t0.elapsed() < Duration::from_secs(10), "no direct link to the run's session {zid}");
        std::thread::sleep(Duration::from_millis(50));
    }

    // the subscriber: by the data key the token gave; every sample has rmw_zenoh's attachment
    let (tx, rx) = std::sync::mpsc::channel();
    let sub = ros
        .declare_subscriber(data_key.clone())
        .callback(move |s| {
            let _ = tx.send((s.payload().to_bytes().into_owned(), s.attachment().map(|a| a.to_bytes().into_owned())));
        })
        .wait()
        .unwrap();

    // the publisher: a ROS node `ft_driver` in `/test` announces /ft/wrench and sends
    // WrenchStamped with attachments, plus samples a ROS subscriber would drop
    let my_zid = ros.zid().to_string();
    let my_node = format!("@ros2_lv/{DOMAIN}/{my_zid}/0/0/NN/%/%test/ft_driver");
    let my_pub = format!("@ros2_lv/{DOMAIN}/{my_zid}/0/1/MP/%/%test/ft_driver/%ft%wrench/{WRENCH_DDS}/{WRENCH_HASH}/::,7:,:,:,,");
    let _n = ros.liveliness().declare_token(my_node).wait().unwrap();
    let _p = ros.liveliness().declare_token(my_pub.clone()).wait().unwrap();
    let gid = gid_of(&my_pub);
    let wrench_key = format!("{DOMAIN}/ft/wrench/{WRENCH_DDS}/{WRENCH_HASH}");
    let mut w = supple_msgs::WrenchStamped::default();
    w.wrench.force.x = 5.0;
    w.header.frame_id = "ft_sensor".into();
    let mut bad = supple_msgs::WrenchStamped::default();
    bad.wrench.force.x = -99.0;
    let bad_cdr = supple_msgs::Message::to_cdr(&bad);
    let mut sent = 0i64;
    for k in 0..150 {
        sent += 1;
        // every other one stamped by its publisher (kept), the others left at zero
        // (stamped on arrival)
        if k % 2 == 0 {
            w.header.stamp = supple_msgs::Time::from_nanos(SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_nanos() as i64);
        } else {
            w.header.stamp = supple_msgs::Time::default();
        }
        let good_cdr = supple_msgs::Message::to_cdr(&w);
        ros.put(wrench_key.clone(), good_cdr).attachment(attachment_bytes(sent, gid)).wait().unwrap();
        if k % 10 == 5 {
            // no attachment; supple's own 8-byte one; a cut one; another type hash
            ros.put(wrench_key.clone(), bad_cdr.clone()).wait().unwrap();
            ros.put(wrench_key.clone(), bad_cdr.clone()).attachment(7u64.to_le_bytes().to_vec()).wait().unwrap();
            ros.put(wrench_key.clone(), bad_cdr.clone()).attachment(attachment_bytes(1, gid)[..20].to_vec()).wait().unwrap();
            let other = format!("{DOMAIN}/ft/wrench/{WRENCH_DDS}/RIHS01_{}", "0".repeat(64));
            ros.put(other, bad_cdr.clone()).attachment(attachment_bytes(1, gid)).wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(10));
    }

    // `supple topic list --ros2` shows the graph as `ros2 topic list -t` does
    let list = finish(
        start(&[
            "topic",
            "list",
            "--ros2",
            "--ros2-domain",
            "17",
            "--connect",
            &router_ep,
            "--listen",
            &format!("tcp/127.0.0.1:{}", free_port()),
            "--json",
        ]),
        Duration::from_secs(20),
    )
    .0;
    assert!(list.status.success(), "{}", text(&list.stderr));
    let topics: serde_json::Value = serde_json::from_slice(&list.stdout).unwrap();
    let find =
        |name: &str| topics.as_array().unwrap().iter().find(|t| t["name"] == name).cloned().unwrap_or_else(|| panic!("{name} in {topics}"));
    assert_eq!(find("/lwr/tool")["types"], serde_json::json!(["geometry_msgs/msg/PoseStamped"]));
    assert_eq!(find("/lwr/tool")["publishers"], serde_json::json!(["/supple/lwr"]));
    assert_eq!(find("/ft/wrench")["publishers"], serde_json::json!(["/test/ft_driver"]));
    assert_eq!(find("/ft/wrench")["subscriptions"], serde_json::json!(["/supple/ft"]));

    // and `topic echo --ros2` reads the sequence numbers from rmw_zenoh's attachment
    let echo = start(&[
        "topic",
        "echo",
        "--ros2",
        "--ros2-domain",
        "17",
        "/lwr/tool",
        "--count",
        "3",
        "--json",
        "--connect",
        &router_ep,
        "--listen",
        &format!("tcp/127.0.0.1:{}", free_port()),
    ]);
    let echo = finish(echo, Duration::from_secs(20)).0;
    assert!(echo.status.success(), "{}", text(&echo.stderr));
    let lines: Vec<serde_json::Value> = text(&echo.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 3, "{}", text(&echo.stdout));
    for l in &lines {
        assert_eq!(l["type"], "geometry_msgs/msg/PoseStamped", "{l}");
        assert!(l["seq"].as_u64().is_some_and(|q| q > 0), "{l}");
    }

    drop(sub);
    let samples: Vec<(Vec<u8>, Option<Vec<u8>>)> = rx.try_iter().collect();
    let run = finish(run, Duration::from_secs(30)).0;
    assert!(run.status.success(), "{}", text(&run.stderr));
    signal(&router, "INT");
    let r = finish(router, Duration::from_secs(10)).0;
    assert!(r.status.success(), "the router stops on SIGINT: {}", text(&r.stderr));

    // what the subscriber got: PoseStamped, consecutive sequence numbers, the token's GID
    assert!(samples.len() > 100, "{} samples of /lwr/tool", samples.len());
    let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_nanos() as i64;
    let mut last: Option<i64> = None;
    for (payload, att) in &samples {
        let (seq, ts, g) = attachment(att.as_deref().expect("every sample has an attachment"));
        if let Some(l) = last {
            assert_eq!(seq, l + 1, "sequence numbers follow each other");
        }
        last = Some(seq);
        assert!((now - ts).abs() < 60_000_000_000, "the source timestamp is Unix time: {ts}");
        assert_eq!(g, gid_of(tool), "the GID is XXH3-128 of the publisher's token");
        assert_eq!(&payload[..4], &[0, 1, 0, 0], "CDR, little-endian");
        let pose = <supple_msgs::PoseStamped as supple_msgs::Message>::from_cdr(payload).unwrap();
        assert_eq!(pose.header.frame_id, "base");
        assert!((now - pose.header.stamp.as_nanos()).abs() < 60_000_000_000, "stamped in Unix time");
    }

    // what the pipeline's ros2-topic source took: the good samples only, counted
    let rec = supple_recording::read_recording(&out.join("ros.mcap")).unwrap();
    let ft = rec.topic("/ft/out").unwrap();
    let forces: Vec<f64> = rec
        .of_topic(ft)
        .map(|(_, m)| match m {
            supple_msgs::Msg::WrenchStamped(w) => w.wrench.force.x,
            other => panic!("{other:?}"),
        })
        .collect();
    assert!(forces.len() > 50, "{} samples of /ft/out", forces.len());
    assert!(forces.iter().all(|&f| f == 5.0), "none of the samples a ROS subscriber drops");
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("stats.json")).unwrap()).unwrap();
    let c = stats["nodes"].as_array().unwrap().iter().find(|n| n["node"] == "ft").unwrap()["counters"].clone();
    let (received, stamped) = (c["received"].as_u64().unwrap(), c["stamped_on_arrival"].as_u64().unwrap());
    assert!(received > 50 && stamped > 0 && stamped < received, "kept the publisher's stamp where it gave one: {c}");
    assert!(rec.of_topic(ft).all(|(_, m)| (now - m.header().stamp.as_nanos()).abs() < 60_000_000_000), "every stamp Unix time");
    // 15 × (none, 8 bytes, 20 bytes), and 15 of another hash (all, unless the router's
    // link to the run lost a few)
    let (b, h) = (c["bad_attachment"].as_u64().unwrap(), c["wrong_type_hash"].as_u64().unwrap());
    assert!((40..=45).contains(&b) && (12..=15).contains(&h), "{c}");
    assert_eq!(c["refused"].as_u64().unwrap(), 0, "{c}");
}

#[test]
fn ros2_sections_and_topics_are_checked_where_they_stand() {
    let dir = tmp("ros2", "checks");
    let f = dir.join("p.ron");
    let text_of = |ros2: &str, ft: &str| {
        format!(
            r#"Pipeline(
    name: "checks",
    clock: Wall(rate_hz: 100, duration_s: Some(1.0)),
    nodes: {{
        "gen": (plugin: "signal", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
        "ft": (plugin: "ros2-topic", params: (topic: "{ft}", type: WrenchStamped)),
    }},
    recordings: [(file: "r.mcap", ports: ["gen.out", "ft.out"])],
    {ros2}
)"#
        )
    };
    for (ros2, ft, says) in [
        (r#"ros2: (topics: ["/gen/nope"]),"#, "/ft/wrench", "ROS 2 topic `/gen/nope` is not an output of this pipeline"),
        (r#"ros2: (namespace: "supple"),"#, "/ft/wrench", "namespace `supple`"),
        (r#"ros2: (namespace: "/lab/arm-1"),"#, "/ft/wrench", "namespace `/lab/arm-1`"),
        (r#"ros2: (domain: 300),"#, "/ft/wrench", "a ROS domain id, a whole number 0 ..= 232"),
        (r#"ros2: (domian: 1),"#, "/ft/wrench", "unknown field `domian` in the `ros2` section"),
        (r#"ros2: (router: "localhost:7447"),"#, "/ft/wrench", "router `localhost:7447`"),
        ("", "ft/wrench", "ROS 2 topic `ft/wrench`: it does not start with `/`"),
        ("", "/ft/wr-ench", "part `wr-ench` is not letters, digits and `_`"),
    ] {
        std::fs::write(&f, text_of(ros2, ft)).unwrap();
        let o = finish(start(&["validate", f.to_str().unwrap()]), Duration::from_secs(10)).0;
        assert_eq!(o.status.code(), Some(2), "{ros2} {ft}");
        assert!(text(&o.stderr).contains(says), "{ros2} {ft}: {}", text(&o.stderr));
    }
    // two outputs ROS 2 would name alike
    std::fs::write(
        &f,
        r#"Pipeline(
    name: "alike",
    clock: Wall(rate_hz: 100, duration_s: Some(1.0)),
    nodes: {
        "a-b": (plugin: "signal", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
        "a_b": (plugin: "signal", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
    },
    recordings: [(file: "r.mcap", ports: ["a-b.out", "a_b.out"])],
    ros2: (),
)"#,
    )
    .unwrap();
    let o = finish(start(&["validate", f.to_str().unwrap()]), Duration::from_secs(10)).0;
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("outputs /a-b/out and /a_b/out would both be ROS 2 topic /a_b/out"), "{}", text(&o.stderr));
    // a Sim clock with ROS 2, in the file or from the flag
    let sim = text_of(r#"ros2: (),"#, "/ft/wrench")
        .replace("Wall(rate_hz: 100, duration_s: Some(1.0))", "Sim(rate_hz: 100, duration_s: 1.0, seed: 1)");
    std::fs::write(&f, &sim).unwrap();
    let o = finish(start(&["validate", f.to_str().unwrap()]), Duration::from_secs(10)).0;
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("the pipeline publishes to ROS 2 and has a Sim clock"), "{}", text(&o.stderr));
    std::fs::write(&f, sim.replace("ros2: (),", "")).unwrap();
    let o = finish(
        start(&["run", f.to_str().unwrap(), "--ros2-domain", "3", "--quiet", "--out", dir.join("s").to_str().unwrap()]),
        Duration::from_secs(10),
    )
    .0;
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--set 'clock=Wall(rate_hz: 100, duration_s: None)'"), "{}", text(&o.stderr));
    std::fs::write(&f, text_of(r#"ros2: (domain: 3, namespace: "/lab", topics: ["/gen/out"]),"#, "/ft/wrench")).unwrap();
    let o = finish(start(&["validate", f.to_str().unwrap()]), Duration::from_secs(10)).0;
    assert!(o.status.success(), "{}", text(&o.stderr));
    // validate lists what goes to ROS 2, with each type's hash
    assert!(
        text(&o.stdout).contains(
            "ROS 2 (domain 3, namespace /lab):\n    publishes  /gen/out (geometry_msgs/msg/WrenchStamped, RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77)"
        ),
        "{}",
        text(&o.stdout)
    );
    // a domain that is none, from the flag or from ROS_DOMAIN_ID, is refused before any session
    let o = finish(start(&["topic", "list", "--ros2", "--ros2-domain", "300"]), Duration::from_secs(10)).0;
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--ros2-domain 300: expected a ROS domain id"), "{}", text(&o.stderr));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_supple"))
        .args(["topic", "hz", "--ros2", "/lwr/tool"])
        .env("ROS_DOMAIN_ID", "abc")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("ROS_DOMAIN_ID=`abc`: expected a ROS domain id"), "{}", text(&o.stderr));
    let o = finish(start(&["topic", "echo", "--ros2", "lwr/tool"]), Duration::from_secs(10)).0;
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("it does not start with `/`"), "{}", text(&o.stderr));
    // with no router where it connects, the run says what it needs, within its timeout
    let nobody = format!("tcp/127.0.0.1:{}", free_port());
    let (o, took) = finish(
        start(&[
            "run",
            f.to_str().unwrap(),
            "--connect",
            &nobody,
            "--connect-timeout",
            "1",
            "--out",
            dir.join("o").to_str().unwrap(),
            "--quiet",
        ]),
        Duration::from_secs(20),
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("supple router"), "{}", text(&o.stderr));
    assert!(took < Duration::from_secs(10), "{took:?}");
}

#[test]
fn every_type_hash_agrees_with_an_independent_serialisation() {
    // hiroz-schema serialises a type description with serde_json and hashes it: the same
    // descriptions (supple's parser of the .msg texts) must give supple's RIHS01 values,
    // Impedance's included (the standard ones are checked against Jazzy's in supple-msgs)
    use hiroz_schema::{FieldDescription, FieldTypeDescription, TypeDescription, TypeDescriptionMsg};
    let convert = |d: &supple_msgs::type_hash::TypeDescription| TypeDescription {
        type_name: d.type_name.clone(),
        fields: d
            .fields
            .iter()
            .map(|f| FieldDescription {
                name: f.name.clone(),
                field_type: FieldTypeDescription {
                    type_id: f.ty.type_id,
                    capacity: f.ty.capacity,
                    string_capacity: f.ty.string_capacity,
                    nested_type_name: f.ty.nested_type_name.clone(),
                },
                default_value: String::new(),
            })
            .collect(),
    };
    for ty in supple_msgs::MsgType::ALL {
        let (main, refs) = supple_msgs::type_hash::describe(ty.ros_name(), &supple_msgs::type_hash::known_msg_text).unwrap();
        let msg = TypeDescriptionMsg { type_description: convert(&main), referenced_type_descriptions: refs.iter().map(convert).collect() };
        assert_eq!(hiroz_schema::calculate_hash(&msg).to_rihs_string(), ty.type_hash(), "{ty}");
    }
}

#[test]
fn every_host_of_a_spread_pipeline_is_seen_through_the_router() {
    // a router does not forward between peers: each host that publishes to ROS 2
    // connects to it (the file's `router`), not only the one the others connect to
    let dir = tmp("ros2", "spread");
    let router_ep = format!("tcp/127.0.0.1:{}", free_port());
    let router = start(&["router", "--listen", &router_ep]);
    wait_listening(&router_ep, Duration::from_secs(10));
    let (a, b) = (format!("tcp/127.0.0.1:{}", free_port()), format!("tcp/127.0.0.1:{}", free_port()));
    let f = dir.join("spread.ron");
    std::fs::write(
        &f,
        format!(
            r#"Pipeline(
    name: "spread_ros",
    clock: Wall(rate_hz: 100, duration_s: Some(6.0)),
    nodes: {{
        "gen": (plugin: "signal", host: "sensing", params: (shape: Constant, amplitude: [2, 0, 0, 0, 0, 0])),
        "show": (plugin: "printer", host: "control", rate_hz: 1),
        "gen2": (plugin: "signal", host: "control", params: (shape: Constant, amplitude: [3, 0, 0, 0, 0, 0])),
    }},
    links: ["gen.out -> show.in"],
    recordings: [(file: "c.mcap", ports: ["gen2.out"])],
    hosts: {{
        "control": (listen: ["{a}"]),
        "sensing": (listen: ["{b}"], connect: ["{a}"]),
    }},
    ros2: (domain: 18, router: "{router_ep}"),
)"#
        ),
    )
    .unwrap();
    let hosts: Vec<_> = ["control", "sensing"]
        .iter()
        .map(|h| start(&["run", f.to_str().unwrap(), "--host", h, "--out", dir.join(h).to_str().unwrap(), "--quiet"]))
        .collect();
    // the topics of both hosts, through the router, within a bound
    let t0 = Instant::now();
    let topics = loop {
        let list = finish(
            start(&["topic", "list", "--ros2", "--ros2-domain", "18", "--connect", &router_ep, "--wait", "0.5", "--json"]),
            Duration::from_secs(20),
        )
        .0;
        assert!(list.status.success(), "{}", text(&list.stderr));
        let topics: serde_json::Value = serde_json::from_slice(&list.stdout).unwrap();
        let names: Vec<String> = topics.as_array().unwrap().iter().map(|t| t["name"].as_str().unwrap().to_string()).collect();
        if names.contains(&"/gen/out".to_string()) && names.contains(&"/gen2/out".to_string()) {
            break topics;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "both hosts' topics through the router: {names:?}");
    };
    let publishers = |name: &str| topics.as_array().unwrap().iter().find(|t| t["name"] == name).unwrap()["publishers"].clone();
    assert_eq!(publishers("/gen/out"), serde_json::json!(["/supple/gen"]), "crossing from sensing");
    assert_eq!(publishers("/gen2/out"), serde_json::json!(["/supple/gen2"]), "recorded on control");
    for h in hosts {
        let o = finish(h, Duration::from_secs(30)).0;
        assert!(o.status.success(), "{}", text(&o.stderr));
    }
    signal(&router, "INT");
    finish(router, Duration::from_secs(10));
}
