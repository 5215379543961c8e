//! Tests of the Q-table, its file format, the temperature schedule, transitions and batch
//! learning.

use grasp::contact::ContactSet;
use grasp::trial::{Action, Observation};

use super::*;
use crate::state::{Decision, DecisionKind, Estimator, State};

fn st(s: &str) -> State {
    s.parse().unwrap()
}

fn decision(s: &str, kind: DecisionKind) -> Decision {
    Decision { state: st(s), kind }
}

#[test]
fn action_slots_and_names_round_trip() {
    for i in 0..ACTION_SLOTS {
        let a = action_of_slot(i);
        assert_eq!(slot(a), i);
        assert_eq!(a.to_string().parse::<Action>(), Ok(a));
    }
    assert!("switch:T3".parse::<Action>().is_err());
    assert!("Keep".parse::<Action>().is_err());
}

#[test]
fn greedy_breaks_ties_in_the_documented_order() {
    let mut table = QTable::new();
    let s = st("T12:1");
    for a in [
        Action::Keep,
        Action::Switch(ContactSet::F12),
        Action::Switch(ContactSet::T2),
        Action::Switch(ContactSet::T1),
    ] {
        table.set(&s, a, 0.5, 1);
    }
    let d = decision("T12:1", DecisionKind::PatternChanged);
    assert_eq!(table.greedy(&d), Some(Action::Switch(ContactSet::T1)));
    table.set(&s, Action::Switch(ContactSet::T1), 0.4, 1);
    assert_eq!(table.greedy(&d), Some(Action::Switch(ContactSet::T2)));
    table.set(&s, Action::Switch(ContactSet::T2), 0.4, 1);
    table.set(&s, Action::Switch(ContactSet::F12), 0.4, 1);
    assert_eq!(table.greedy(&d), Some(Action::Keep));
    // Keep is not legal at convergence, and Terminate was never tried: unknown there.
    let c = decision("T12:1", DecisionKind::Converged);
    assert_eq!(table.greedy(&c), Some(Action::Switch(ContactSet::T1)));
    table.set(&s, Action::Terminate, 0.4, 1);
    assert_eq!(table.greedy(&c), Some(Action::Switch(ContactSet::T1)));
    table.set(&s, Action::Switch(ContactSet::T1), 0.3, 1);
    table.set(&s, Action::Switch(ContactSet::T2), 0.3, 1);
    table.set(&s, Action::Switch(ContactSet::F12), 0.3, 1);
    assert_eq!(table.greedy(&c), Some(Action::Terminate));
    assert_eq!(
        table.greedy(&decision("T12:2", DecisionKind::Converged)),
        None
    );
    let mut only_terminate = QTable::new();
    only_terminate.set(&st("T1:"), Action::Terminate, 0.9, 3);
    assert_eq!(
        only_terminate.greedy(&decision("T1:", DecisionKind::PatternChanged)),
        None,
        "a row with no legal tried action is unknown"
    );
}

#[test]
fn update_uses_the_polynomial_rate() {
    let mut table = QTable::new();
    let s = st("T1:0");
    assert_eq!(table.update(&s, Action::Keep, 1.0, 0.6), 1.0);
    let v = table.update(&s, Action::Keep, 0.0, 0.6);
    assert!((v - (1.0 - 2f64.powf(-0.6))).abs() < 1e-12);
    assert_eq!(table.row(&s).unwrap().visits[slot(Action::Keep)], 2);
}

#[test]
fn q_table_json_round_trips_and_rejects_bad_rows() {
    let mut table = QTable::new();
    table.set(&st("T12:1,4"), Action::Keep, 0.25, 3);
    table.set(&st("T12:1,4"), Action::Switch(ContactSet::T1), 0.75, 1);
    table.set(&st("12:"), Action::Terminate, 0.5, 2);
    let json = serde_json::to_string(&table).unwrap();
    assert!(json.contains("\"switch:T1\""), "{json}");
    let back: QTable = serde_json::from_str(&json).unwrap();
    assert_eq!(back, table);
    for bad in [
        r#"[{"state":"T1:","actions":{"switch:T1":{"value":0.1,"visits":1}}}]"#,
        r#"[{"state":"T1:","actions":{"jump":{"value":0.1,"visits":1}}}]"#,
        r#"[{"state":"T1:","actions":{"keep":{"value":0.1,"visits":0}}}]"#,
        r#"[{"state":"T1:","actions":{}},{"state":"T1:","actions":{}}]"#,
        r#"[{"state":"X:","actions":{}}]"#,
    ] {
        assert!(serde_json::from_str::<QTable>(bad).is_err(), "{bad}");
    }
}

#[test]
fn temperature_decays_to_its_floor() {
    let t = Temperature::default();
    assert!((t.at(0) - 0.4).abs() < 1e-12);
    assert!((t.at(400) - (0.01 + 0.195)).abs() < 1e-12);
    assert!((t.at(100_000) - 0.01).abs() < 1e-9);
}

#[test]
fn the_batch_learner_solves_a_small_mdp_exactly() {
    // From s0 (a q change under T12): keep leads to s1 (convergence), where terminate scores
    // 0.4 and switching to T1 leads on to convergence in s2 and then 1.0. Switching to T1 at
    // s0 scores 0.2 right away (the trial ran out).
    let s0 = decision("T12:0", DecisionKind::PatternChanged);
    let s1 = decision("T12:1", DecisionKind::Converged);
    let s2 = decision("T1:2", DecisionKind::Converged);
    let t = |d: &Decision, action, reward, next: Option<&Decision>, source| Transition {
        state: d.state.clone(),
        action,
        reward,
        next_state: next.cloned(),
        source,
    };
    let transitions = vec![
        t(&s0, Action::Keep, 0.0, Some(&s1), Source::Log),
        t(&s1, Action::Terminate, 0.4, None, Source::Log),
        t(
            &s1,
            Action::Switch(ContactSet::T1),
            0.0,
            Some(&s2),
            Source::Reprobe,
        ),
        t(&s2, Action::Terminate, 1.0, None, Source::Reprobe),
        t(&s2, Action::Terminate, 0.8, None, Source::Reprobe),
        t(
            &s0,
            Action::Switch(ContactSet::T1),
            0.2,
            None,
            Source::Reprobe,
        ),
    ];
    let (table, report) = learn_batch(
        &transitions,
        &QSettings::default(),
        &BatchSettings::default(),
    );
    assert_eq!(report.transitions[&Source::Log], 2);
    assert_eq!(report.transitions[&Source::Reprobe], 4);
    assert!(report.sweeps < 10, "{report:?}");
    let v = |d: &Decision, a| table.value_or(&d.state, a, f64::NAN);
    assert!((v(&s2, Action::Terminate) - 0.9).abs() < 1e-12);
    assert!((v(&s1, Action::Switch(ContactSet::T1)) - 0.81).abs() < 1e-12);
    assert!((v(&s0, Action::Keep) - 0.729).abs() < 1e-12);
    assert_eq!(table.greedy(&s0), Some(Action::Keep));
    assert_eq!(table.greedy(&s1), Some(Action::Switch(ContactSet::T1)));
    assert_eq!(
        table.row(&s2.state).unwrap().visits[slot(Action::Terminate)],
        2
    );
    // And in any order (issue 14: a summary of the transitions, not their sequence): with a
    // thousand more, of scores that a sum in sequence rounds differently reversed, the
    // transitions reversed learn the same table, bit for bit.
    let mut many = transitions.clone();
    for i in 0..1000u32 {
        let score = f64::from(i.wrapping_mul(2_654_435_761) % 1_000_003) / 1_000_003.0;
        let (d, next) = [(&s0, Some(&s1)), (&s1, Some(&s2)), (&s2, None)][i as usize % 3];
        let action = [
            Action::Keep,
            Action::Switch(ContactSet::T1),
            Action::Terminate,
        ][i as usize % 3];
        let reward = if next.is_none() { score } else { 0.0 };
        many.push(t(d, action, reward, next, Source::Reprobe));
    }
    let learned = |order: &mut dyn Iterator<Item = &Transition>| {
        let set: crate::qlearn::TransitionSet = order.collect();
        let (table, _) =
            crate::qlearn::learn_set(&set, &QSettings::default(), &BatchSettings::default());
        [&s0, &s1, &s2].map(|d| format!("{:?}", table.row(&d.state)))
    };
    assert_eq!(learned(&mut many.iter().rev()), learned(&mut many.iter()));
    let ended: Vec<f64> = many
        .iter()
        .filter(|t| t.next_state.is_none())
        .map(|t| t.reward)
        .collect();
    let (forward, backward): (f64, f64) = (ended.iter().sum(), ended.iter().rev().sum());
    assert_ne!(
        forward.to_bits(),
        backward.to_bits(),
        "the test's scores sum alike both ways"
    );
}

#[test]
fn logged_choices_are_read_back_into_transitions() {
    use crate::model::ModelSet;
    use crate::state::EstimatorSettings;
    let estimator = Estimator::new(&ModelSet::empty(), EstimatorSettings::default());
    let (t1, t2, t12) = (ContactSet::T1, ContactSet::T2, ContactSet::T12);
    let step = |probe, c, converged, action| {
        let d = if converged { 0.001 } else { -0.2 };
        let observation = Observation {
            probe_index: probe,
            contact_set: c,
            epsilon: 0.5,
            epsilon_dot: d,
            converged,
        };
        (observation, action)
    };
    let steps = vec![
        step(0, t1, false, Some(Action::Keep)),
        // explore switches where no decision is asked: a decision all the same.
        step(1, t1, false, Some(Action::Switch(t2))),
        step(2, t2, false, Some(Action::Keep)),
        // Keep at convergence is illegal: the chain ends here.
        step(3, t2, true, Some(Action::Keep)),
        step(4, t2, true, Some(Action::Switch(t12))),
        step(5, t12, false, Some(Action::Keep)),
        step(6, t12, true, Some(Action::Terminate)),
    ];
    let all = transitions_from_steps(steps.clone(), 0.8, &estimator, Source::Log, 0);
    let summary: Vec<(String, Action, f64, Option<String>)> = all
        .iter()
        .map(|t| {
            let next = t
                .next_state
                .as_ref()
                .map(|d| format!("{} {:?}", d.state, d.kind));
            (t.state.to_string(), t.action, t.reward, next)
        })
        .collect();
    assert_eq!(
        summary,
        vec![
            (
                "T1:".into(),
                Action::Switch(t2),
                0.0,
                Some("T2: Converged".into())
            ),
            (
                "T2:".into(),
                Action::Switch(t12),
                0.0,
                Some("T12: Converged".into())
            ),
            ("T12:".into(), Action::Terminate, 0.8, None),
        ]
    );
    assert!(all.iter().all(|t| t.source == Source::Log));
    // From probe 4 on (a re-probe from there): the first transition is the log's, not ours.
    let later = transitions_from_steps(steps.clone(), 0.8, &estimator, Source::Reprobe, 4);
    assert_eq!(later.len(), 2);
    assert_eq!(later[0].state.to_string(), "T2:");
    // No score, no terminal transition.
    let unscored = transitions_from_steps(steps, f64::NAN, &estimator, Source::Log, 0);
    assert_eq!(unscored.len(), 2);
}

#[test]
fn the_transition_builder_chains_decisions_and_ends_with_the_score() {
    let mut b = TransitionBuilder::new();
    let d0 = decision("T1:0", DecisionKind::PatternChanged);
    let d1 = decision("T1:1", DecisionKind::Converged);
    assert!(b.decide(&d0, Action::Keep, Source::Online).is_none());
    let t = b.decide(&d1, Action::Terminate, Source::Online).unwrap();
    assert_eq!(
        (t.state.clone(), t.action, t.reward),
        (d0.state.clone(), Action::Keep, 0.0)
    );
    assert_eq!(t.next_state, Some(d1.clone()));
    let t = b.end(0.7, Source::Online).unwrap();
    assert_eq!(
        (t.state, t.action, t.reward, t.next_state),
        (d1.state, Action::Terminate, 0.7, None)
    );
    assert!(b.end(0.7, Source::Online).is_none());
    b.decide(&d0, Action::Keep, Source::Online);
    assert!(
        b.end(f64::NAN, Source::Online).is_none(),
        "no score, no reward"
    );
}
