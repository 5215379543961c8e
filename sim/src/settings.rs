//! The simulator's settings: the four JSON objects of the recording's `graspbag` metadata
//! record (docs/design.md §2), keyed `hand`, `controller`, `noise` and `simulator`.
//!
//! Every struct takes `#[serde(default)]`, so a metadata record written by an older version
//! that lacks a field still loads, and rejects unknown fields, so a typo is an error rather than
//! a silently different world.

use std::collections::BTreeMap;

use grasp::contact::Finger;
use grasp::controller::ControllerSettings;
use grasp::math::Real;
use grasp::mu0::Mu0Method;
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::object::ObjectDistributions;
use crate::spatial::SpatialSettings;

/// The simulator's version string, recorded in `simulator.version`.
pub const SIM_VERSION: &str = concat!("graspbag-sim ", env!("CARGO_PKG_VERSION"), " planar-1");

/// One finger's workspace: the arc of polar directions, about the hand's vertical axis through
/// the grasp centre, in which its fingertip can touch the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerWorkspace {
    /// Which finger.
    pub finger: Finger,
    /// The arc [from, to] in degrees, counter-clockwise from the hand's +x axis (to > from,
    /// at most 360° wide).
    pub arc_deg: [Real; 2],
}

impl FingerWorkspace {
    /// The arc's centre and half-width, radians.
    pub fn centre_half_width(&self) -> (Real, Real) {
        let [a, b] = self.arc_deg;
        ((0.5 * (a + b)).to_radians(), (0.5 * (b - a)).to_radians())
    }

    /// `phi` (radians) clamped into the arc (angles compared modulo 2π).
    pub fn clamp(&self, phi: Real) -> Real {
        let (centre, half) = self.centre_half_width();
        let rel = wrap(phi - centre);
        centre + rel.clamp(-half, half)
    }
}

/// An angle wrapped into (−π, π].
pub fn wrap(a: Real) -> Real {
    let tau = std::f64::consts::TAU;
    let mut r = a.rem_euclid(tau);
    if r > std::f64::consts::PI {
        r -= tau;
    }
    r
}

/// The hand (`hand` key): a Stanford/JPL-like hand whose thumb T opposes fingers 1 and 2. The
/// fingertips work in the horizontal plane z = `plane_z` of the hand frame, each within its arc
/// of directions around the grasp centre (the hand-frame origin projected onto that plane).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HandSettings {
    /// A human-readable name of the hand model.
    pub model: String,
    /// The workspaces of T, 1 and 2, in that order.
    pub fingers: [FingerWorkspace; 3],
    /// Height of the fingers' working plane in the hand frame (metres).
    pub plane_z: Real,
    /// Initial fingertip directions are drawn uniformly from the central `initial_arc_fraction`
    /// of each arc.
    pub initial_arc_fraction: Real,
    /// The largest spread (degrees) of fingers 1 and 2, measured counter-clockwise from finger
    /// 1's direction to finger 2's: the two fingers stand side by side on the palm and cannot
    /// splay apart into opposition (`null`: no limit). A move that would exceed it is cut back
    /// (shared between the fingers that moved).
    pub max_finger_spread_deg: Option<Real>,
}

impl Default for HandSettings {
    fn default() -> Self {
        HandSettings {
            model: "stanford-jpl-like planar 3-finger".to_owned(),
            fingers: [
                FingerWorkspace {
                    finger: Finger::T,
                    arc_deg: [-150.0, -30.0],
                },
                FingerWorkspace {
                    finger: Finger::F1,
                    arc_deg: [0.0, 85.0],
                },
                FingerWorkspace {
                    finger: Finger::F2,
                    arc_deg: [95.0, 180.0],
                },
            ],
            plane_z: 0.0,
            initial_arc_fraction: 0.3,
            max_finger_spread_deg: Some(150.0),
        }
    }
}

impl HandSettings {
    /// The workspace of `finger`.
    pub fn workspace(&self, finger: Finger) -> &FingerWorkspace {
        &self.fingers[finger.index()]
    }

    /// The hand's pre-shape for a new trial: each fingertip's direction (radians) drawn
    /// uniformly from the central `initial_arc_fraction` of its arc, the spread of fingers 1
    /// and 2 then limited.
    pub fn initial_angles(&self, rng: &mut impl rand::Rng) -> [Real; 3] {
        let fraction = self.initial_arc_fraction.clamp(0.0, 1.0);
        let mut angles = self.fingers.map(|ws| {
            let (centre, half) = ws.centre_half_width();
            let u: Real = rng.random_range(-1.0..1.0);
            centre + u * half * fraction
        });
        self.limit_spread(&mut angles, [false; 3]);
        angles
    }

    /// Each direction's azimuth (radians) clamped into its finger's arc, in the arc's own
    /// angle range (where [`HandSettings::limit_spread`] compares them).
    pub fn arc_angles(&self, directions: &[grasp::math::Vector; 3]) -> [Real; 3] {
        let mut angles = [0.0; 3];
        for (i, ws) in self.fingers.iter().enumerate() {
            let u = directions[i];
            angles[i] = ws.clamp(u.y.atan2(u.x));
        }
        angles
    }

    /// Cuts back the spread of fingers 1 and 2 (radians, in their arcs' own angle ranges) to
    /// `max_finger_spread_deg`: the fingers in `moved` share the cut (both when neither moved).
    pub fn limit_spread(&self, angles: &mut [Real; 3], moved: [bool; 3]) {
        let Some(max) = self.max_finger_spread_deg else {
            return;
        };
        let (i1, i2) = (Finger::F1.index(), Finger::F2.index());
        let excess = (angles[i2] - angles[i1]) - max.to_radians();
        if excess <= 0.0 {
            return;
        }
        let (m1, m2) = match (moved[i1], moved[i2]) {
            (true, false) => (1.0, 0.0),
            (false, true) => (0.0, 1.0),
            _ => (0.5, 0.5),
        };
        angles[i1] = self.fingers[i1].clamp(angles[i1] + m1 * excess);
        angles[i2] = self.fingers[i2].clamp(angles[i2] - m2 * excess);
    }
}

/// The tactile noise model (`noise` key), like a Brock sensor's.
///
/// Measured position = true contact + N(0, σ_p²) per axis (3-D); measured normal = the true
/// normal tilted by N(0, σ_n²) along each of two tangent directions, renormalised. The Brock
/// sensors of the paper's hand localise a contact to about a millimetre on the fingertip and
/// estimate its normal to a few degrees; a prototype of this design ran with ~1 mm and ~4°, and
/// found δ = 1e-2 converging reliably with 4° of normal noise (docs/design.md §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseSettings {
    /// σ_p of the measured position, per axis (metres).
    pub position_sigma: Real,
    /// σ_n of the measured normal's tilt, per tangent axis (degrees).
    pub normal_sigma_deg: Real,
    /// The supervisor keeps the settled normal load in [min, max] (newtons).
    pub load_range: [Real; 2],
}

impl Default for NoiseSettings {
    fn default() -> Self {
        NoiseSettings {
            position_sigma: 0.001,
            normal_sigma_deg: 4.0,
            load_range: [0.05, 0.1],
        }
    }
}

/// The world (`simulator` key): version, seed, corner rounding and the object distributions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldSettings {
    /// The simulator version that wrote the record.
    pub version: String,
    /// The seed of the trial stream.
    pub seed: u64,
    /// Radius (metres) of the rounding of the vertical edges of cubes and prisms.
    pub corner_rounding: Real,
    /// Object size and pose distributions.
    pub objects: ObjectDistributions,
    /// How the final grasp's μ0 is computed for its score and the reward: `"exact"` (docs/design.md
    /// §3; the default, and then not written) or the paper's `"heuristic"` upper bound.
    #[serde(skip_serializing_if = "is_exact")]
    pub mu0: Mu0Method,
}

fn is_exact(method: &Mu0Method) -> bool {
    *method == Mu0Method::Bisection
}

impl Default for WorldSettings {
    fn default() -> Self {
        WorldSettings {
            version: SIM_VERSION.to_owned(),
            seed: 0,
            corner_rounding: 0.001,
            objects: ObjectDistributions::default(),
            mu0: Mu0Method::Bisection,
        }
    }
}

/// All of a simulator's settings: the content of the `graspbag` metadata record.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimSettings {
    /// `hand`.
    pub hand: HandSettings,
    /// `controller`.
    pub controller: ControllerSettings,
    /// `noise`.
    pub noise: NoiseSettings,
    /// `simulator`.
    pub simulator: WorldSettings,
    /// `world`: the 3-D world (docs/world.md), absent in the planar world.
    pub world: Option<SpatialSettings>,
}

/// The keys every metadata record has.
pub const METADATA_KEYS: [&str; 4] = ["hand", "controller", "noise", "simulator"];

/// The key of the 3-D world's settings, in the metadata records of 3-D worlds only.
pub const WORLD_KEY: &str = "world";

impl SimSettings {
    /// The defaults with the stream's seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.simulator.seed = seed;
        self
    }

    /// The JSON objects, keyed `hand`, `controller`, `noise`, `simulator`, and `world` in a 3-D
    /// world.
    pub fn to_json_objects(&self) -> BTreeMap<String, serde_json::Value> {
        let value = |v: Result<serde_json::Value, serde_json::Error>| {
            v.expect("settings serialise to JSON")
        };
        let mut objects = BTreeMap::from([
            ("hand".to_owned(), value(serde_json::to_value(&self.hand))),
            (
                "controller".to_owned(),
                value(serde_json::to_value(self.controller)),
            ),
            ("noise".to_owned(), value(serde_json::to_value(&self.noise))),
            (
                "simulator".to_owned(),
                value(serde_json::to_value(&self.simulator)),
            ),
        ]);
        if let Some(world) = &self.world {
            objects.insert(WORLD_KEY.to_owned(), value(serde_json::to_value(world)));
        }
        objects
    }

    /// The MCAP metadata record's string map: each key's JSON object as compact JSON text.
    pub fn to_metadata_record(&self) -> BTreeMap<String, String> {
        self.to_json_objects()
            .into_iter()
            .map(|(k, v)| (k, v.to_string()))
            .collect()
    }

    /// Settings from the JSON objects (`hand`, `controller`, `noise` and `simulator` required,
    /// `world` optional).
    pub fn from_json_objects(
        objects: &BTreeMap<String, serde_json::Value>,
    ) -> Result<SimSettings, SimError> {
        fn take<T: serde::de::DeserializeOwned>(
            objects: &BTreeMap<String, serde_json::Value>,
            key: &'static str,
        ) -> Result<T, SimError> {
            let v = objects.get(key).ok_or(SimError::MissingKey { key })?;
            serde_json::from_value(v.clone())
                .map_err(|source| SimError::BadSettings { key, source })
        }
        let settings = SimSettings {
            hand: take(objects, "hand")?,
            controller: take(objects, "controller")?,
            noise: take(objects, "noise")?,
            simulator: take(objects, "simulator")?,
            world: match objects.contains_key(WORLD_KEY) {
                true => Some(take(objects, WORLD_KEY)?),
                false => None,
            },
        };
        settings.validate()?;
        Ok(settings)
    }

    /// Settings from an MCAP metadata record's string map (values are JSON text).
    pub fn from_metadata_record(
        record: &BTreeMap<String, String>,
    ) -> Result<SimSettings, SimError> {
        let mut objects = BTreeMap::new();
        let world = record.contains_key(WORLD_KEY).then_some(WORLD_KEY);
        for key in METADATA_KEYS.into_iter().chain(world) {
            let text = record.get(key).ok_or(SimError::MissingKey { key })?;
            let v: serde_json::Value = serde_json::from_str(text)
                .map_err(|source| SimError::BadSettings { key, source })?;
            objects.insert(key.to_owned(), v);
        }
        SimSettings::from_json_objects(&objects)
    }

    /// Checks what serde cannot: finger order, arc widths, positive scales.
    pub fn validate(&self) -> Result<(), SimError> {
        let invalid = |what: String| Err(SimError::InvalidSettings { what });
        for (i, ws) in self.hand.fingers.iter().enumerate() {
            if ws.finger.index() != i {
                return invalid(format!(
                    "hand.fingers[{i}] is {:?}, expected T, F1, F2 in order",
                    ws.finger
                ));
            }
            let [a, b] = ws.arc_deg;
            if !(a.is_finite() && b.is_finite() && b >= a && b - a <= 360.0) {
                return invalid(format!(
                    "hand.fingers[{i}].arc_deg {:?} is not an arc",
                    ws.arc_deg
                ));
            }
        }
        self.controller.validate().or_else(invalid)?;
        let n = &self.noise;
        if !(n.position_sigma >= 0.0
            && n.normal_sigma_deg >= 0.0
            && n.load_range[0] <= n.load_range[1])
        {
            return invalid("noise: sigmas must be non-negative and load_range ordered".to_owned());
        }
        let rounding = self.simulator.corner_rounding;
        if rounding.is_nan() || rounding < 0.0 {
            return invalid("simulator.corner_rounding must be non-negative".to_owned());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_round_trips_and_names_its_keys() {
        let s = SimSettings::default().with_seed(17);
        let record = s.to_metadata_record();
        assert_eq!(record.keys().map(String::as_str).collect::<Vec<_>>(), {
            let mut k = METADATA_KEYS.to_vec();
            k.sort();
            k
        });
        let back = SimSettings::from_metadata_record(&record).unwrap();
        assert_eq!(back, s);
        let mut bad = record.clone();
        bad.insert(
            "noise".into(),
            r#"{"position_sigma": 0.001, "typo": 1}"#.into(),
        );
        assert!(matches!(
            SimSettings::from_metadata_record(&bad),
            Err(SimError::BadSettings { key: "noise", .. })
        ));
        bad.remove("hand");
        assert!(matches!(
            SimSettings::from_metadata_record(&bad),
            Err(SimError::MissingKey { key: "hand" })
        ));
    }

    #[test]
    fn arcs_clamp_modulo_a_turn() {
        let ws = FingerWorkspace {
            finger: Finger::T,
            arc_deg: [170.0, 200.0],
        };
        let c = ws.clamp((-170.0f64).to_radians());
        assert!((wrap(c) - (-170.0f64).to_radians()).abs() < 1e-12);
        let c = ws.clamp(0.0);
        assert!(
            (wrap(c - 170f64.to_radians())).abs() < 1e-12
                || (wrap(c - 200f64.to_radians())).abs() < 1e-12
        );
    }
}
