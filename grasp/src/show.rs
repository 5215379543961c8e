//! How numbers and user input appear in messages: a figure in its shortest form (`1e300`, not
//! 301 digits), a user's text echoed at most [`ECHO_CHARS`] characters long.

use std::borrow::Cow;
use std::fmt;

use crate::math::Real;

/// The most characters of user input a message echoes; longer input ends in "…".
pub const ECHO_CHARS: usize = 200;

/// `text`, cut to its first [`ECHO_CHARS`] characters and "…" when longer.
///
/// ```
/// assert_eq!(grasp::show::echo("T1:0"), "T1:0");
/// let long = "x".repeat(100_000);
/// assert_eq!(grasp::show::echo(&long).chars().count(), 201);
/// ```
pub fn echo(text: &str) -> Cow<'_, str> {
    match text.char_indices().nth(ECHO_CHARS) {
        None => Cow::Borrowed(text),
        Some((at, _)) => Cow::Owned(format!("{}…", &text[..at])),
    }
}

/// A real number for a message: the shortest text that reads back as it (Rust's `{}`) for
/// magnitudes in [1e-5, 1e16), and in scientific notation (`1e300`, `2.5e-9`) outside, where
/// `{}` would write every digit.
///
/// ```
/// use grasp::show::real;
/// assert_eq!(real(0.01).to_string(), "0.01");
/// assert_eq!(real(1e300).to_string(), "1e300");
/// assert_eq!(real(-2.5e-9).to_string(), "-2.5e-9");
/// assert_eq!(real(f64::NAN).to_string(), "NaN");
/// ```
pub fn real(x: Real) -> impl fmt::Display {
    Shown(x)
}

struct Shown(Real);

impl fmt::Display for Shown {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        let a = x.abs();
        if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&a) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}
