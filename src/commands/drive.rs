//! `graspbag drive --policy P [--seed S]`: the hand's run time over JSON lines on stdin and
//! stdout, one answer line per input line, flushed (docs/design.md §7; the protocol is
//! `runtime::wire`'s). For a robot program in any language, and for tests.
//!
//! Exit 0 when every line was answered without an error line, 1 when some were refused (each
//! refusal is an error line naming its line number; a summary goes to stderr), 2 when the
//! policy cannot be loaded or stdin cannot be read.

use std::io::{BufRead, Read, Write};

use anyhow::Context;
use runtime::trial::Runtime;
use runtime::wire::{Driver, ErrorReply, Input, Reply};

use super::Outcome;
use crate::cli::DriveArgs;

/// The longest input line (bytes): a probe of three contacts is about 400.
pub const MAX_LINE_BYTES: u64 = 1 << 20;

pub fn run(args: &DriveArgs) -> anyhow::Result<Outcome> {
    let runtime =
        Runtime::load(&args.policy).with_context(|| format!("--policy {}", args.policy))?;
    let mut driver = Driver::new(runtime, args.seed);
    let mut targets = match &args.world {
        None => None,
        Some(world) => {
            Some(JointTargets::of_world(world).with_context(|| format!("--world {world}"))?)
        }
    };
    let stdin = std::io::stdin().lock();
    let mut stdout = std::io::stdout().lock();
    let refused = drive(&mut driver, targets.as_mut(), stdin, &mut stdout)?;
    if refused.0 > 0 {
        eprintln!(
            "graspbag drive: {} of {} lines were refused (see their error lines)",
            refused.0, refused.1
        );
        return Ok(Outcome::CheckFailed);
    }
    Ok(Outcome::Success)
}

/// The joint targets of each probe's commands (`drive --world`): the hand of the world's
/// chains, following its targets over each trial ([`hand::Follower`]).
struct JointTargets {
    follower: hand::Follower,
}

impl JointTargets {
    fn of_world(world: &str) -> anyhow::Result<JointTargets> {
        let doc = sim::WorldDoc::load(world)?;
        let Some(sim::spatial::SpatialSettings {
            reach: sim::spatial::Reach::Chains { hand, .. },
            ..
        }) = doc.spatial
        else {
            anyhow::bail!("the world {:?} has no hand of kinematic chains", doc.name);
        };
        Ok(JointTargets {
            follower: hand::Follower::new(hand::Hand::new(&hand)?),
        })
    }

    /// `reply` with `joint_targets` {finger: {"joints", "clamped", "error"}} for a probe line's
    /// answer; other lines' answers as they are (a begin line starts a new trial's joints).
    fn answer(&mut self, line: &str, reply: &Reply) -> anyhow::Result<serde_json::Value> {
        let mut value = serde_json::to_value(reply)?;
        let Reply::Step(step) = reply else {
            if matches!(reply, Reply::Begun(_)) {
                self.follower.begin();
            }
            return Ok(value);
        };
        let Ok(Input::Probe(probe)) = serde_json::from_str::<Input>(line) else {
            return Ok(value);
        };
        let contacts: Vec<grasp::contact::Contact> = probe
            .contacts
            .iter()
            .map(|c| grasp::contact::Contact {
                finger: c.finger.into(),
                in_contact: c.in_contact,
                position: grasp::math::Point::from(c.position),
                normal: grasp::math::Vector::from(c.normal),
                normal_force: c.normal_force,
            })
            .collect();
        let commands: Vec<grasp::controller::Displacement> = step
            .commands
            .iter()
            .filter_map(|(name, d)| {
                let finger = grasp::contact::Finger::ALL
                    .into_iter()
                    .find(|f| runtime::wire::finger_name(*f) == *name)?;
                Some(grasp::controller::Displacement {
                    finger,
                    displacement: grasp::math::Vector::new(d[0], d[1], d[2]),
                })
            })
            .collect();
        let mut map = serde_json::Map::new();
        for t in self.follower.targets(&contacts, &commands) {
            map.insert(runtime::wire::finger_name(t.finger).to_owned(), t.to_json());
        }
        value["joint_targets"] = serde_json::Value::Object(map);
        Ok(value)
    }
}

/// Answers every line of `input` on `output`, flushing each; returns (lines refused, lines).
fn drive(
    driver: &mut Driver,
    mut targets: Option<&mut JointTargets>,
    mut input: impl BufRead,
    output: &mut impl Write,
) -> anyhow::Result<(u64, u64)> {
    let (mut refused, mut lines) = (0, 0);
    let mut buf = Vec::new();
    loop {
        buf.clear();
        let n = (&mut input)
            .take(MAX_LINE_BYTES + 1)
            .read_until(b'\n', &mut buf)
            .context("reading stdin")?;
        if n == 0 {
            break;
        }
        lines += 1;
        let reply = if buf.len() as u64 > MAX_LINE_BYTES && buf.last() != Some(&b'\n') {
            // Skip the rest of the line without holding it.
            loop {
                let chunk = input.fill_buf().context("reading stdin")?;
                if chunk.is_empty() {
                    break;
                }
                match chunk.iter().position(|&b| b == b'\n') {
                    Some(i) => {
                        input.consume(i + 1);
                        break;
                    }
                    None => {
                        let len = chunk.len();
                        input.consume(len);
                    }
                }
            }
            driver.refuse(format!("a line longer than {MAX_LINE_BYTES} bytes"))
        } else {
            match std::str::from_utf8(&buf) {
                Ok(text) => driver.handle(text.trim_end_matches(['\n', '\r'])),
                Err(_) => driver.refuse("a line that is not UTF-8".into()),
            }
        };
        if matches!(reply, Reply::Error(ErrorReply { .. })) {
            refused += 1;
        }
        match targets.as_deref_mut() {
            Some(targets) => {
                // The line is still in `buf`: only a probe's answer reads it again.
                let line = std::str::from_utf8(&buf).unwrap_or_default();
                let answer = targets.answer(line.trim_end_matches(['\n', '\r']), &reply)?;
                serde_json::to_writer(&mut *output, &answer).context("writing stdout")?;
            }
            None => serde_json::to_writer(&mut *output, &reply).context("writing stdout")?,
        }
        output.write_all(b"\n").context("writing stdout")?;
        output.flush().context("writing stdout")?;
    }
    Ok((refused, lines))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_and_binary_lines_are_refused_by_number_and_the_next_line_is_read() {
        let mut driver = Driver::new(Runtime::load("native").unwrap(), 0);
        let mut input = vec![b'x'; MAX_LINE_BYTES as usize + 10];
        input.extend_from_slice(b"\n\xff\xfe\n{\"begin\": {\"trial_id\": 1}}\n");
        let mut out = Vec::new();
        let (refused, lines) = drive(&mut driver, None, &input[..], &mut out).unwrap();
        assert_eq!((refused, lines), (2, 3));
        let text = String::from_utf8(out).unwrap();
        let answers: Vec<&str> = text.lines().collect();
        assert_eq!(answers.len(), 3);
        assert!(answers[0].contains("longer than") && answers[0].contains("\"line\":1"));
        assert!(answers[1].contains("not UTF-8") && answers[1].contains("\"line\":2"));
        assert!(
            answers[2].contains("\"first_controller\""),
            "{}",
            answers[2]
        );
    }
}
