//! Reading throughput on a large generated recording, measured in one process:
//!
//! (a) plain iteration of the file with the mcap crate (`mcap::MessageStream` over the file's
//!     bytes, no decoding);
//! (b) `BagReader` yielding raw messages of every topic;
//! (c) `BagReader` yielding only `/tactile/probe` (the camera chunks are skipped undecompressed);
//! (d) (c) plus decoding every TactileProbe with the message layer's `TypedDecoder`.
//!
//! Run: `cargo bench -p schemas --bench read` (set `GRASPBAG_BENCH_PROBES` to change the
//! 200 000 probes).

use std::collections::BTreeMap;
use std::time::Instant;

use schemas::bag::{BagReader, Event, ReadOptions, RecordOptions, Recorder};
use schemas::msgs::{
    Contact, ControllerEvent, Header, Point, RosMessage, TactileProbe, Time, TypedDecoder, Vector3,
};

fn probe(i: u32) -> TactileProbe {
    let t = 1_700_000_000_000_000_000i64 + i64::from(i) * 10_000_000;
    TactileProbe {
        header: Header {
            stamp: Time::from_nanos(t),
            frame_id: "hand".into(),
        },
        trial_id: i / 50,
        probe_index: i % 50,
        contacts: (0..3u8)
            .map(|f| {
                let x = f64::from(i % 1000) * 1e-4 + f64::from(f);
                Contact {
                    finger: f,
                    in_contact: f != 2,
                    position: Point {
                        x,
                        y: 0.01 * x,
                        z: 0.1,
                    },
                    normal: Vector3 {
                        x: -x.cos(),
                        y: -x.sin(),
                        z: 0.0,
                    },
                    normal_force: 0.075,
                }
            })
            .collect(),
    }
}

struct Run {
    name: &'static str,
    secs: f64,
    messages: u64,
    payload_bytes: u64,
}

fn report(file_bytes: u64, r: &Run) {
    println!(
        "{:<58} {:>9.1} ms  {:>10.0} msg/s  {:>8.1} MB/s payload  {:>8.1} MB/s file",
        r.name,
        r.secs * 1e3,
        r.messages as f64 / r.secs,
        r.payload_bytes as f64 / r.secs / 1e6,
        file_bytes as f64 / r.secs / 1e6,
    );
}

fn main() {
    // `cargo test --benches` runs this with `--bench` absent: keep that quick.
    let quick = !std::env::args().any(|a| a == "--bench");
    let n_probes: u32 = std::env::var("GRASPBAG_BENCH_PROBES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(if quick { 2_000 } else { 200_000 });
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bench.mcap");

    let t0 = Instant::now();
    let mut rec = Recorder::create(&path, RecordOptions::default()).expect("create");
    let probe_ch = rec
        .add_channel(
            "/tactile/probe",
            TactileProbe::TYPE_NAME,
            &TactileProbe::schema_text(),
        )
        .expect("channel");
    let ctrl_ch = rec
        .add_channel(
            "/grasp/controller",
            ControllerEvent::TYPE_NAME,
            &ControllerEvent::schema_text(),
        )
        .expect("channel");
    let cam_ch = rec
        .add_channel(
            "/camera/image_raw",
            "sensor_msgs/msg/Image",
            "uint8[] data\n",
        )
        .expect("channel");
    let mut camera = vec![0u8; 100_000];
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut probe_bytes = 0u64;
    for i in 0..n_probes {
        let t = 1_700_000_000_000_000_000u64 + u64::from(i) * 10_000_000;
        let payload = probe(i).to_cdr();
        probe_bytes += payload.len() as u64;
        rec.write(probe_ch, t, t, &payload).expect("write");
        if i.is_multiple_of(20) {
            let ev = ControllerEvent {
                header: Header::default(),
                trial_id: i / 50,
                probe_index: i % 50,
                event: 0,
                contact_set: "T12".into(),
            };
            rec.write(ctrl_ch, t + 1, t + 1, &ev.to_cdr())
                .expect("write");
        }
        if i.is_multiple_of(1000) {
            // A camera frame of noise (incompressible), as on a robot where images dominate.
            for b in camera.iter_mut() {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                *b = seed as u8;
            }
            rec.write(cam_ch, t + 2, t + 2, &camera).expect("write");
        }
    }
    rec.set_metadata("graspbag", BTreeMap::new())
        .expect("metadata");
    let summary = rec.finish().expect("finish");
    let file_bytes = std::fs::metadata(&path).expect("stat").len();
    println!(
        "recording: {} messages ({n_probes} TactileProbe of ~{} bytes, controller events, \
         camera frames of 100 kB), {:.1} MB on disk, written in {:.2} s",
        summary.message_count,
        probe_bytes / u64::from(n_probes.max(1)),
        file_bytes as f64 / 1e6,
        t0.elapsed().as_secs_f64()
    );

    // (a) the mcap crate over the file's bytes.
    let bytes = std::fs::read(&path).expect("read");
    let t = Instant::now();
    let (mut messages, mut payload_bytes) = (0u64, 0u64);
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        messages += 1;
        payload_bytes += m.data.len() as u64;
    }
    let a = Run {
        name: "(a) mcap::MessageStream, all topics, in memory",
        secs: t.elapsed().as_secs_f64(),
        messages,
        payload_bytes,
    };
    drop(bytes);

    let read = |name, options: ReadOptions, decode: bool| {
        let t = Instant::now();
        let reader = BagReader::open(&path, options).expect("open");
        let decoder =
            TypedDecoder::<TactileProbe>::for_schema(&TactileProbe::schema_text()).expect("plan");
        let (mut messages, mut payload_bytes, mut trials) = (0u64, 0u64, 0u64);
        for ev in reader {
            match ev.expect("event") {
                Event::Message(m) => {
                    messages += 1;
                    payload_bytes += m.data.len() as u64;
                    if decode {
                        let p = decoder.decode(&m.data).expect("decode");
                        trials += u64::from(p.probe_index == 0);
                    }
                }
                Event::Problem(p) => panic!("{p}"),
            }
        }
        assert!(!decode || trials > 0);
        Run {
            name,
            secs: t.elapsed().as_secs_f64(),
            messages,
            payload_bytes,
        }
    };
    let b = read(
        "(b) BagReader, all topics, raw",
        ReadOptions::default(),
        false,
    );
    let c = read(
        "(c) BagReader, /tactile/probe only, raw",
        ReadOptions::default().with_topics(["/tactile/probe"]),
        false,
    );
    let d = read(
        "(d) BagReader, /tactile/probe, decoded to TactileProbe",
        ReadOptions::default().with_topics(["/tactile/probe"]),
        true,
    );
    for r in [&a, &b, &c, &d] {
        report(file_bytes, r);
    }
    assert_eq!(a.messages, b.messages);
    assert_eq!(c.messages, u64::from(n_probes));
}
