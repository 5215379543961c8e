//! End-to-end test of the figures `graspbag experiment` draws: five PNGs of the expected size,
//! with content, and no temporary files left behind.

use std::path::Path;

use crate::support::{names_in, ok, path, run};

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

/// The IHDR of a PNG file: (width, height, bit depth, colour type).
fn ihdr(bytes: &[u8]) -> (u32, u32, u8, u8) {
    assert!(
        bytes.len() > 33,
        "too short for a PNG: {} bytes",
        bytes.len()
    );
    assert_eq!(bytes[..8], PNG_SIGNATURE, "not a PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR", "the first chunk is not IHDR");
    let length = u32::from_be_bytes(bytes[8..12].try_into().unwrap());
    assert_eq!(length, 13, "IHDR length");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20), bytes[24], bytes[25])
}

fn check_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (width, height, depth, colour) = ihdr(&bytes);
    assert_eq!((width, height), (1200, 800), "{}", path.display());
    assert_eq!(depth, 8, "{}: bit depth", path.display());
    assert!(
        colour == 2 || colour == 6,
        "{}: colour type {colour}",
        path.display()
    );
    assert!(
        bytes.ends_with(&[0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82]),
        "{}: no IEND chunk at the end",
        path.display()
    );
    // An all-white 1200×800 RGB PNG deflates to a few kilobytes; axes, text and data add tens.
    assert!(
        bytes.len() > 40_000,
        "{}: only {} bytes, the figure looks blank",
        path.display(),
        bytes.len()
    );
}

#[test]
fn experiment_draws_five_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    ok(&run([
        "experiment",
        "--trials",
        "100",
        "--model-trials",
        "5",
        "--eval-trials",
        "60",
        "--out",
        path(&out),
    ]));
    for name in [
        "learning_curves.png",
        "histograms.png",
        "phase_portraits.png",
        "transition_graphs.png",
        "categories.png",
    ] {
        check_png(&out.join(name));
    }
    let leftovers: Vec<String> = names_in(&out)
        .into_iter()
        .filter(|n| n.contains("tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}
