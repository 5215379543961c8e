//! The stable smoke test: every fuzz target over every file of its corpus (`corpus/<target>/`,
//! and `regressions/<target>/` when present), plus deterministic pseudo-random mutations of
//! them — truncations, bit flips, bytes and u32/u64 length fields set to 0, 0x7FFFFFFF,
//! 0x80000000, 0xFFFFFFFF, u64::MAX, inserted tokens, deleted and duplicated spans, splices.
//!
//! A panic is caught, its input saved under `artifacts/<target>/` with the message and
//! backtrace beside it, and the test fails at the end listing each distinct panic once. An
//! input that runs longer than `FUZZ_SMOKE_TIMEOUT_S` (30) is saved and the process aborted. A
//! counting allocator reports the largest single allocation and the peak of live heap bytes per
//! target (and fails the test above `FUZZ_SMOKE_MAX_ALLOC_MB`, 1024, libFuzzer's rss limit being
//! 2048 MB). `FUZZ_SMOKE_MUTATIONS` scales the number of mutations (default 1.0; 0 runs the
//! files alone); `FUZZ_SMOKE_CORPUS=DIR` takes the files of DIR instead of `corpus/<target>/`
//! (to replay a fuzzer's artifacts: run one target at a time then).
//!
//! Run: `CARGO_TARGET_DIR=../target/fuzz cargo test --release -- --nocapture` in `fuzz/`.
//! `cargo test --release -- --ignored write_corpus` rewrites the corpus files that the code
//! generates (see README.md).

// The counting allocator is the only unsafe code: GlobalAlloc is an unsafe trait. It forwards
// to the system allocator unchanged.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, Once};
use std::time::{Duration, Instant};

use graspbag_fuzz::{TARGETS, write_file};

// ---------------------------------------------------------------------------------------------
// Counting allocator

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static LARGEST: AtomicUsize = AtomicUsize::new(0);

/// Allocations above this many bytes have their backtrace taken (0: none).
static REPORT_ABOVE: AtomicUsize = AtomicUsize::new(0);
/// The backtrace of the first allocation above [`REPORT_ABOVE`] of the current input.
static BIG_ALLOCATION: Mutex<Option<String>> = Mutex::new(None);

thread_local! {
    static REPORTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn grew(size: usize) {
    let live = LIVE.fetch_add(size, Ordering::Relaxed) + size;
    PEAK.fetch_max(live, Ordering::Relaxed);
    LARGEST.fetch_max(size, Ordering::Relaxed);
    let limit = REPORT_ABOVE.load(Ordering::Relaxed);
    if limit != 0 && size > limit && !REPORTING.with(|r| r.replace(true)) {
        // Taking the backtrace allocates: REPORTING keeps that from recursing.
        let trace = std::backtrace::Backtrace::force_capture().to_string();
        if let Ok(mut big) = BIG_ALLOCATION.try_lock() {
            big.get_or_insert(trace);
        }
        REPORTING.with(|r| r.set(false));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
            grew(new_size);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

// ---------------------------------------------------------------------------------------------
// Deterministic mutations

/// SplitMix64: small, seedable, good enough to pick mutations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

const SPECIAL_U32: &[u32] = &[
    0,
    1,
    3,
    4,
    0x7F,
    0xFF,
    0xFFFF,
    0x7FFF_FFFF,
    0x8000_0000,
    0xFFFF_FFFE,
    0xFFFF_FFFF,
];
const SPECIAL_U64: &[u64] = &[
    0,
    1,
    0xFFFF_FFFF,
    0x8000_0000,
    0x1_0000_0000,
    i64::MAX as u64,
    0x8000_0000_0000_0000,
    u64::MAX,
];

/// Tokens of the texts the targets parse (ros2msg, metadata.yaml, JSON inside metadata).
const TOKENS: &[&str] = &[
    "[",
    "]",
    "[]",
    "[<=",
    "<=",
    "=",
    "#",
    "/",
    "\n",
    "\r\n",
    " ",
    "\t",
    "\0",
    "string",
    "wstring",
    "string<=0",
    "string<=18446744073709551615",
    "uint8[4294967295]",
    "float64[1000000000]",
    "[18446744073709551616]",
    "[<=4294967295]",
    "[0]",
    "bool b\n",
    "int32 X=-2147483649\n",
    "uint8 C=256\n",
    "string S=\"unterminated\n",
    "\nMSG: ",
    "\n================================================================================\nMSG: ",
    "IDL: ",
    "msg/",
    "builtin_interfaces/Time",
    "builtin_interfaces/Duration",
    "std_msgs/Header",
    "Header",
    "graspbag_msgs/Contact",
    "graspbag_msgs/msg/TactileProbe",
    "time",
    "duration",
    "\"",
    "'",
    "{",
    "}",
    ":",
    "- ",
    "  ",
    "&a ",
    "*a",
    "!!binary ",
    "<<: *a\n",
    "? ",
    "|\n",
    ">-\n",
    "0x",
    "-1",
    "1e400",
    "NaN",
    "9223372036854775808",
    "relative_file_paths:\n  - fuzz_0.mcap\n",
    "version: 9\n",
];

fn put(bytes: &mut [u8], at: usize, value: &[u8]) {
    if at + value.len() <= bytes.len() {
        bytes[at..at + value.len()].copy_from_slice(value);
    }
}

fn mutate_once(rng: &mut Rng, input: &mut Vec<u8>, corpus: &[Vec<u8>]) {
    let len = input.len();
    let big = rng.next() & 1 == 1;
    let aligned = |rng: &mut Rng, width: usize| {
        let at = rng.below(len.saturating_sub(width - 1).max(1));
        if rng.next() & 1 == 1 { at & !3 } else { at }
    };
    match rng.below(11) {
        0 => input.truncate(rng.below(len)),
        1 => {
            for _ in 0..=rng.below(4) {
                if len > 0 {
                    let i = rng.below(len);
                    input[i] ^= 1 << rng.below(8);
                }
            }
        }
        2 => {
            if len > 0 {
                let i = rng.below(len);
                input[i] = [0, 0xFF, 0x7F, 0x80, rng.next() as u8][rng.below(5)];
            }
        }
        3 => {
            let at = aligned(rng, 4);
            let v = SPECIAL_U32[rng.below(SPECIAL_U32.len())];
            let b = if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            };
            put(input, at, &b);
        }
        4 => {
            let at = aligned(rng, 8);
            let v = SPECIAL_U64[rng.below(SPECIAL_U64.len())];
            let b = if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            };
            put(input, at, &b);
        }
        5 => {
            let token = TOKENS[rng.below(TOKENS.len())].as_bytes();
            let at = rng.below(len + 1);
            input.splice(at..at, token.iter().copied());
        }
        6 => {
            let at = rng.below(len + 1);
            let end = (at + 1 + rng.below(64)).min(len);
            if at < end {
                input.drain(at..end);
            }
        }
        7 => {
            let at = rng.below(len + 1);
            let end = (at + 1 + rng.below(256)).min(len);
            if at < end && len < 1 << 20 {
                let copy = input[at..end].to_vec();
                input.splice(end..end, copy);
            }
        }
        8 => {
            let other = &corpus[rng.below(corpus.len())];
            let cut = rng.below(len + 1);
            let from = rng.below(other.len() + 1);
            input.truncate(cut);
            input.extend_from_slice(&other[from..]);
        }
        9 => {
            // A text line duplicated or dropped: the unit of .msg and YAML.
            let lines: Vec<&[u8]> = input.split_inclusive(|&b| b == b'\n').collect();
            if !lines.is_empty() {
                let i = rng.below(lines.len());
                let mut out = Vec::with_capacity(len * 2);
                for (j, l) in lines.iter().enumerate() {
                    if j != i || rng.next() & 1 == 1 {
                        out.extend_from_slice(l);
                    }
                    if j == i {
                        out.extend_from_slice(l);
                    }
                }
                *input = out;
            }
        }
        _ => {
            if len > 0 {
                let i = rng.below(len);
                input.insert(i, rng.next() as u8);
            }
        }
    }
}

/// `per_file` mutants of each corpus file, 1 to 4 mutations stacked each.
fn mutants(name: &str, corpus: &[Vec<u8>], per_file: usize) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for (i, file) in corpus.iter().enumerate() {
        let mut rng = Rng(fnv1a(name.as_bytes()) ^ (i as u64).wrapping_mul(0x1234_5678_9ABC));
        if per_file == 0 {
            continue;
        }
        for _ in 0..per_file {
            let mut input = file.clone();
            for _ in 0..=rng.below(4) {
                mutate_once(&mut rng, &mut input, corpus);
            }
            out.push(input);
        }
    }
    out
}

/// Random edit strings for `mcap_mutated`: a seed pick and up to 16 operations.
fn random_ops(count: usize) -> Vec<Vec<u8>> {
    let mut rng = Rng(0x6d63_6170);
    (0..count)
        .map(|_| {
            let n = 1 + 4 * (1 + rng.below(16));
            (0..n).map(|_| rng.next() as u8).collect()
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The runner

static SERIAL: Mutex<()> = Mutex::new(());
static LAST_PANIC: Mutex<Option<(String, String)>> = Mutex::new(None);
static HOOK: Once = Once::new();
/// Whether a target is running (its panics are recorded quietly, others printed as usual).
static IN_TARGET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static PANICKED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static PEAK_AT_PANIC: AtomicUsize = AtomicUsize::new(0);
static LARGEST_AT_PANIC: AtomicUsize = AtomicUsize::new(0);

/// Records the first panic of an input (message with location, and backtrace), quietly: the
/// summary prints each distinct one.
fn install_hook() {
    HOOK.call_once(|| {
        let default = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !IN_TARGET.load(Ordering::SeqCst) {
                // The test's own failure (or the harness's): say it as usual.
                return default(info);
            }
            // What the input had allocated before the backtrace below (symbolising it takes
            // tens of MB the first time).
            if !PANICKED.swap(true, Ordering::SeqCst) {
                PEAK_AT_PANIC.store(PEAK.load(Ordering::SeqCst), Ordering::SeqCst);
                LARGEST_AT_PANIC.store(LARGEST.load(Ordering::SeqCst), Ordering::SeqCst);
            }
            let location = info
                .location()
                .map_or_else(|| "unknown".to_string(), |l| l.to_string());
            let message = info
                .payload()
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| info.payload().downcast_ref::<String>().cloned())
                .unwrap_or_default();
            let backtrace = std::backtrace::Backtrace::force_capture().to_string();
            let mut last = LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner());
            if last.is_none() {
                *last = Some((format!("{location}: {message}"), backtrace));
            }
        }));
    });
}

fn fuzz_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read_dir_files(dir: &Path) -> Vec<Vec<u8>> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_none_or(|e| e != "txt" && e != "md"))
        .collect();
    paths.sort();
    paths
        .iter()
        .map(|p| std::fs::read(p).expect("reading a corpus file"))
        .collect()
}

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

struct Found {
    count: usize,
    artifact: PathBuf,
    backtrace: String,
    input_len: usize,
}

fn run_target(name: &str, mutations_per_file: usize, extra: Vec<Vec<u8>>) {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    install_hook();
    let target = TARGETS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, f)| *f)
        .expect("a target of that name");
    let mut corpus = match std::env::var_os("FUZZ_SMOKE_CORPUS") {
        // Replaying a directory of inputs (e.g. a fuzzer's artifacts) instead of the corpus.
        Some(dir) => read_dir_files(Path::new(&dir)),
        None => read_dir_files(&fuzz_dir().join("corpus").join(name)),
    };
    corpus.extend(read_dir_files(&fuzz_dir().join("regressions").join(name)));
    assert!(!corpus.is_empty(), "corpus/{name}/ is empty");
    let scale = env_f64("FUZZ_SMOKE_MUTATIONS", 1.0);
    let per_file = ((mutations_per_file as f64) * scale).round() as usize;
    let mut inputs = corpus.clone();
    inputs.extend(mutants(name, &corpus, per_file));
    inputs.extend(extra);

    let artifacts = fuzz_dir().join("artifacts").join(name);
    let timeout = Duration::from_secs_f64(env_f64("FUZZ_SMOKE_TIMEOUT_S", 30.0));
    let max_alloc = (env_f64("FUZZ_SMOKE_MAX_ALLOC_MB", 1024.0) * 1048576.0) as usize;
    REPORT_ABOVE.store(max_alloc, Ordering::SeqCst);

    // Watchdog: an input that hangs is saved, then the process is stopped.
    static PROGRESS: AtomicU64 = AtomicU64::new(0);
    static CURRENT: Mutex<Vec<u8>> = Mutex::new(Vec::new());
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let watchdog = {
        let done = done.clone();
        let artifacts = artifacts.clone();
        let name = name.to_string();
        std::thread::spawn(move || {
            let mut seen = PROGRESS.load(Ordering::SeqCst);
            let mut since = Instant::now();
            while !done.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(200));
                let now = PROGRESS.load(Ordering::SeqCst);
                if now != seen {
                    seen = now;
                    since = Instant::now();
                } else if since.elapsed() > timeout {
                    let input = CURRENT.lock().unwrap_or_else(|e| e.into_inner()).clone();
                    let _ = std::fs::create_dir_all(&artifacts);
                    let path = artifacts.join(format!("timeout-{:016x}", fnv1a(&input)));
                    let _ = write_file(&path, &input);
                    eprintln!(
                        "{name}: an input ran over {timeout:?}; saved as {}",
                        path.display()
                    );
                    std::process::abort();
                }
            }
        })
    };

    let started = Instant::now();
    let mut found: BTreeMap<String, Found> = BTreeMap::new();
    let mut slowest = (Duration::ZERO, 0usize);
    let mut largest = (0usize, 0usize);
    let mut peak = (0usize, 0usize);
    for input in &inputs {
        *CURRENT.lock().unwrap_or_else(|e| e.into_inner()) = input.clone();
        PROGRESS.fetch_add(1, Ordering::SeqCst);
        LARGEST.store(0, Ordering::SeqCst);
        PEAK.store(LIVE.load(Ordering::SeqCst), Ordering::SeqCst);
        let base = LIVE.load(Ordering::SeqCst);
        PANICKED.store(false, Ordering::SeqCst);
        *LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()) = None;
        *BIG_ALLOCATION.lock().unwrap_or_else(|e| e.into_inner()) = None;
        let t = Instant::now();
        IN_TARGET.store(true, Ordering::SeqCst);
        let outcome = panic::catch_unwind(AssertUnwindSafe(|| target(input)));
        IN_TARGET.store(false, Ordering::SeqCst);
        let took = t.elapsed();
        if took > slowest.0 {
            slowest = (took, input.len());
        }
        let panicked = PANICKED.swap(false, Ordering::SeqCst);
        let (largest_now, peak_now) = if panicked {
            (&LARGEST_AT_PANIC, &PEAK_AT_PANIC)
        } else {
            (&LARGEST, &PEAK)
        };
        let single = largest_now.load(Ordering::SeqCst);
        if single > largest.0 {
            largest = (single, input.len());
        }
        let over = peak_now.load(Ordering::SeqCst).saturating_sub(base);
        if over > peak.0 {
            peak = (over, input.len());
        }
        let key_and_trace = match outcome {
            Err(_) => LAST_PANIC
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .take()
                .or_else(|| Some(("panic without a hook report".into(), String::new()))),
            Ok(()) if single > max_alloc => {
                let trace = BIG_ALLOCATION
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .take();
                let trace = trace.unwrap_or_default();
                // One failure per place that allocates, whatever the size.
                let at = first_library_frame(&trace);
                Some((
                    format!("allocation over {} MiB at {at}", max_alloc >> 20),
                    format!("{} MiB\n{trace}", single >> 20),
                ))
            }
            Ok(()) => None,
        };
        *LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()) = None;
        *BIG_ALLOCATION.lock().unwrap_or_else(|e| e.into_inner()) = None;
        let Some((key, backtrace)) = key_and_trace else {
            continue;
        };
        let entry = found.entry(key.clone()).or_insert_with(|| Found {
            count: 0,
            artifact: PathBuf::new(),
            backtrace: String::new(),
            input_len: usize::MAX,
        });
        entry.count += 1;
        if input.len() < entry.input_len {
            // Keep the smallest input of each distinct failure.
            std::fs::create_dir_all(&artifacts).expect("creating artifacts/");
            let path = artifacts.join(format!("crash-{:016x}", fnv1a(input)));
            write_file(&path, input).expect("saving a crash input");
            let mut txt = path.clone().into_os_string();
            txt.push(".txt");
            write_file(&txt, format!("{key}\n\n{backtrace}")).expect("saving its backtrace");
            if !entry.artifact.as_os_str().is_empty() && entry.artifact != path {
                let _ = std::fs::remove_file(&entry.artifact);
                let mut old = entry.artifact.clone().into_os_string();
                old.push(".txt");
                let _ = std::fs::remove_file(old);
            }
            entry.artifact = path;
            entry.backtrace = backtrace;
            entry.input_len = input.len();
        }
    }
    done.store(true, Ordering::SeqCst);
    let _ = watchdog.join();

    let corpus_bytes: usize = corpus.iter().map(Vec::len).sum();
    println!(
        "{name}: {} inputs ({} corpus files, {corpus_bytes} bytes; {} mutants, {} others) in {:.2?}; \
         slowest {:.2?} ({} bytes); largest allocation {} KiB ({}-byte input); peak heap above \
         baseline {} KiB ({}-byte input); {} distinct failures",
        inputs.len(),
        corpus.len(),
        corpus.len() * per_file,
        inputs.len() - corpus.len() * (per_file + 1),
        started.elapsed(),
        slowest.0,
        slowest.1,
        largest.0 >> 10,
        largest.1,
        peak.0 >> 10,
        peak.1,
        found.len()
    );
    for (key, f) in &found {
        println!(
            "  {} × {key}\n    smallest input: {} ({} bytes)\n{}",
            f.count,
            f.artifact.display(),
            f.input_len,
            indent(&f.backtrace)
        );
    }
    assert!(
        found.is_empty(),
        "{name}: {} distinct failures, inputs under {}",
        found.len(),
        artifacts.display()
    );
}

/// The first frame of a backtrace in graspbag's own crates (`…/main/<crate>/src/…`), for
/// grouping allocations by where they happen.
fn first_library_frame(trace: &str) -> String {
    trace
        .lines()
        .map(str::trim)
        .find(|l| {
            l.starts_with("at ")
                && ["/schemas/src/", "/ingest/src/", "/grasp/src/"]
                    .iter()
                    .any(|c| l.contains(c))
        })
        .map_or("an unknown place", |l| l.trim_start_matches("at "))
        .to_string()
}

/// The frames of a backtrace that are ours or the libraries', indented.
fn indent(backtrace: &str) -> String {
    backtrace
        .lines()
        .filter(|l| {
            !l.contains("/rustc/")
                && !l.contains("std::panicking")
                && !l.contains("core::panicking")
        })
        .take(60)
        .map(|l| format!("      {l}\n"))
        .collect()
}

#[test]
fn ros2msg_schema() {
    run_target("ros2msg_schema", 300, Vec::new());
}

#[test]
fn cdr() {
    run_target("cdr", 400, Vec::new());
}

#[test]
fn mcap_to_tables() {
    run_target("mcap_to_tables", 300, Vec::new());
}

#[test]
fn mcap_mutated() {
    let extra = (env_f64("FUZZ_SMOKE_MUTATIONS", 1.0) * 1500.0).round() as usize;
    run_target("mcap_mutated", 100, random_ops(extra));
}

#[test]
fn bag_metadata() {
    run_target("bag_metadata", 300, Vec::new());
}

#[test]
fn mesh() {
    run_target("mesh", 300, Vec::new());
}

// ---------------------------------------------------------------------------------------------
// The generated part of the corpus

/// Rewrites the corpus files that code generates (the others are copies, see README.md).
#[test]
#[ignore = "rewrites corpus/; run by hand"]
fn write_corpus() {
    graspbag_fuzz::corpus::write_generated(&fuzz_dir().join("corpus"));
}
