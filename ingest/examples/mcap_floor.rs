//! The floor of ingest's throughput on given recordings: read each file and iterate every
//! message with the mcap crate (`MessageStream`, every chunk decompressed), the files in
//! parallel on every core as ingest reads them. Prints the wall time (seconds), the bytes of
//! recording and the messages. `scripts/scale-bench` prints it beside ingest's time.
//!
//! With `--output DATASET` (a dataset ingested from these recordings), it also measures, in the
//! same process, the two costs of ingest's output that do not depend on how the recordings are
//! read: the sha256 of every file (a source's identity), and writing the dataset's parts again,
//! from their rows held in memory, with ingest's own writer properties
//! (`ingest::writer_properties`), into memory. Each prints as one more line, `sha256 S s` and
//! `parts S s BYTES bytes`.
//!
//! ```text
//! cargo run --release -p ingest --example mcap_floor -- [--output DATASET] RECORDING…
//! ```
//!
//! A recording is an .mcap file or a rosbag2 directory (its .mcap files).

use std::path::{Path, PathBuf};
use std::time::Instant;

use arrow_array::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use rayon::prelude::*;
use sha2::Digest;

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

fn read(file: &Path) -> Vec<u8> {
    std::fs::read(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()))
}

/// Every part of the dataset's three tables (as its manifest names them), as the batches of
/// rows ingest writes ([`ingest::BATCH_ROWS`] rows).
fn parts_of(dataset: &Path) -> Vec<Vec<RecordBatch>> {
    let dataset = schemas::dataset::Dataset::open(dataset)
        .unwrap_or_else(|e| panic!("{}: {e}", dataset.display()));
    let files: Vec<PathBuf> = schemas::dataset::TableKind::ALL
        .iter()
        .flat_map(|&table| dataset.parts(table))
        .collect();
    files
        .par_iter()
        .map(|file| {
            let open =
                std::fs::File::open(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            ParquetRecordBatchReaderBuilder::try_new(open)
                .and_then(|b| b.with_batch_size(ingest::BATCH_ROWS).build())
                .unwrap_or_else(|e| panic!("{}: {e}", file.display()))
                .map(|b| b.unwrap_or_else(|e| panic!("{}: {e}", file.display())))
                .collect()
        })
        .collect()
}

/// Writes every part into memory, the parts in parallel; returns the bytes written.
fn write_parts(parts: &[Vec<RecordBatch>]) -> usize {
    parts
        .par_iter()
        .filter(|batches| !batches.is_empty())
        .map(|batches| {
            let schema = batches[0].schema();
            let props = ingest::writer_properties(&schema).expect("writer properties");
            let mut writer = ArrowWriter::try_new(Vec::new(), schema, Some(props)).expect("writer");
            for batch in batches {
                writer.write(batch).expect("write");
            }
            writer.into_inner().expect("close").len()
        })
        .sum()
}

fn main() {
    let mut args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let dataset = match args.iter().position(|a| a.as_os_str() == "--output") {
        Some(k) if k + 1 < args.len() => {
            let dataset = args.remove(k + 1);
            args.remove(k);
            Some(dataset)
        }
        Some(_) => panic!("--output needs a dataset"),
        None => None,
    };
    let files: Vec<PathBuf> = args.iter().flat_map(|a| mcap_files(a)).collect();
    let start = Instant::now();
    let (bytes, messages) = files
        .par_iter()
        .map(|file| {
            let data = read(file);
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
    let Some(dataset) = dataset else { return };
    let start = Instant::now();
    files.par_iter().for_each(|file| {
        std::hint::black_box(sha2::Sha256::digest(read(file)));
    });
    println!("sha256 {:.3} s", start.elapsed().as_secs_f64());
    let parts = parts_of(&dataset);
    let start = Instant::now();
    let written = write_parts(&parts);
    println!(
        "parts {:.3} s {written} bytes",
        start.elapsed().as_secs_f64()
    );
}
