//! How far a long computation (`fit`'s merging, `learn`'s pass over the trials) has got, for a
//! progress display: the libraries report, the binary draws (indicatif, on a terminal only).

/// `done` of `total` (when known) `what`, e.g. 1200 of 9000 "model pairs compared".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// What is counted, in words ("trials learned from").
    pub what: &'static str,
    /// How many so far.
    pub done: u64,
    /// How many in all, when known.
    pub total: Option<u64>,
}

impl Progress {
    /// `done` of `total` `what`.
    pub fn of(what: &'static str, done: u64, total: Option<u64>) -> Progress {
        Progress { what, done, total }
    }
}

/// Where progress is reported: called often (it should be cheap), from one thread at a time.
pub type Report<'a> = &'a (dyn Fn(Progress) + Sync);

/// A [`Report`] that shows nothing.
pub fn silent(_: Progress) {}
