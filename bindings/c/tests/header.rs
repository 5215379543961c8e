//! The committed header is what cbindgen makes of src/lib.rs today (a drift check). With
//! `UPDATE_HEADER=1` the test writes it instead.

use std::path::Path;

#[test]
fn committed_header_is_generated_from_the_source() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml"))
        .expect("bindings/c/cbindgen.toml reads");
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(crate_dir.join("src/lib.rs"))
        .generate()
        .expect("cbindgen generates the header");
    let mut generated = Vec::new();
    bindings.write(&mut generated);
    let committed_path = crate_dir.join("include/graspbag_runtime.h");
    if std::env::var_os("UPDATE_HEADER").is_some() {
        bindings.write_to_file(&committed_path);
        return;
    }
    let committed = std::fs::read(&committed_path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} is not what cbindgen makes of bindings/c/src/lib.rs; update it with\n  \
         UPDATE_HEADER=1 cargo test --release --workspace -- committed_header\nand commit it",
        committed_path.display()
    );
}
