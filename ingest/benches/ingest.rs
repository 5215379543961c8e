//! Ingest throughput against the floor of a plain mcap iteration of the same file.
//!
//! `cargo bench -p ingest --bench ingest` writes two recordings into a temporary directory —
//! (a) only the §2 topics, (b) dominated by 640×480 rgb8 images at 30 Hz with probes at 30 Hz —
//! then, for each, times (1) reading the file and iterating every message with the mcap crate
//! (`MessageStream`, every chunk decompressed), and (2) `ingest::ingest` into a fresh dataset
//! (hashing, reading the three topics, decoding, assembling, writing Parquet). Best of
//! `GRASPBAG_BENCH_RUNS` (default 3) runs. Prints MB/s of recording and probes/s.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use schemas::msgs::{ControllerEvent, RosMessage};

// The tests' recording writer; the benchmark uses less of it.
#[allow(dead_code)]
#[path = "../tests/support/mod.rs"]
mod support;

use support::Rec;

/// `sensor_msgs/msg/Image`'s own fields.
const IMAGE_MSG: &str = "std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
";

/// (a): `trials` protocol trials of 50 probes, the §2 topics only. Returns the probes written.
fn tactile_only(path: &Path, trials: u32) -> u64 {
    let mut w = Rec::new(path);
    for id in 0..trials {
        w.trial(id, 50, Some(49), 0.2);
    }
    w.finish();
    u64::from(trials) * 50
}

/// (b): `seconds` of 640×480 rgb8 images at 30 Hz, with a probe after every frame, trials of 50
/// probes. Returns the probes written.
fn image_heavy(path: &Path, seconds: u32) -> u64 {
    let mut w = Rec::new(path);
    let schema = schemas::msgs::schema_text_of("sensor_msgs/msg/Image", IMAGE_MSG).unwrap();
    let image = w
        .rec
        .add_channel("/camera/image_raw", "sensor_msgs/msg/Image", &schema)
        .unwrap();
    let (width, height) = (640u32, 480u32);
    let frames = seconds * 30;
    let mut id = 0;
    let mut k = 0;
    for frame in 0..frames {
        w.t += 33_333_333;
        let mut cdr = schemas::cdr::CdrWriter::new(schemas::cdr::Endianness::Little);
        w.header().write_fields(&mut cdr);
        cdr.write_u32(height);
        cdr.write_u32(width);
        cdr.write_string("rgb8");
        cdr.write_u8(0);
        cdr.write_u32(width * 3);
        // A gradient with sensor noise in the low bits: compresses about as badly as a camera.
        let mut state = 0x9e37_79b9_7f4a_7c15u64 ^ u64::from(frame);
        let data: Vec<u8> = (0..(width * height * 3))
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let x = (i / 3) % width;
                let y = (i / 3) / width;
                ((x + y + frame * 7) as u8).wrapping_add((state >> 59) as u8)
            })
            .collect();
        cdr.write_seq_len(data.len());
        cdr.write_bytes(&data);
        w.put(image, id, &cdr.finish());
        if k == 0 {
            w.started(id);
            w.controller(id, 0, ControllerEvent::ACTIVATED, "T1");
        }
        w.probe(id, k);
        k += 1;
        if k == 50 {
            w.ended(id, 0.2, "probe_limit");
            id += 1;
            k = 0;
        }
    }
    w.finish();
    u64::from(frames)
}

fn best(runs: usize, mut f: impl FnMut() -> Duration) -> Duration {
    (0..runs).map(|_| f()).min().unwrap()
}

fn mcap_floor(file: &Path) -> (Duration, u64) {
    let start = Instant::now();
    let bytes = std::fs::read(file).unwrap();
    let mut n = 0u64;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        n += m.data.len() as u64;
    }
    (start.elapsed(), n)
}

/// The schemas reader alone on the three topics (no hashing, no decoding, no tables).
fn reader_only(file: &Path) -> Duration {
    let start = Instant::now();
    let opts = schemas::bag::ReadOptions::default().with_topics([
        "/tactile/probe",
        "/grasp/controller",
        "/grasp/trial",
    ]);
    let mut n = 0u64;
    for e in schemas::bag::BagReader::open(file, opts).unwrap() {
        if let schemas::bag::Event::Message(m) = e.unwrap() {
            n += m.data.len() as u64;
        }
    }
    assert!(n > 0);
    start.elapsed()
}

/// sha256 of the file alone.
fn hash_only(file: &Path) -> Duration {
    let start = Instant::now();
    ingest::identify(file).unwrap();
    start.elapsed()
}

fn report(name: &str, recording: &Path, file: &Path, probes: u64, runs: usize, tmp: &Path) {
    let size = std::fs::metadata(file).unwrap().len() as f64;
    let mb = size / 1e6;
    let floor = best(runs, || mcap_floor(file).0);
    let mut i = 0;
    let ingest_time = best(runs, || {
        i += 1;
        let out = tmp.join(format!("ds-{name}-{i}"));
        let start = Instant::now();
        let r = ingest::ingest(
            &[recording.to_path_buf()],
            &out,
            &ingest::IngestOptions::default(),
        )
        .unwrap();
        let took = start.elapsed();
        assert_eq!(r.rows_added.probes, probes);
        std::fs::remove_dir_all(&out).unwrap();
        took
    });
    let reader = best(runs, || reader_only(file)).as_secs_f64();
    let hash = best(runs, || hash_only(file)).as_secs_f64();
    let f = floor.as_secs_f64();
    let g = ingest_time.as_secs_f64();
    println!(
        "{name}: {mb:.1} MB, {probes} probes\n  mcap iteration: {f:.3} s  {:.0} MB/s  {:.0} probes/s\n  ingest:         {g:.3} s  {:.0} MB/s  {:.0} probes/s  ({:.2}x the floor)",
        mb / f,
        probes as f64 / f,
        mb / g,
        probes as f64 / g,
        g / f
    );
    println!(
        "  of which, alone: schemas reader on the 3 topics {reader:.3} s ({:.0} MB/s), sha256 {hash:.3} s ({:.0} MB/s)",
        mb / reader,
        mb / hash
    );
}

fn main() {
    let runs: usize = std::env::var("GRASPBAG_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    // GRASPBAG_BENCH_ONLY=a or =b runs one workload (for profiling).
    let only = std::env::var("GRASPBAG_BENCH_ONLY").unwrap_or_default();
    let tmp = tempfile::tempdir().unwrap();
    let gen_start = Instant::now();
    let mut paths: Vec<(&str, PathBuf, u64)> = Vec::new();
    if only != "b" {
        let a = tmp.path().join("tactile.mcap");
        let n = tactile_only(&a, 2000);
        paths.push(("(a) §2 topics only", a, n));
    }
    if only != "a" {
        let b = tmp.path().join("images.mcap");
        let n = image_heavy(&b, 20);
        paths.push(("(b) 640x480 rgb8 images at 30 Hz", b, n));
    }
    eprintln!(
        "generated the recordings in {:.1} s",
        gen_start.elapsed().as_secs_f64()
    );
    for (name, path, probes) in &paths {
        report(name, path, path, *probes, runs, tmp.path());
    }
}
