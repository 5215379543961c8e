//! How hard the world is: the per-family × per-controller table of the fraction of grasps
//! scoring above 0.8 and the mean score, the native baseline, the best single controller and
//! the per-family oracle (docs/design.md §5, §5a). The seeded tests in `sim/tests/` hold the world
//! to the thresholds of the simulator's issue; `cargo run --release -p sim --example table`
//! prints it.

use std::fmt;

use grasp::contact::ContactSet;
use grasp::policies::{Always, Native};
use grasp::trial::{EndReason, ObjectFamily, TrialRecord, TrialSpec};

use crate::runner::run_trials;
use crate::simulator::Simulator;

/// The statistics of one cell: a set of trials.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Cell {
    /// Trials.
    pub n: usize,
    /// Fraction with score > 0.8.
    pub above: f64,
    /// Mean score (a solver failure counts as 0).
    pub mean_score: f64,
    /// Mean probes per trial.
    pub mean_probes: f64,
    /// Fraction that ended "terminated" (converged).
    pub terminated: f64,
    /// Trials whose μ0 solve failed (score NaN).
    pub solver_failures: usize,
}

impl Cell {
    /// The statistics of `records`.
    pub fn of(records: &[TrialRecord]) -> Cell {
        let n = records.len();
        if n == 0 {
            return Cell::default();
        }
        let nf = n as f64;
        let score = |r: &TrialRecord| {
            if r.outcome.score.is_finite() {
                r.outcome.score
            } else {
                0.0
            }
        };
        Cell {
            n,
            above: records.iter().filter(|r| score(r) > 0.8).count() as f64 / nf,
            mean_score: records.iter().map(score).sum::<f64>() / nf,
            mean_probes: records
                .iter()
                .map(|r| f64::from(r.outcome.n_probes))
                .sum::<f64>()
                / nf,
            terminated: records
                .iter()
                .filter(|r| r.outcome.end_reason == EndReason::Terminated)
                .count() as f64
                / nf,
            solver_failures: records.iter().filter(|r| r.outcome.score.is_nan()).count(),
        }
    }
}

/// The hardness table.
#[derive(Debug, Clone, PartialEq)]
pub struct HardnessTable {
    /// `cells[family][controller]`, families in [`ObjectFamily::ALL`] order, controllers in
    /// [`ContactSet::ALL`] order: trials 0 … n−1 of each family under "always that controller".
    pub cells: [[Cell; 4]; 3],
    /// The native policy over trials 0 … 3n−1 with the family drawn per trial.
    pub native: Cell,
}

impl HardnessTable {
    /// Runs `trials` seeded trials per family and controller, and 3 × `trials` native ones.
    pub fn compute(sim: &Simulator, trials: u32) -> HardnessTable {
        let mut cells = [[Cell::default(); 4]; 3];
        for (f, family) in ObjectFamily::ALL.into_iter().enumerate() {
            let specs: Vec<TrialSpec> = (0..trials)
                .map(|index| TrialSpec {
                    index,
                    family: Some(family),
                })
                .collect();
            for set in ContactSet::ALL {
                cells[f][set.index()] = Cell::of(&run_trials(sim, &specs, |_| Always(set)));
            }
        }
        let specs: Vec<TrialSpec> = (0..3 * trials)
            .map(|index| TrialSpec {
                index,
                family: None,
            })
            .collect();
        let native = Cell::of(&run_trials(sim, &specs, |_| Native::new()));
        HardnessTable { cells, native }
    }

    /// The cell of `family` × `set`.
    pub fn cell(&self, family: ObjectFamily, set: ContactSet) -> &Cell {
        let f = ObjectFamily::ALL
            .iter()
            .position(|&x| x == family)
            .expect("family");
        &self.cells[f][set.index()]
    }

    /// The best single controller (used on every object, families equally weighted) and its
    /// fraction above 0.8.
    pub fn best_single(&self) -> (ContactSet, f64) {
        ContactSet::ALL
            .into_iter()
            .map(|s| {
                let frac = (0..3).map(|f| self.cells[f][s.index()].above).sum::<f64>() / 3.0;
                (s, frac)
            })
            .fold((ContactSet::T1, -1.0), |a, b| if b.1 > a.1 { b } else { a })
    }

    /// The per-family oracle: the best controller of each family (chosen knowing the family),
    /// and the fraction above 0.8 over the families equally weighted.
    pub fn oracle(&self) -> ([ContactSet; 3], f64) {
        let mut sets = [ContactSet::T1; 3];
        let mut total = 0.0;
        for (f, row) in self.cells.iter().enumerate() {
            let (best, frac) = ContactSet::ALL
                .into_iter()
                .map(|s| (s, row[s.index()].above))
                .fold((ContactSet::T1, -1.0), |a, b| if b.1 > a.1 { b } else { a });
            sets[f] = best;
            total += frac;
        }
        (sets, total / 3.0)
    }
}

impl fmt::Display for HardnessTable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "fraction above 0.8 / mean score ({} trials per cell)",
            self.cells[0][0].n
        )?;
        write!(f, "| {:<8} |", "family")?;
        for set in ContactSet::ALL {
            write!(f, " {:>14} |", format!("π_{set}"))?;
        }
        writeln!(f)?;
        writeln!(f, "|----------|{}", "----------------|".repeat(4))?;
        for (i, family) in ObjectFamily::ALL.into_iter().enumerate() {
            write!(f, "| {:<8} |", family.label())?;
            for cell in &self.cells[i] {
                write!(
                    f,
                    " {:>5.1}% / {:.3} |",
                    100.0 * cell.above,
                    cell.mean_score
                )?;
            }
            writeln!(f)?;
        }
        writeln!(
            f,
            "mean probes per trial / fraction terminated (converged):"
        )?;
        for (i, family) in ObjectFamily::ALL.into_iter().enumerate() {
            write!(f, "  {:<8}", family.label())?;
            for (set, cell) in ContactSet::ALL.iter().zip(&self.cells[i]) {
                write!(
                    f,
                    "  {set}: {:.1} / {:.0}%",
                    cell.mean_probes,
                    100.0 * cell.terminated
                )?;
            }
            writeln!(f)?;
        }
        writeln!(
            f,
            "native over the three families ({} trials): {:.1}% above 0.8, mean score {:.3}, {:.1} probes, {:.0}% terminated",
            self.native.n,
            100.0 * self.native.above,
            self.native.mean_score,
            self.native.mean_probes,
            100.0 * self.native.terminated
        )?;
        let failures: usize = self
            .cells
            .iter()
            .flatten()
            .map(|c| c.solver_failures)
            .sum::<usize>()
            + self.native.solver_failures;
        if failures > 0 {
            writeln!(f, "μ0 solver failures (counted as score 0): {failures}")?;
        }
        let (best, best_frac) = self.best_single();
        let (sets, oracle) = self.oracle();
        writeln!(
            f,
            "best single controller π_{best}: {:.1}%; per-family oracle (π_{}, π_{}, π_{}): {:.1}%; gap {:.1} points",
            100.0 * best_frac,
            sets[0],
            sets[1],
            sets[2],
            100.0 * oracle,
            100.0 * (oracle - best_frac)
        )
    }
}
