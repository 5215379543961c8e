//! The floor of ingest's throughput on given recordings: read each file and iterate every
//! message with the mcap crate (`MessageStream`, every chunk decompressed), the files in
//! parallel on every core as ingest reads them. Prints the wall time (seconds), the bytes of
//! recording and the messages. `scripts/scale-bench` prints it beside ingest's time.
//!
//! ```text
//! cargo run --release -p ingest --example mcap_floor -- RECORDING…
//! ```
//!
//! A recording is an .mcap file or a rosbag2 directory (its .mcap files).

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

fn mcap_files(path: &Path) -> Vec<PathBuf> {
    if path.is_dir() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
            .collect();
        files.sort();
        files
    } else {
        vec![path.to_owned()]
    }
}

fn main() {
    let files: Vec<PathBuf> = std::env::args_os()
        .skip(1)
        .flat_map(|a| mcap_files(Path::new(&a)))
        .collect();
    let start = Instant::now();
    let (bytes, messages) = files
        .par_iter()
        .map(|file| {
            let data = std::fs::read(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            let mut n = 0u64;
            for m in mcap::MessageStream::new(&data)
                .unwrap_or_else(|e| panic!("{}: {e}", file.display()))
            {
                m.unwrap_or_else(|e| panic!("{}: {e}", file.display()));
                n += 1;
            }
            (data.len() as u64, n)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    println!(
        "{:.3} s {bytes} bytes {messages} messages",
        start.elapsed().as_secs_f64()
    );
}
