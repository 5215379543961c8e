//! `--require EXPR` (docs/design.md §6): `PATH OP NUMBER`, OP one of `>= > <= < ==`.
//!
//! PATH is a dotted path into the summary's JSON. Keys may contain dots (`frac_above_0.8`), so
//! each step takes the longest run of the remaining dot-separated parts that is a key of the
//! object at hand; in a list (an interval) a part is an index, `…_ci.0` the lower bound. A PATH
//! whose first step names no top-level key is a bare metric and means `policy.<PATH>`
//! (`frac_above_0.8>=0.85` is `policy.frac_above_0.8>=0.85`). Spaces around OP are allowed.
//!
//! A PATH that names nothing, or names an object or a list, is bad input ([`RequireError`],
//! exit 2); a figure that is `null` (no evaluable trials) fails the requirement. `==` holds
//! within 1e-9 · max(1, |NUMBER|), so `decisions.agreed==1` holds when every decision agreed.
//!
//! **No pass on thin evidence** (issue 13): a requirement fails, whatever its figure, when the
//! figure rests on fewer than `--min-evaluable` evaluable trials ([`MIN_EVALUABLE`] by default):
//! the `trials` of the figures it belongs to (`policy`, `per_family.cube.policy`, …), or an
//! off-policy estimate's effective sample size (`is.ess`, `dr.ess`, rounded down), or else the
//! summary's `trials.evaluable`. Its line says how many it rests on. A requirement on an
//! off-policy estimate also fails when the estimate is biased by trials outside the behaviour
//! policy's support (`is.unsupported`).

use std::fmt;

use grasp::math::Real;
use grasp::show::{echo, real};
use serde_json::Value;

use crate::error::RequireError;

/// The default of `--min-evaluable`: the fewest evaluable trials a requirement may rest on.
/// At 30 trials a fraction of 0.85 still has the 95% Wilson interval [0.68, 0.94].
pub const MIN_EVALUABLE: u64 = 30;

/// A comparison operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// `>=`
    Ge,
    /// `>`
    Gt,
    /// `<=`
    Le,
    /// `<`
    Lt,
    /// `==`
    Eq,
}

impl Op {
    fn as_str(self) -> &'static str {
        match self {
            Op::Ge => ">=",
            Op::Gt => ">",
            Op::Le => "<=",
            Op::Lt => "<",
            Op::Eq => "==",
        }
    }

    fn holds(self, value: Real, number: Real) -> bool {
        match self {
            Op::Ge => value >= number,
            Op::Gt => value > number,
            Op::Le => value <= number,
            Op::Lt => value < number,
            Op::Eq => (value - number).abs() <= 1e-9 * number.abs().max(1.0),
        }
    }
}

/// One requirement.
#[derive(Debug, Clone, PartialEq)]
pub struct Requirement {
    /// The expression as given.
    pub expr: String,
    /// PATH as given.
    pub path: String,
    /// OP.
    pub op: Op,
    /// NUMBER.
    pub number: Real,
}

/// A requirement checked against a summary.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    /// The requirement.
    pub requirement: Requirement,
    /// The path it resolved to (`policy.` prefixed for a bare metric).
    pub resolved: String,
    /// The figure (`None` when `null`).
    pub value: Option<Real>,
    /// Its interval and method, when the summary has one beside it.
    pub interval: Option<((Real, Real), String)>,
    /// The evaluable trials the figure rests on: the `trials` of the figures it belongs to
    /// (`policy`, `per_family.cube.logged`, …), or else the summary's `trials.evaluable`.
    pub rests_on: u64,
    /// The fewest evaluable trials a requirement may rest on (`--min-evaluable`).
    pub min_evaluable: u64,
    /// For an off-policy estimate (`is.…`, `dr.…`): trials where the policy chose what the
    /// behaviour policy never does, which bias it; a requirement on it then fails.
    pub unsupported: u64,
    /// Whether it holds: the comparison holds and it rests on at least `min_evaluable` trials.
    pub holds: bool,
}

impl fmt::Display for Checked {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = &self.requirement;
        let verdict = if self.holds { "holds" } else { "FAILED" };
        write!(
            f,
            "requirement {} {} {}: {verdict}: {} = ",
            echo(&r.path),
            r.op.as_str(),
            real(r.number),
            echo(&self.resolved)
        )?;
        match self.value {
            Some(v) => write!(f, "{}", real(v))?,
            None => write!(f, "undefined (no trials to compute it from)")?,
        }
        if let Some(((lo, hi), method)) = &self.interval {
            write!(f, " (95% interval {}–{}, {method})", real(*lo), real(*hi))?;
        }
        let trials = |n: u64| if n == 1 { "trial" } else { "trials" };
        if self.rests_on < self.min_evaluable {
            write!(
                f,
                "; it rests on {} evaluable {}, fewer than --min-evaluable {}: thin evidence \
                 passes nothing",
                self.rests_on,
                trials(self.rests_on),
                self.min_evaluable
            )?;
        } else {
            write!(
                f,
                "; on {} evaluable {}",
                self.rests_on,
                trials(self.rests_on)
            )?;
        }
        if self.unsupported > 0 {
            write!(
                f,
                "; the estimate is biased: in {} {} the policy chose what the behaviour policy \
                 never does there",
                self.unsupported,
                trials(self.unsupported)
            )?;
        }
        Ok(())
    }
}

fn syntax(expr: &str, reason: impl Into<String>) -> RequireError {
    RequireError::Syntax {
        expr: expr.to_owned(),
        reason: reason.into(),
    }
}

impl Requirement {
    /// Parses `PATH OP NUMBER`.
    pub fn parse(expr: &str) -> Result<Requirement, RequireError> {
        let at = expr
            .find(['<', '>', '='])
            .ok_or_else(|| syntax(expr, "no operator"))?;
        let rest = &expr[at..];
        let (op, len) = if rest.starts_with(">=") {
            (Op::Ge, 2)
        } else if rest.starts_with("<=") {
            (Op::Le, 2)
        } else if rest.starts_with("==") {
            (Op::Eq, 2)
        } else if rest.starts_with('>') {
            (Op::Gt, 1)
        } else if rest.starts_with('<') {
            (Op::Lt, 1)
        } else {
            return Err(syntax(expr, "'=' alone is not an operator (use ==)"));
        };
        let path = expr[..at].trim();
        let number_text = rest[len..].trim();
        if path.is_empty() {
            return Err(syntax(expr, "no PATH before the operator"));
        }
        if path.split('.').any(str::is_empty) || path.contains(char::is_whitespace) {
            return Err(syntax(
                expr,
                format!("{:?} is not a dotted path", echo(path)),
            ));
        }
        let number: Real = number_text
            .parse()
            .ok()
            .filter(|n: &Real| n.is_finite())
            .ok_or_else(|| {
                syntax(
                    expr,
                    format!("{:?} is not a finite number", echo(number_text)),
                )
            })?;
        Ok(Requirement {
            expr: expr.to_owned(),
            path: path.to_owned(),
            op,
            number,
        })
    }

    /// Checks the requirement against `summary` (the summary's JSON); it fails, whatever the
    /// figure, when the figure rests on fewer than `min_evaluable` evaluable trials.
    pub fn check(&self, summary: &Value, min_evaluable: u64) -> Result<Checked, RequireError> {
        let parts: Vec<&str> = self.path.split('.').collect();
        let (resolved, last, value, objects) = match resolve(summary, &parts, "") {
            Ok(found) => found,
            Err((0, root)) => {
                let policy = summary.get("policy").unwrap_or(&Value::Null);
                resolve(policy, &parts, "policy").map_err(|(step, known)| {
                    if step == 0 {
                        self.unknown(format!("{root}; or, bare, a metric of {known}"))
                    } else {
                        self.unknown(known)
                    }
                })?
            }
            Err((_, known)) => return Err(self.unknown(known)),
        };
        let figure = match value {
            Value::Number(n) => n.as_f64(),
            Value::Null => None,
            other => {
                return Err(RequireError::NotAFigure {
                    expr: self.expr.clone(),
                    path: resolved,
                    what: match other {
                        Value::Object(_) => "an object".to_owned(),
                        Value::Array(_) => "a list".to_owned(),
                        v => format!("{v}"),
                    },
                });
            }
        };
        let parent = objects.last();
        let interval = parent.and_then(|p| {
            let ci = p.get(format!("{last}_ci"))?.as_array()?;
            let method = p
                .get(format!("{last}_ci_method"))
                .or_else(|| p.get("ci_method"))?
                .as_str()?
                .to_owned();
            Some(((ci.first()?.as_f64()?, ci.get(1)?.as_f64()?), method))
        });
        // An estimate's effective sample size, else the figures' trials.
        let rests_on = objects
            .iter()
            .rev()
            .find_map(|o| {
                o.get("ess")
                    .and_then(Value::as_f64)
                    .map(|ess| ess.max(0.0).floor() as u64)
                    .or_else(|| o.get("trials")?.as_u64())
            })
            .or_else(|| summary.get("trials")?.get("evaluable")?.as_u64())
            .unwrap_or(0);
        let unsupported = objects
            .iter()
            .rev()
            .find_map(|o| o.get("unsupported")?.as_u64())
            .unwrap_or(0);
        Ok(Checked {
            requirement: self.clone(),
            holds: rests_on >= min_evaluable
                && unsupported == 0
                && figure.is_some_and(|v| self.op.holds(v, self.number)),
            unsupported,
            resolved,
            value: figure,
            interval,
            rests_on,
            min_evaluable,
        })
    }

    fn unknown(&self, known: String) -> RequireError {
        RequireError::UnknownPath {
            expr: self.expr.clone(),
            path: self.path.clone(),
            known,
        }
    }
}

/// A resolved path: the path, its last key, the value, the objects it passed through (the
/// outermost first; the last holds the value unless the value is in a list).
type Resolved<'a> = (String, String, &'a Value, Vec<&'a Value>);

/// Resolves `parts` in `value`: (the path, its last key, the value, the objects on the way), or
/// (the step that failed, the keys known there).
fn resolve<'a>(
    value: &'a Value,
    parts: &[&str],
    prefix: &str,
) -> Result<Resolved<'a>, (usize, String)> {
    let mut at = value;
    let mut objects = Vec::new();
    let mut path = prefix.to_owned();
    let mut last = String::new();
    let mut i = 0;
    let mut step = 0;
    while i < parts.len() {
        let next = match at {
            Value::Object(map) => (i + 1..=parts.len()).rev().find_map(|j| {
                let key = parts[i..j].join(".");
                map.get(&key).map(|v| (key, v, j))
            }),
            Value::Array(list) => parts[i]
                .parse::<usize>()
                .ok()
                .and_then(|n| list.get(n).map(|v| (parts[i].to_owned(), v, i + 1))),
            _ => None,
        };
        let Some((key, v, j)) = next else {
            let known = match at {
                Value::Object(map) => {
                    let keys: Vec<String> = map
                        .keys()
                        .map(|k| {
                            if path.is_empty() {
                                k.clone()
                            } else {
                                format!("{path}.{k}")
                            }
                        })
                        .collect();
                    keys.join(", ")
                }
                Value::Array(list) => format!("{path}.0 … {path}.{}", list.len().saturating_sub(1)),
                _ => format!("{path} is a figure, it has no parts"),
            };
            return Err((step, known));
        };
        if !matches!(at, Value::Array(_)) {
            objects.push(at);
        }
        path = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        last = key;
        at = v;
        i = j;
        step += 1;
    }
    Ok((path, last, at, objects))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary() -> Value {
        serde_json::json!({
            "policy": {"frac_above_0.8": 0.9, "frac_above_0.8_ci": [0.85, 0.95],
                       "ci_method": "wilson", "mean_score": 0.88,
                       "mean_score_ci": [0.8, 0.9], "trials": 60},
            "logged": {"frac_above_0.8": 0.5, "frac_above_0.8_ci": [0.4, 0.6],
                       "ci_method": "wilson", "mean_score": null,
                       "mean_score_ci": [null, null], "trials": 60},
            "decisions": {"agreed": 1.0, "reprobed": 0.0, "not_evaluable": 0.0},
            "trials": {"total": 60, "evaluable": 60},
            "fallbacks": 3,
            "per_family": {"cube": {"policy": {"frac_above_0.8": 0.7}}}
        })
    }

    fn check(expr: &str) -> Result<Checked, RequireError> {
        Requirement::parse(expr)?.check(&summary(), 30)
    }

    /// Issue 17.18: a 100 KB `--require` was echoed whole in its error (and a 1e300 bound
    /// printed with 301 digits): user input is echoed at most 200 characters, figures in their
    /// shortest form.
    #[test]
    fn finding_18_a_long_require_is_echoed_cut_and_numbers_short() {
        let long = format!("{}>=0.5", "x".repeat(100_000));
        let e = check(&long).unwrap_err().to_string();
        assert!(e.len() < 1000, "{} bytes", e.len());
        assert!(e.contains("…"), "{e}");
        let e = Requirement::parse(&format!("mean_score>=1{}x", "0".repeat(100_000)))
            .unwrap_err()
            .to_string();
        assert!(e.len() < 1000, "{} bytes", e.len());
        let c = check("mean_score<=1e300").unwrap();
        let text = c.to_string();
        assert!(text.contains("<= 1e300"), "{text}");
        assert!(text.len() < 200, "{text}");
    }

    /// Issue 13: a requirement on figures of too few trials fails whatever the figure, and says
    /// why; the count is the figures' own `trials`, else the summary's evaluable trials.
    #[test]
    fn thin_evidence_fails_every_requirement() {
        let mut thin = summary();
        thin["policy"]["trials"] = 5.into();
        thin["per_family"]["cube"]["policy"]["trials"] = 2.into();
        let req = |e: &str| Requirement::parse(e).unwrap();
        let c = req("frac_above_0.8>=0.85").check(&thin, 30).unwrap();
        assert!(!c.holds && c.value == Some(0.9));
        assert_eq!((c.rests_on, c.min_evaluable), (5, 30));
        let text = c.to_string();
        assert!(
            text.contains("rests on 5 evaluable trials, fewer than --min-evaluable 30"),
            "{text}"
        );
        let c = req("frac_above_0.8_ci.0>=0.8").check(&thin, 30).unwrap();
        assert!(!c.holds && c.rests_on == 5);
        let c = req("per_family.cube.policy.frac_above_0.8>=0.5")
            .check(&thin, 2)
            .unwrap();
        assert!(c.holds && c.rests_on == 2);
        // Figures without their own count rest on the evaluable trials.
        let c = req("fallbacks<=3").check(&thin, 30).unwrap();
        assert!(c.holds && c.rests_on == 60);
        assert!(!req("fallbacks<=3").check(&thin, 61).unwrap().holds);
        // Enough trials: the figure decides.
        assert!(req("frac_above_0.8>=0.85").check(&thin, 5).unwrap().holds);
    }

    #[test]
    fn paths_resolve_greedily_and_bare_metrics_mean_policy() {
        let c = check("frac_above_0.8>=0.85").unwrap();
        assert!(c.holds);
        assert_eq!(c.resolved, "policy.frac_above_0.8");
        assert_eq!(c.interval, Some(((0.85, 0.95), "wilson".to_owned())));
        assert!(!check("policy.frac_above_0.8 > 0.9").unwrap().holds);
        assert!(check("logged.frac_above_0.8 < 0.6").unwrap().holds);
        assert!(check("decisions.agreed==1").unwrap().holds);
        assert!(check("decisions.not_evaluable <= 0.05").unwrap().holds);
        assert!(
            check("per_family.cube.policy.frac_above_0.8>=0.7")
                .unwrap()
                .holds
        );
        assert!(check("fallbacks<=3").unwrap().holds);
        assert!(check("frac_above_0.8_ci.0>=0.8").unwrap().holds);
        assert!(check("trials.evaluable>=60").unwrap().holds);
    }

    #[test]
    fn an_undefined_figure_fails_and_says_so() {
        let c = check("logged.mean_score>=0").unwrap();
        assert!(!c.holds && c.value.is_none());
        assert!(c.to_string().contains("undefined"), "{c}");
    }

    #[test]
    fn the_failure_line_names_the_requirement_and_the_figures() {
        let c = check("frac_above_0.8>=0.95").unwrap();
        let line = c.to_string();
        assert!(!c.holds);
        for needle in [
            "frac_above_0.8 >= 0.95",
            "FAILED",
            "policy.frac_above_0.8 = 0.9",
            "0.85–0.95",
            "wilson",
        ] {
            assert!(line.contains(needle), "{line} lacks {needle}");
        }
    }

    #[test]
    fn bad_expressions_and_unknown_paths_are_bad_input() {
        for expr in [
            "frac_above_0.8",
            "frac_above_0.8 >= x",
            ">= 0.8",
            "a..b>=1",
            "frac=0.8",
            "f>=inf",
        ] {
            assert!(
                matches!(Requirement::parse(expr), Err(RequireError::Syntax { .. })),
                "{expr}"
            );
        }
        assert!(matches!(
            check("frac_above_0.9>=0.8"),
            Err(RequireError::UnknownPath { .. })
        ));
        assert!(matches!(
            check("decisions.shared>=0.8"),
            Err(RequireError::UnknownPath { .. })
        ));
        assert!(matches!(
            check("per_family.cube>=0.8"),
            Err(RequireError::NotAFigure { .. })
        ));
        assert!(matches!(
            check("policy.ci_method>=0.8"),
            Err(RequireError::NotAFigure { .. })
        ));
        let e = check("decisions.shared>=0.8").unwrap_err().to_string();
        assert!(e.contains("decisions.agreed"), "{e}");
    }
}
