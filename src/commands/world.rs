//! `graspbag world show WORLD`: what graspbag understood of a world (docs/world.md) — its
//! fingers with their joints, limits and reach, its objects and its noise.

use std::fmt::Write as _;
use std::io::Write;

use anyhow::Context;
use grasp::contact::Finger;
use grasp::math::Real;
use hand::Hand;
use sim::WorldDoc;
use sim::spatial::{Reach, SpatialSettings};

use super::Outcome;
use crate::cli::{WorldCommand, WorldShowArgs};

/// Runs the verb.
pub fn run(command: &WorldCommand) -> anyhow::Result<Outcome> {
    match command {
        WorldCommand::Show(args) => show(args),
    }
}

fn show(args: &WorldShowArgs) -> anyhow::Result<Outcome> {
    let doc = WorldDoc::load(&args.world)?;
    let mut stdout = std::io::stdout().lock();
    if args.json {
        writeln!(stdout, "{}", serde_json::to_string_pretty(&doc)?)?;
    } else {
        stdout.write_all(describe(&doc)?.as_bytes())?;
    }
    Ok(Outcome::Success)
}

fn mm(v: Real) -> String {
    format!("{:.0}", v * 1000.0)
}

fn range_mm([a, b]: [Real; 2]) -> String {
    format!("{}–{} mm", mm(a), mm(b))
}

/// The world in words.
fn describe(doc: &WorldDoc) -> anyhow::Result<String> {
    let mut s = String::new();
    let kind = match &doc.spatial {
        None => "planar (fingertips in the hand's horizontal plane)",
        Some(SpatialSettings {
            reach: Reach::Arcs, ..
        }) => "3-D geometry, fingertips held to the plane within the planar hand's arcs",
        Some(SpatialSettings {
            reach:
                Reach::Chains {
                    held_to_plane: true,
                    ..
                },
            ..
        }) => "3-D, kinematic chains, fingertips held to the grasp centre's plane",
        Some(_) => "3-D, kinematic chains",
    };
    writeln!(
        s,
        "world {:?} (format {}): {kind}",
        doc.name, doc.graspbag_world
    )?;
    match &doc.spatial {
        Some(SpatialSettings {
            reach: Reach::Chains { hand, initial, .. },
            grasp_centre,
            ..
        }) => {
            let built = Hand::new(hand).context("the world's hand")?;
            let p = hand.palm;
            writeln!(
                s,
                "hand: {}; fingertip radius {} mm; palm at ({}, {}, {}) mm, rpy ({:.1}, {:.1}, \
                 {:.1})°",
                hand.model,
                mm(hand.fingertip_radius),
                mm(p.xyz[0]),
                mm(p.xyz[1]),
                mm(p.xyz[2]),
                p.rpy[0].to_degrees(),
                p.rpy[1].to_degrees(),
                p.rpy[2].to_degrees()
            )?;
            let centre = grasp::math::Point::new(grasp_centre[0], grasp_centre[1], grasp_centre[2]);
            for finger in Finger::ALL {
                let joints: Vec<String> = built
                    .joints(finger)
                    .iter()
                    .map(|j| {
                        format!(
                            "{} [{:.0}°, {:.0}°]",
                            j.name,
                            j.limits[0].to_degrees(),
                            j.limits[1].to_degrees()
                        )
                    })
                    .collect();
                writeln!(s, "  {}: {}", hand::finger_key(finger), joints.join(", "))?;
                let tips = built.sample_tips(finger, 13);
                let distances: Vec<Real> = tips.iter().map(|t| (t - centre).norm()).collect();
                let lo = distances.iter().copied().fold(Real::INFINITY, Real::min);
                let hi = distances.iter().copied().fold(0.0, Real::max);
                writeln!(
                    s,
                    "     reach: fingertip centre {} from the grasp centre",
                    range_mm([lo, hi]),
                )?;
                for radius in REACH_RADII {
                    writeln!(
                        s,
                        "       in the grasp centre's plane at {} mm: azimuth {}",
                        mm(radius),
                        azimuths(&built, finger, &centre, radius)
                    )?;
                }
                if let Some(i) = initial.get(&finger) {
                    writeln!(
                        s,
                        "     starts: azimuth {:.0}°…{:.0}°, elevation {:.0}°…{:.0}°",
                        i.azimuth_deg[0], i.azimuth_deg[1], i.elevation_deg[0], i.elevation_deg[1]
                    )?;
                }
            }
        }
        _ => {
            writeln!(s, "hand: {} (planar arcs)", doc.hand.model)?;
            for ws in &doc.hand.fingers {
                writeln!(
                    s,
                    "  {}: azimuth {:.0}°…{:.0}°",
                    hand::finger_key(ws.finger),
                    ws.arc_deg[0],
                    ws.arc_deg[1]
                )?;
            }
            if let Some(spread) = doc.hand.max_finger_spread_deg {
                writeln!(s, "  fingers 1 and 2 spread at most {spread:.0}°")?;
            }
        }
    }
    let o = &doc.objects;
    writeln!(
        s,
        "objects: cylinder radius {}, height {}; cube edges {}; prism sides {} (each within \
         ±{:.0}%), height {}; offset ≤ {} mm from the grasp centre; edges rounded {} mm",
        range_mm(o.cylinder_radius),
        range_mm(o.cylinder_height),
        range_mm(o.cube_edge),
        range_mm(o.prism_side),
        o.prism_side_spread * 100.0,
        range_mm(o.prism_height),
        mm(o.position_jitter),
        mm(doc.corner_rounding)
    )?;
    let meshes = doc.spatial.as_ref().map_or(&[][..], |w| &w.meshes[..]);
    for mesh in meshes {
        let path = sim::mesh::resolve(&mesh.uri, None).map_err(anyhow::Error::msg)?;
        let data = sim::mesh::read(&path).map_err(anyhow::Error::msg)?;
        let extent: Vec<String> = (0..3)
            .map(|k| {
                let (lo, hi) = data
                    .vertices
                    .iter()
                    .fold((Real::MAX, Real::MIN), |(lo, hi), v| {
                        (lo.min(v[k]), hi.max(v[k]))
                    });
                mm((hi - lo) * mesh.scale[k])
            })
            .collect();
        writeln!(
            s,
            "  mesh {}: {} triangles, {} mm, its origin at the grasp centre (drawn 1 in {})",
            mesh.uri,
            data.triangles.len(),
            extent.join(" × "),
            grasp::trial::ObjectFamily::ALL.len() + meshes.len()
        )?;
    }
    let tilt = doc.spatial.as_ref().map_or([0.0; 2], |w| w.tilt_deg);
    if tilt[1] > 0.0 {
        writeln!(s, "  tilted {:.0}°…{:.0}° from upright", tilt[0], tilt[1])?;
    } else {
        writeln!(s, "  upright")?;
    }
    let n = &doc.noise;
    writeln!(
        s,
        "noise: position σ {} mm per axis; normal σ {:.1}° per tangent axis; load {}–{} N",
        mm(n.position_sigma),
        n.normal_sigma_deg,
        n.load_range[0],
        n.load_range[1]
    )?;
    writeln!(
        s,
        "score: μ0 {}",
        serde_json::to_value(doc.mu0)?.as_str().unwrap_or("?")
    )?;
    Ok(s)
}

/// The distances from the grasp centre (metres) at which `world show` maps a finger's reach:
/// fingertip centres on the study's objects lie between about 33 and 65 mm.
const REACH_RADII: [Real; 3] = [0.035, 0.045, 0.055];

/// The azimuths (degrees, every 5°) at which `finger`'s fingertip centre reaches the point
/// `radius` from the grasp centre in its horizontal plane, as intervals.
fn azimuths(hand: &Hand, finger: Finger, centre: &grasp::math::Point, radius: Real) -> String {
    let bins: Vec<bool> = (0..72)
        .map(|k| {
            let a = (k as Real * 5.0).to_radians();
            let p = centre + grasp::math::Vector::new(a.cos(), a.sin(), 0.0) * radius;
            hand.place(finger, &p, &hand.rest(finger)).reached()
        })
        .collect();
    if bins.iter().all(|b| !b) {
        return "none".to_owned();
    }
    if bins.iter().all(|b| *b) {
        return "all".to_owned();
    }
    // Walk from an unreached bin, so that an interval through 0° is one.
    let start = (0..72).find(|&i| !bins[i]).expect("an unreached bin");
    let mut intervals = Vec::new();
    let mut open: Option<i64> = None;
    for k in 1..=72 {
        let i = (start + k) % 72;
        let deg = |k: usize| {
            let d = (((start + k) % 72) * 5) as i64;
            if d > 180 { d - 360 } else { d }
        };
        match (bins[i], open) {
            (true, None) => open = Some(deg(k)),
            (false, Some(from)) => {
                let to = deg(k - 1);
                let width = (to - from).rem_euclid(360);
                intervals.push(format!("{from}° counter-clockwise to {to}° ({width}°)"));
                open = None;
            }
            _ => {}
        }
    }
    intervals.join(", ")
}
