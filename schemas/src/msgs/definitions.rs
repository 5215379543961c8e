//! Our message definitions: the `.msg` texts (the files in `schemas/msg/`, embedded with
//! `include_str!`, and the upstream ROS 2 Jazzy texts of the standard types ours use), and the
//! schema texts rosbag2 writes for them.

use std::collections::BTreeSet;
use std::sync::OnceLock;

use crate::ros2msg::{Plan, msg_type_name};

/// `graspbag_msgs/msg/Contact`, as in `schemas/msg/Contact.msg`.
pub const CONTACT_MSG: &str = include_str!("../../msg/Contact.msg");
/// `graspbag_msgs/msg/TactileProbe`, as in `schemas/msg/TactileProbe.msg`.
pub const TACTILE_PROBE_MSG: &str = include_str!("../../msg/TactileProbe.msg");
/// `graspbag_msgs/msg/ControllerEvent`, as in `schemas/msg/ControllerEvent.msg`.
pub const CONTROLLER_EVENT_MSG: &str = include_str!("../../msg/ControllerEvent.msg");
/// `graspbag_msgs/msg/ObjectDescription`, as in `schemas/msg/ObjectDescription.msg`.
pub const OBJECT_DESCRIPTION_MSG: &str = include_str!("../../msg/ObjectDescription.msg");
/// `graspbag_msgs/msg/TrialEvent`, as in `schemas/msg/TrialEvent.msg`.
pub const TRIAL_EVENT_MSG: &str = include_str!("../../msg/TrialEvent.msg");
/// `graspbag_msgs/msg/HandJoints`, as in `schemas/msg/HandJoints.msg`.
pub const HAND_JOINTS_MSG: &str = include_str!("../../msg/HandJoints.msg");
/// `std_msgs/msg/Header` (ROS 2 Jazzy).
pub const HEADER_MSG: &str = include_str!("../../msg/std_msgs/Header.msg");
/// `builtin_interfaces/msg/Time` (ROS 2 Jazzy).
pub const TIME_MSG: &str = include_str!("../../msg/builtin_interfaces/Time.msg");
/// `geometry_msgs/msg/Point` (ROS 2 Jazzy).
pub const POINT_MSG: &str = include_str!("../../msg/geometry_msgs/Point.msg");
/// `geometry_msgs/msg/Vector3` (ROS 2 Jazzy).
pub const VECTOR3_MSG: &str = include_str!("../../msg/geometry_msgs/Vector3.msg");
/// `geometry_msgs/msg/Pose` (ROS 2 Jazzy).
pub const POSE_MSG: &str = include_str!("../../msg/geometry_msgs/Pose.msg");
/// `geometry_msgs/msg/Quaternion` (ROS 2 Jazzy).
pub const QUATERNION_MSG: &str = include_str!("../../msg/geometry_msgs/Quaternion.msg");

/// Every definition we know: (`pkg/Type`, `.msg` text).
const DEFINITIONS: &[(&str, &str)] = &[
    ("graspbag_msgs/Contact", CONTACT_MSG),
    ("graspbag_msgs/TactileProbe", TACTILE_PROBE_MSG),
    ("graspbag_msgs/ControllerEvent", CONTROLLER_EVENT_MSG),
    ("graspbag_msgs/ObjectDescription", OBJECT_DESCRIPTION_MSG),
    ("graspbag_msgs/TrialEvent", TRIAL_EVENT_MSG),
    ("graspbag_msgs/HandJoints", HAND_JOINTS_MSG),
    ("std_msgs/Header", HEADER_MSG),
    ("builtin_interfaces/Time", TIME_MSG),
    ("geometry_msgs/Point", POINT_MSG),
    ("geometry_msgs/Vector3", VECTOR3_MSG),
    ("geometry_msgs/Pose", POSE_MSG),
    ("geometry_msgs/Quaternion", QUATERNION_MSG),
];

/// `pkg/msg/Type` or `pkg/Type` → `pkg/Type` (by [`msg_type_name`]'s rule).
fn short_name(type_name: &str) -> Option<String> {
    msg_type_name(type_name).map(|full| full.replacen("/msg/", "/", 1))
}

fn definition(short: &str) -> Option<&'static str> {
    DEFINITIONS
        .iter()
        .find(|(n, _)| *n == short)
        .map(|(_, t)| *t)
}

/// The line rosbag2 puts between the sections of a schema text (80 `=`).
pub(crate) const RULE: &str =
    "================================================================================";

/// The field types a `.msg` text refers to, as rosbag2 finds them: the first word of each line
/// (array suffix removed), primitives left out, bare names taken to be in `package`; sorted.
fn msg_dependencies(text: &str, package: &str) -> BTreeSet<String> {
    const PRIMITIVES: &[&str] = &[
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
        "uint32", "int64", "uint64", "string",
    ];
    let mut deps = BTreeSet::new();
    for line in text.lines() {
        let line = line.trim_start();
        let end = line
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '/'))
            .unwrap_or(line.len());
        let (ty, mut rest) = line.split_at(end);
        if ty.is_empty() {
            continue;
        }
        if let Some(r) = rest.strip_prefix('[') {
            match r.find(']') {
                Some(close) => rest = &r[close + 1..],
                None => continue,
            }
        }
        if !rest.starts_with(char::is_whitespace) || PRIMITIVES.contains(&ty) {
            continue;
        }
        deps.insert(if ty.contains('/') {
            ty.to_string()
        } else {
            format!("{package}/{ty}")
        });
    }
    deps
}

/// The schema text of one of our types as rosbag2 (since 2023) writes it: the type's `.msg` text
/// verbatim, then each dependency once, depth-first with each type's direct dependencies in
/// sorted order, each introduced by `"\n"`, a line of 80 `=` and `MSG: pkg/Type`.
///
/// Takes `pkg/msg/Type` or `pkg/Type`; `None` for a type that is not ours (or a standard type
/// ours use).
///
/// ```
/// let text = schemas::msgs::schema_text("graspbag_msgs/msg/ControllerEvent").unwrap();
/// assert!(text.starts_with(schemas::msgs::CONTROLLER_EVENT_MSG));
/// assert!(text.contains("\nMSG: std_msgs/Header\n"));
/// ```
pub fn schema_text(type_name: &str) -> Option<String> {
    schema_text_of(type_name, definition(&short_name(type_name)?)?)
}

/// The schema text rosbag2 writes for a type `type_name` whose `.msg` text is `msg_text`, when
/// its dependencies are ours or the standard types ours use: `msg_text` verbatim, then each
/// dependency as [`schema_text`] writes it. For a topic of another type beside ours (a camera's
/// `sensor_msgs/msg/Image` needs only `std_msgs/Header`), or a version of one of ours with
/// fields added or taken away.
///
/// `None` for a malformed `type_name` or a dependency we do not know.
///
/// ```
/// let image = "std_msgs/Header header\nuint32 height\nuint32 width\nuint8[] data\n";
/// let text = schemas::msgs::schema_text_of("sensor_msgs/msg/Image", image).unwrap();
/// assert!(text.starts_with(image));
/// assert!(text.contains("\nMSG: std_msgs/Header\n"));
/// assert!(text.contains("\nMSG: builtin_interfaces/Time\n"));
/// let plan = schemas::ros2msg::Plan::from_schema("sensor_msgs/msg/Image", &text).unwrap();
/// assert_eq!(plan.root().fields.len(), 4);
/// ```
pub fn schema_text_of(type_name: &str, msg_text: &str) -> Option<String> {
    let root = short_name(type_name)?;
    let mut seen = BTreeSet::new();
    let mut out = String::new();
    append_recursive(&root, msg_text, &mut seen, &mut out)?;
    Some(out)
}

fn append_recursive(
    name: &str,
    text: &str,
    seen: &mut BTreeSet<String>,
    out: &mut String,
) -> Option<()> {
    out.push_str(text);
    let package = name.split('/').next()?;
    for dep in msg_dependencies(text, package) {
        if seen.insert(dep.clone()) {
            let dep_text = definition(&dep)?;
            out.push('\n');
            out.push_str(RULE);
            out.push_str("\nMSG: ");
            out.push_str(&dep);
            out.push('\n');
            append_recursive(&dep, dep_text, seen, out)?;
        }
    }
    Some(())
}

/// The decoding plan of one of our types, parsed once from its own schema text.
pub(super) fn our_plan(type_name: &'static str) -> &'static Plan {
    static PLANS: OnceLock<Vec<(String, Plan)>> = OnceLock::new();
    let plans = PLANS.get_or_init(|| {
        DEFINITIONS
            .iter()
            .map(|(short, _)| {
                let (pkg, name) = short.split_once('/').expect("pkg/Type");
                let full = format!("{pkg}/msg/{name}");
                let text = schema_text(&full).expect("our definitions are complete");
                let plan = Plan::from_schema(&full, &text).expect("our schemas parse");
                (full, plan)
            })
            .collect()
    });
    plans
        .iter()
        .find(|(n, _)| n == type_name)
        .map(|(_, p)| p)
        .expect("a RosMessage's TYPE_NAME is in DEFINITIONS")
}
