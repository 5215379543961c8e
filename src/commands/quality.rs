//! `graspbag quality FILE|-`: μ0, score and ε of a contact set (docs/design.md §3).
//!
//! Input: `{"contacts":[{"position":[x,y,z],"normal":[x,y,z]},…]}`, every contact enlisted,
//! ℓ = 0.05 m. Output: `{"mu0":…, "score":…, "epsilon":…}` with `mu0` null when infinite.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, bail};
use grasp::contact::ContactPoint;
use grasp::epsilon::{ELL, epsilon};
use grasp::math::{Point, Vector};
use serde::Deserialize;

use super::Outcome;
use crate::cli::QualityArgs;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Input {
    contacts: Vec<InputContact>,
}

#[derive(Deserialize)]
struct InputContact {
    position: Option<[f64; 3]>,
    normal: Option<[f64; 3]>,
}

/// The most bytes a contact set may have (a file or stdin).
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// Parses and validates the input, naming the contact at fault.
fn parse(text: &str, source: &str) -> anyhow::Result<Vec<ContactPoint>> {
    let input: Input = serde_json::from_str(text)
        .with_context(|| format!("{source}: not a contact-set JSON document"))?;
    if input.contacts.is_empty() {
        bail!("{source}: \"contacts\" is empty");
    }
    input
        .contacts
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let position = c
                .position
                .with_context(|| format!("{source}: contacts[{i}] has no position"))?;
            let normal = c
                .normal
                .with_context(|| format!("{source}: contacts[{i}] has no normal"))?;
            let (position, normal) = (Point::from(position), Vector::from(normal));
            if !position.iter().all(|v| v.is_finite()) {
                bail!("{source}: contacts[{i}] has a non-finite position");
            }
            if !normal.iter().all(|v| v.is_finite()) {
                bail!("{source}: contacts[{i}] has a non-finite normal");
            }
            if grasp::math::length(&normal) < grasp::mu0::MIN_NORMAL {
                bail!("{source}: contacts[{i}] has a normal shorter than 1e-9");
            }
            Ok(ContactPoint::new(position, normal))
        })
        .collect()
}

/// Runs the verb.
pub fn run(args: &QualityArgs) -> anyhow::Result<Outcome> {
    let file = args.file.as_path();
    // Bytes are counted as they are read, from stdin too; a FIFO or a device given by name is
    // refused by kind (issue 17.10).
    let (text, source) = if file == Path::new("-") {
        let text = schemas::input::read_capped(std::io::stdin().lock(), MAX_INPUT_BYTES)
            .context("reading stdin")?;
        (text, "stdin".to_owned())
    } else {
        let text = schemas::input::read_to_string_capped(file, MAX_INPUT_BYTES)
            .with_context(|| format!("reading {}", file.display()))?;
        (text, file.display().to_string())
    };
    let contacts = parse(&text, &source)?;
    let mu0 = grasp::mu0::mu0(&contacts).with_context(|| format!("{source}: computing μ0"))?;
    let report = serde_json::json!({
        "mu0": mu0,
        "score": grasp::mu0::score(mu0),
        "epsilon": epsilon(&contacts, ELL),
    });
    let mut out = std::io::stdout().lock();
    writeln!(out, "{report}")?;
    Ok(Outcome::Success)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_normal_is_named() {
        let text = r#"{"contacts":[{"position":[0,0,0],"normal":[1,0,0]},{"position":[1,0,0],"normal":[0,0,1e-12]}]}"#;
        let e = parse(text, "in.json").unwrap_err().to_string();
        assert!(e.contains("contacts[1]") && e.contains("1e-9"), "{e}");
    }

    #[test]
    fn a_missing_normal_is_named() {
        let text = r#"{"contacts":[{"position":[0,0,0]}]}"#;
        let e = parse(text, "in.json").unwrap_err().to_string();
        assert!(e.contains("contacts[0] has no normal"), "{e}");
    }
}
