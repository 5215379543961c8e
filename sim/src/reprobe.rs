//! Re-probing (docs/design.md §6): continuing a recorded trial in simulation from a recorded probe.
//!
//! The scene is rebuilt from the recording: the object from its description (with the
//! simulator's corner rounding, taken from the recording's metadata record), and each finger at
//! the point of the object's surface nearest to its *measured* position at `at_probe` (projected
//! in the hand's working plane, its direction clamped into its workspace). The active
//! controller's memory is rebuilt by observing the segment's logged probes in order. The
//! logged steps up to `at_probe` are returned as the log has them
//! ([`LoggedTrial::steps_to`]: the one readback of docs/design.md §2a), and at `at_probe` the
//! `action` asked for.
//!
//! The policy is brought up to date before it acts: it gets `begin_trial` with the trial's
//! context (its answer is ignored: the log's first controller stands) and sees every logged
//! observation up to `at_probe` through `act` (its answers there are ignored). From probe
//! `at_probe + 1` on it drives the simulation; `end_trial` gets the outcome.
//!
//! The continuation's noise comes from its own stream, seeded by (seed, trial, at_probe,
//! action, replicate), so a re-probe is deterministic; replicate 0 is the plain re-probe, the
//! others independent continuations of the same scene. An illegal `Terminate` (at a probe the
//! log did not mark converged) is taken as `Keep`, as in a live trial ([`grasp::log::legal`]).

use grasp::contact::Finger;
use grasp::controller::Controller;
use grasp::log::{LoggedTrial, legal};
use grasp::math::Real;
use grasp::trial::{
    Action, EndReason, MAX_PROBES, ObjectFamily, ObjectInfo, Outcome, Policy, ReprobeError,
    Reprober, Residuals, TrialContext, TrialRecord,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use runtime::trial::Runtime;

use crate::object::Object;
use crate::simulator::{Fingers, MESH_LABEL, Scene, Simulator, Stream, stream_seed};
use crate::solid::Solid;

fn action_code(action: Action) -> u64 {
    match action {
        Action::Keep => 0,
        Action::Terminate => 1,
        Action::Switch(set) => 2 + set.index() as u64,
    }
}

/// How many σ_p outside its finger's reach a contact must lie to count as beyond it.
const BEYOND_REACH_SIGMAS: Real = 3.0;

/// A recorded object, rebuilt: the planar world's object, or the 3-D world's solid.
enum Recorded {
    Planar(Object),
    Solid(Box<Solid>),
}

impl Simulator {
    /// The recorded object of `trial`, rebuilt for this world, or why it cannot be. In the 3-D
    /// world, a solid that contains the grasp centre (else the fingertips' directions could not
    /// be placed on it): a family's, or a mesh read from its `mesh_uri`.
    fn recorded_object<'a>(
        &self,
        trial: &'a LoggedTrial,
    ) -> Result<(&'a ObjectInfo, Recorded), ReprobeError> {
        let trial_id = trial.trial_id;
        let info = match &trial.object {
            Some(info) if !info.label.is_empty() => info,
            _ => return Err(ReprobeError::UnknownObject { trial_id }),
        };
        let bad_object = || ReprobeError::BadObject {
            trial_id,
            label: info.label.clone(),
        };
        let Some(spatial) = self.spatial() else {
            if info.label == MESH_LABEL {
                return Err(ReprobeError::MeshObject {
                    trial_id,
                    mesh_uri: info.mesh_uri.clone(),
                });
            }
            let tilt = crate::object::tilt(&info.pose);
            if tilt.is_nan() || tilt > crate::object::MAX_TILT {
                return Err(ReprobeError::TiltedObject {
                    trial_id,
                    tilt_degrees: tilt.to_degrees(),
                    limit_degrees: crate::object::MAX_TILT.to_degrees(),
                });
            }
            let object = Object::from_info(info, self.settings().simulator.corner_rounding)
                .ok_or_else(bad_object)?;
            return Ok((info, Recorded::Planar(object)));
        };
        // The 3-D world simulates any pose.
        if !info.pose.to_homogeneous().iter().all(|v| v.is_finite()) {
            return Err(bad_object());
        }
        let solid = if info.label == MESH_LABEL {
            let scale = crate::spatial::mesh_scale(&info.dimensions).ok_or_else(bad_object)?;
            self.mesh_solid(&info.mesh_uri, scale, info.pose)
                .map_err(|what| ReprobeError::UnknownMesh {
                    trial_id,
                    mesh_uri: info.mesh_uri.clone(),
                    what,
                })?
        } else {
            let object = Object::from_info(info, self.settings().simulator.corner_rounding)
                .ok_or_else(bad_object)?;
            Solid::of_object(&object)
        };
        if !solid.contains(&spatial.centre(&self.settings().hand)) {
            return Err(ReprobeError::CentreOutsideObject { trial_id });
        }
        Ok((info, Recorded::Solid(Box::new(solid))))
    }

    /// The scene at a recorded probe whose measured contacts are `latest`.
    ///
    /// Planar: each finger at the point of the section nearest to its measured position, its
    /// direction clamped into its workspace. 3-D: [`crate::spatial`]'s placement at the measured
    /// directions.
    fn scene_at(
        &self,
        trial_id: u32,
        info: &ObjectInfo,
        recorded: Recorded,
        latest: &[grasp::contact::Contact],
    ) -> Result<Scene, ReprobeError> {
        let hand = &self.settings().hand;
        let measured = |finger: Finger| {
            latest
                .iter()
                .find(|c| c.finger == finger && c.position.iter().all(|v| v.is_finite()))
                .map(|c| c.position)
        };
        let family = ObjectFamily::from_label(&info.label);
        let object = match recorded {
            Recorded::Solid(solid) => {
                let spatial = self.spatial().expect("a solid is the 3-D world's");
                let fingers = spatial
                    .place_at(*solid, hand, Finger::ALL.map(measured))
                    .ok_or(ReprobeError::CentreOutsideObject { trial_id })?;
                return Ok(Scene {
                    object: info.clone(),
                    family,
                    fingers: Fingers::Spatial(Box::new(fingers)),
                });
            }
            Recorded::Planar(object) => object,
        };
        let mut angles = [0.0; 3];
        for finger in Finger::ALL {
            let workspace = hand.workspace(finger);
            let (centre, _) = workspace.centre_half_width();
            angles[finger.index()] = measured(finger).map_or(centre, |p| {
                let (p, _) = object.project(&p, hand.plane_z);
                workspace.clamp(p.y.atan2(p.x))
            });
        }
        hand.limit_spread(&mut angles, [false; 3]);
        Ok(Scene {
            object: info.clone(),
            family,
            fingers: Fingers::Planar {
                object: Box::new(object),
                angles,
            },
        })
    }
}

impl Reprober for Simulator {
    fn trial_context(&self, trial_id: u32) -> TrialContext {
        Simulator::trial_context(self, trial_id)
    }

    /// Each recorded contact's offset from the object's surface (in the working plane, along
    /// the outward normal), its height off the working plane, and how far its direction lies
    /// outside its finger's arc, measured along the object's section.
    fn residuals(&self, trial: &LoggedTrial) -> Result<Residuals, ReprobeError> {
        let (_, recorded) = self.recorded_object(trial)?;
        let hand = &self.settings().hand;
        let sigma = self.settings().noise.position_sigma;
        if sigma.is_nan() || sigma <= 0.0 {
            return Err(ReprobeError::BadWorld {
                what: format!(
                    "its position noise σ_p = {sigma}: contacts cannot be held against a \
                     noiseless measurement model"
                ),
            });
        }
        let mut r = Residuals::default();
        for contact in trial.contacts.values().flatten() {
            let p = contact.position;
            if !contact.in_contact || !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            let object = match &recorded {
                Recorded::Solid(solid) => {
                    let spatial = self.spatial().expect("a solid is the 3-D world's");
                    // The surface in the measured direction, and how far the finger is from
                    // reaching it.
                    let Some(fit) = spatial.residual(solid, hand, contact.finger, &p) else {
                        continue;
                    };
                    let normal = fit.normal_offset / sigma;
                    r.normal.add(normal);
                    r.normal_sq.add(normal * normal);
                    // Fingertips free in 3-D have no working plane to be off.
                    if let Some(off) = fit.off_plane {
                        let plane = off / sigma;
                        r.plane_sq.add(plane * plane);
                    }
                    if fit.beyond_reach > BEYOND_REACH_SIGMAS * sigma {
                        r.beyond_reach += 1;
                    }
                    continue;
                }
                Recorded::Planar(object) => object,
            };
            let (q, n) = object.project(&p, hand.plane_z);
            let normal = (p - q).dot(&n) / sigma;
            r.normal.add(normal);
            r.normal_sq.add(normal * normal);
            let plane = (p.z - hand.plane_z) / sigma;
            r.plane_sq.add(plane * plane);
            let workspace = hand.workspace(contact.finger);
            let phi = q.y.atan2(q.x);
            let outside = (crate::settings::wrap(phi - workspace.clamp(phi))).abs();
            if outside * q.x.hypot(q.y) > BEYOND_REACH_SIGMAS * sigma {
                r.beyond_reach += 1;
            }
        }
        Ok(r)
    }

    fn reprobe_replicate(
        &self,
        trial: &LoggedTrial,
        at_probe: u32,
        action: Action,
        policy: &mut dyn Policy,
        replicate: u32,
    ) -> Result<TrialRecord, ReprobeError> {
        let trial_id = trial.trial_id;
        let (info, recorded) = self.recorded_object(trial)?;
        let mut steps = trial.steps_to(at_probe, self.settings().controller.ell)?;

        // The scene at `at_probe`, from the measured contacts.
        let latest = steps.last().expect("at least one step").contacts.clone();
        let mut scene = self.scene_at(trial_id, info, recorded, &latest)?;

        // Controller memory from the segment's logged probes.
        let last = steps.last().expect("at least one step").observation;
        let mut controller = Controller::new(last.contact_set, self.settings().controller);
        let (_, segment) = trial
            .timeline
            .segment_at(at_probe)
            .expect("steps_to found a controller at at_probe");
        let first_of_segment = segment.first_probe as usize;
        for step in &steps[first_of_segment..] {
            controller.observe(&step.contacts);
        }

        // Bring the policy up to date.
        let context = self.trial_context(trial_id);
        let _ = policy.begin_trial(&context);
        for step in &steps {
            let _ = policy.act(&step.observation);
        }

        let action = legal(action, &last);
        let at_last_probe = at_probe + 1 == MAX_PROBES;
        steps.last_mut().expect("at least one step").action = (!at_last_probe).then_some(action);
        let mut noise = ChaCha8Rng::seed_from_u64(stream_seed(
            stream_seed(self.seed(), trial_id, Stream::Reprobe)
                ^ (u64::from(at_probe) | u64::from(replicate) << 32),
            action_code(action) as u32,
            Stream::Noise,
        ));
        let outcome = if at_last_probe || action == Action::Terminate {
            let end_reason = if last.converged {
                EndReason::Terminated
            } else {
                EndReason::ProbeLimit
            };
            let (mu0, score) = self.score(&scene, last.contact_set);
            Outcome {
                trial_id,
                end_reason,
                mu0,
                score,
                n_probes: at_probe + 1,
            }
        } else {
            if let Action::Switch(next) = action {
                controller = Controller::new(next, self.settings().controller);
            }
            let command = controller.command(&latest);
            let mut runtime = Runtime::with_settings(&mut *policy, self.settings().controller);
            runtime.resume(trial_id, controller, at_probe + 1);
            return Ok(TrialRecord {
                trial_id,
                family: scene.family,
                object: info.clone(),
                outcome: self.run_from(
                    &mut scene,
                    &mut runtime,
                    Some(command),
                    &mut noise,
                    &mut steps,
                ),
                steps,
            });
        };
        policy.end_trial(&outcome);
        Ok(TrialRecord {
            trial_id,
            family: scene.family,
            object: info.clone(),
            steps,
            outcome,
        })
    }
}
