//! The world document (docs/world.md): one versioned JSON file that describes a world — its
//! hand, its tactile noise, its objects — for `--world FILE` and `graspbag world show`. The
//! controller's settings stay with the policy, the seed with the run.
//!
//! A world is the planar world (`"spatial"` absent: the study's published figures) or a 3-D
//! world (`"spatial"`: [`SpatialSettings`], whose hand is the planar hand's arcs held to the
//! plane, or kinematic chains). A chains hand's `urdf` file is read relative to the document's
//! folder and carried as text, so the recording's metadata record rebuilds it.

use std::path::Path;

use grasp::controller::ControllerSettings;
use grasp::math::Real;
use grasp::mu0::Mu0Method;
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::object::ObjectDistributions;
use crate::settings::{HandSettings, NoiseSettings, SimSettings, WorldSettings};
use crate::spatial::{InitialDirections, Reach, SpatialSettings, WORLD_FORMAT};

/// The largest world document read (bytes).
pub const MAX_WORLD_BYTES: u64 = 1 << 20;

/// The study's world, the default of `experiment` and `simulate`: the 3-D world, since its
/// study shows the paper's point (issue 12). `planar` reproduces the published planar figures.
pub const DEFAULT_WORLD: &str = "stanford-jpl-3d";

/// The names of the worlds that ship with graspbag ([`WorldDoc::named`]).
pub const NAMED_WORLDS: [&str; 3] = ["planar", "planar-3d", "stanford-jpl-3d"];

/// A world document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldDoc {
    /// The format version, [`WORLD_FORMAT`].
    pub graspbag_world: u32,
    /// The world's name.
    #[serde(default)]
    pub name: String,
    /// The planar hand: its fingers' arcs (the planar world's, and a 3-D world's with arcs).
    #[serde(default)]
    pub hand: HandSettings,
    /// The tactile noise.
    #[serde(default)]
    pub noise: NoiseSettings,
    /// Object sizes and placement.
    #[serde(default)]
    pub objects: ObjectDistributions,
    /// Radius (metres) of the rounding of the edges of cubes and prisms.
    #[serde(default = "default_rounding")]
    pub corner_rounding: Real,
    /// How the final grasp's μ0 is computed: `"exact"` (the default) or `"heuristic"`.
    #[serde(default = "default_mu0")]
    pub mu0: Mu0Method,
    /// The 3-D world; absent in the planar world.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spatial: Option<SpatialSettings>,
}

fn default_rounding() -> Real {
    WorldSettings::default().corner_rounding
}

fn default_mu0() -> Mu0Method {
    Mu0Method::Bisection
}

impl WorldDoc {
    /// The planar world of the study (docs/design.md §5a).
    pub fn planar() -> WorldDoc {
        let settings = SimSettings::default();
        WorldDoc {
            graspbag_world: WORLD_FORMAT,
            name: "planar".to_owned(),
            hand: settings.hand,
            noise: settings.noise,
            objects: settings.simulator.objects,
            corner_rounding: settings.simulator.corner_rounding,
            mu0: settings.simulator.mu0,
            spatial: None,
        }
    }

    /// The planar world computed by the 3-D world's geometry: its objects as solids, its
    /// fingertips held to the plane within the planar hand's arcs (the special case that
    /// holds the 3-D world to the planar one).
    pub fn planar_3d() -> WorldDoc {
        WorldDoc {
            name: "planar-3d".to_owned(),
            spatial: Some(SpatialSettings {
                graspbag_world: WORLD_FORMAT,
                name: "planar-3d".to_owned(),
                reach: Reach::Arcs,
                grasp_centre: [0.0; 3],
                tilt_deg: [0.0, 0.0],
                meshes: Vec::new(),
            }),
            ..WorldDoc::planar()
        }
    }

    /// The default 3-D world: the Stanford/JPL-like hand of kinematic chains
    /// ([`hand::stanford_jpl`]), fingertips free in 3-D, objects tilted up to 30°.
    pub fn stanford_jpl_3d() -> WorldDoc {
        let initial = |azimuth: [Real; 2]| InitialDirections {
            azimuth_deg: azimuth,
            elevation_deg: [-10.0, 10.0],
        };
        WorldDoc {
            name: "stanford-jpl-3d".to_owned(),
            spatial: Some(SpatialSettings {
                graspbag_world: WORLD_FORMAT,
                name: "stanford-jpl-3d".to_owned(),
                reach: Reach::Chains {
                    hand: Box::new(hand::stanford_jpl()),
                    initial: [
                        (grasp::contact::Finger::T, initial([-108.0, -72.0])),
                        (grasp::contact::Finger::F1, initial([22.0, 58.0])),
                        (grasp::contact::Finger::F2, initial([122.0, 158.0])),
                    ]
                    .into(),
                    held_to_plane: false,
                },
                grasp_centre: [0.0; 3],
                tilt_deg: [0.0, 30.0],
                meshes: Vec::new(),
            }),
            ..WorldDoc::planar()
        }
    }

    /// A world that ships with graspbag, by name ([`NAMED_WORLDS`]).
    pub fn named(name: &str) -> Option<WorldDoc> {
        match name {
            "planar" => Some(WorldDoc::planar()),
            "planar-3d" => Some(WorldDoc::planar_3d()),
            "stanford-jpl-3d" => Some(WorldDoc::stanford_jpl_3d()),
            _ => None,
        }
    }

    /// A named world, or else the world document at `path` (a regular file of at most
    /// [`MAX_WORLD_BYTES`]), its hand's URDF read relative to the document's folder; checked as
    /// a simulator would.
    pub fn load(name_or_path: &str) -> Result<WorldDoc, SimError> {
        if let Some(doc) = WorldDoc::named(name_or_path) {
            return Ok(doc);
        }
        let path = Path::new(name_or_path);
        let text =
            schemas::input::read_to_string_capped(path, MAX_WORLD_BYTES).map_err(|source| {
                SimError::WorldIo {
                    path: path.to_owned(),
                    source,
                }
            })?;
        let doc: WorldDoc =
            serde_json::from_str(&text).map_err(|source| SimError::BadWorldFile {
                path: path.to_owned(),
                what: source.to_string(),
            })?;
        let bad = |what: String| SimError::BadWorldFile {
            path: path.to_owned(),
            what,
        };
        if doc.graspbag_world != WORLD_FORMAT {
            return Err(bad(format!(
                "graspbag_world is {} (this version reads {WORLD_FORMAT})",
                doc.graspbag_world
            )));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        let doc = doc.resolve(base).map_err(bad)?;
        crate::Simulator::new(doc.settings(0, ControllerSettings::default()))
            .map_err(|e| bad(e.to_string()))?;
        Ok(doc)
    }

    /// The document with its hand's chains as URDF text, and its meshes' relative paths made
    /// absolute (against `base`, the document's folder).
    fn resolve(mut self, base: &Path) -> Result<WorldDoc, String> {
        if let Some(spatial) = &mut self.spatial {
            if let Reach::Chains { hand, .. } = &mut spatial.reach {
                **hand = hand.resolve(base).map_err(|e| e.to_string())?;
            }
            let base = crate::mesh::absolute(base);
            for mesh in &mut spatial.meshes {
                let path = crate::mesh::resolve(&mesh.uri, Some(&base))
                    .map_err(|what| format!("world.meshes: {what}"))?;
                mesh.uri = path.to_string_lossy().into_owned();
            }
        }
        Ok(self)
    }

    /// The document with its meshes' paths relative to `folder` (absolute), where a recording
    /// in `folder` will find them: a recording's `mesh_uri`s are relative to the recording.
    /// Absolute paths stay when they share no root with `folder`, and URIs (`package://`) stay.
    pub fn with_meshes_relative_to(mut self, folder: &Path) -> WorldDoc {
        if let Some(spatial) = &mut self.spatial {
            for mesh in &mut spatial.meshes {
                let path = Path::new(&mesh.uri);
                if path.is_absolute() {
                    mesh.uri = crate::mesh::relative_to(path, folder)
                        .to_string_lossy()
                        .into_owned();
                }
            }
        }
        self
    }

    /// The simulator settings of this world with `controller` and the stream's `seed`.
    pub fn settings(&self, seed: u64, controller: ControllerSettings) -> SimSettings {
        let mut spatial = self.spatial.clone();
        if let Some(s) = &mut spatial
            && s.name.is_empty()
        {
            s.name.clone_from(&self.name);
        }
        SimSettings {
            hand: self.hand.clone(),
            controller,
            noise: self.noise.clone(),
            simulator: WorldSettings {
                seed,
                corner_rounding: self.corner_rounding,
                objects: self.objects.clone(),
                mu0: self.mu0,
                ..WorldSettings::default()
            },
            world: spatial,
        }
    }
}
