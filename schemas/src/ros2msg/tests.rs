use super::*;

fn field_summary(plan: &Plan) -> Vec<String> {
    plan.root()
        .fields
        .iter()
        .map(|f| format!("{} {}", plan.describe(f), f.name))
        .collect()
}

/// Found by fuzzing (fuzz/regressions/ros2msg_schema/duplicate-field-name): a plan with two
/// fields of one name decoded values it could not encode again.
#[test]
fn two_fields_of_one_name_are_refused() {
    let separator = "=".repeat(80);
    for (text, type_name) in [
        ("uint32 a\nstring a\n".to_owned(), "test_msgs/msg/Dup"),
        (
            format!("b/Inner x\n{separator}\nMSG: b/Inner\nint8 y\nint8 y\n"),
            "b/Inner",
        ),
    ] {
        match Plan::from_schema("test_msgs/msg/Dup", &text) {
            Err(SchemaError::Syntax {
                reason,
                type_name: t,
                ..
            }) => {
                assert!(reason.contains("second field"), "{reason}");
                assert!(t.ends_with(type_name.rsplit('/').next().unwrap()), "{t}");
            }
            other => panic!("{text:?}: {other:?}"),
        }
    }
}

#[test]
fn parses_every_builtin_and_array_form() {
    let text = "\
# a comment
bool a
byte b
char c
int8 d
uint8 e
int16 f
uint16 g
int32 h
uint32 i
int64 j
uint64 k
float32 l
float64 m  # trailing comment
string n \"default\"
wstring o
string<=5 p
int32[] q
int32[<=3] r
float64[4] s
string<=2[<=3] t
uint8 CONST=3
string NAME = \"a # b\"
";
    let plan = Plan::from_schema("p/msg/All", text).unwrap();
    assert_eq!(
        field_summary(&plan),
        [
            "bool a",
            "byte b",
            "char c",
            "int8 d",
            "uint8 e",
            "int16 f",
            "uint16 g",
            "int32 h",
            "uint32 i",
            "int64 j",
            "uint64 k",
            "float32 l",
            "float64 m",
            "string n",
            "wstring o",
            "string<=5 p",
            "int32[] q",
            "int32[<=3] r",
            "float64[4] s",
            "string<=2[<=3] t"
        ]
    );
    assert_eq!(&*plan.root().name, "p/msg/All");
}

#[test]
fn stripped_variant_with_dependencies_in_field_order_and_msg_namespace() {
    // No comments, no blank lines, `pkg/msg/Type` headers, dependencies in field order.
    let text = "std_msgs/msg/Header header\nuint32 trial_id\nuint32 probe_index\n\
graspbag_msgs/msg/Contact[] contacts\n\
================================================================================\n\
MSG: std_msgs/msg/Header\nbuiltin_interfaces/msg/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/msg/Time\nint32 sec\nuint32 nanosec\n\
================================================================================\n\
MSG: graspbag_msgs/msg/Contact\nuint8 FINGER_T=0\nuint8 finger\nbool in_contact\n\
geometry_msgs/msg/Point position\ngeometry_msgs/msg/Vector3 normal\nfloat64 normal_force\n\
================================================================================\n\
MSG: geometry_msgs/msg/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n\
================================================================================\n\
MSG: geometry_msgs/msg/Point\nfloat64 x\nfloat64 y\nfloat64 z";
    let plan = Plan::from_schema("graspbag_msgs/msg/TactileProbe", text).unwrap();
    assert_eq!(
        field_summary(&plan),
        [
            "std_msgs/msg/Header header",
            "uint32 trial_id",
            "uint32 probe_index",
            "graspbag_msgs/msg/Contact[] contacts"
        ]
    );
}

#[test]
fn bare_names_resolve_in_the_same_package_then_by_unique_name() {
    let text = "Inner a\nHeader h\n===\nMSG: pkg/Inner\nint8 x\n===\nMSG: std_msgs/Header\nstring frame_id";
    let plan = Plan::from_schema("pkg/Outer", text).unwrap();
    assert_eq!(
        field_summary(&plan),
        ["pkg/msg/Inner a", "std_msgs/msg/Header h"]
    );
}

#[test]
fn unknown_type_is_named() {
    let e = Plan::from_schema("pkg/msg/A", "int8 x\nother_pkg/Missing m\n").unwrap_err();
    assert_eq!(
        e,
        SchemaError::UnknownType {
            root: "pkg/msg/A".into(),
            line: 2,
            type_name: "pkg/msg/A".into(),
            referenced: "other_pkg/Missing".into()
        }
    );
    assert!(e.to_string().contains("other_pkg/Missing"));
}

#[test]
fn syntax_errors_name_the_line_and_type() {
    let text = "int8 x\n===\nMSG: pkg/B\nint8\n";
    let e = Plan::from_schema("pkg/A", text).unwrap_err();
    match &e {
        SchemaError::Syntax {
            type_name, line, ..
        } => {
            assert_eq!(type_name, "pkg/msg/B");
            assert_eq!(*line, 4);
        }
        other => panic!("{other:?}"),
    }
    for bad in [
        "int8[x] a",
        "int8[3 a",
        "3bad x",
        "pkg/ a",
        "int8 9x",
        "string<=q s",
    ] {
        assert!(
            matches!(
                Plan::from_schema("pkg/A", bad),
                Err(SchemaError::Syntax { .. })
            ),
            "{bad}"
        );
    }
}

#[test]
fn recursion_and_idl_are_refused() {
    let e = Plan::from_schema("pkg/A", "pkg/A inner").unwrap_err();
    assert!(matches!(e, SchemaError::Recursive { .. }), "{e:?}");
    let e = Plan::from_schema("pkg/A", "B b\n===\nMSG: pkg/B\nA a").unwrap_err();
    assert!(matches!(e, SchemaError::Recursive { .. }), "{e:?}");
    let e = Plan::from_schema("pkg/A", "===\nIDL: pkg/msg/A\nmodule pkg {};").unwrap_err();
    assert!(matches!(e, SchemaError::NotRos2Msg { .. }), "{e:?}");
}

#[test]
fn time_is_supplied_when_left_out() {
    let plan = Plan::from_schema("pkg/A", "builtin_interfaces/Time t").unwrap();
    let t = match plan.root().fields[0].elem {
        ElemType::Struct(i) => plan.struct_at(i),
        _ => unreachable!(),
    };
    assert_eq!(t.fields.len(), 2);
    assert_eq!(t.min_size, 8);
}

#[test]
fn same_layout_ignores_comments_and_defaults() {
    let a = Plan::from_schema("p/A", "# c\nfloat64 x 0\nfloat64 y\n").unwrap();
    let b = Plan::from_schema("p/A", "float64 x\n\nfloat64 y # c\n").unwrap();
    let c = Plan::from_schema("p/A", "float64 x\nfloat32 y\n").unwrap();
    assert!(a.same_layout(&b));
    assert!(!a.same_layout(&c));
}

#[test]
fn a_top_level_type_headed_by_its_own_msg_line() {
    let text = "================================================================================\n\
                MSG: p/msg/A\nint8 x\nB b\n===\nMSG: p/B\nint16 y";
    let plan = Plan::from_schema("p/msg/A", text).unwrap();
    assert_eq!(field_summary(&plan), ["int8 x", "p/msg/B b"]);
}

#[test]
fn bad_type_name() {
    assert!(matches!(
        Plan::from_schema("nope", "int8 x"),
        Err(SchemaError::BadTypeName { .. })
    ));
}

/// rosbag2 records a service's event topic with the `.srv` text: a `---` line, which was a
/// syntax error "expected a type and a field name"; it is refused by what it is.
#[test]
fn a_service_definition_is_named_as_such() {
    let e = Plan::from_schema(
        "example_interfaces/srv/AddTwoInts_Event",
        "int64 a\nint64 b\n---\nint64 sum\n",
    )
    .unwrap_err();
    assert_eq!(
        e,
        SchemaError::ServiceOrAction {
            root: "example_interfaces/msg/AddTwoInts_Event".into(),
            line: 3
        }
    );
    assert!(e.to_string().contains(".srv"), "{e}");
}

/// One rule for type names: `pkg/Type` and `pkg/msg/Type` are the same message type, other
/// namespaces are not message types.
#[test]
fn message_type_names_have_one_spelling() {
    for name in ["pkg/T", "pkg/msg/T", " pkg/msg/T "] {
        assert_eq!(msg_type_name(name).as_deref(), Some("pkg/msg/T"), "{name}");
    }
    for name in [
        "pkg/srv/T",
        "pkg/action/T",
        "T",
        "pkg/msg/T/U",
        "pkg/",
        "9pkg/T",
        "",
    ] {
        assert_eq!(msg_type_name(name), None, "{name}");
    }
    let srv = Plan::from_schema("pkg/srv/T_Request", "int8 x\n").unwrap();
    assert!(!srv.in_msg_namespace);
    assert!(
        Plan::from_schema("pkg/T", "int8 x\n")
            .unwrap()
            .in_msg_namespace
    );
}
