//! The Arrow schemas of the three observation tables that `ingest` writes (docs/design.md §4).
//!
//! An independent checker reads these types, so they are spelled out exactly:
//!
//! ```text
//! probes     session utf8, trial_id uint32, probe_index uint32, stamp_ns int64,
//!            segment int32 (null outside segments), contact_set utf8 (null outside segments),
//!            contacts list<struct<finger uint8, in_contact bool,
//!                                 position fixed_size_list<double,3>,
//!                                 normal fixed_size_list<double,3>, normal_force double>>,
//!            epsilon double, epsilon_dot double, converged bool
//! segments   session utf8, trial_id uint32, segment int32, contact_set utf8, first_probe uint32,
//!            last_probe uint32, n_probes uint32, converged bool, epsilon_final double
//! trials     session utf8, trial_id uint32, object_label utf8, object_dimensions list<double>,
//!            object_pose fixed_size_list<double,7> (x y z qx qy qz qw), object_mesh_uri utf8,
//!            n_probes uint32, end_reason utf8, mu0 double, score double, mu0_source utf8
//! ```
//!
//! Columns are non-null except probes' `segment` and `contact_set` and trials' object fields,
//! `end_reason` and `mu0_source`. Nested children — the `item` of lists and fixed-size lists and
//! the fields of the contact struct — carry the arrow-rs and pyarrow defaults (named `item`,
//! nullable), so that the types compare equal to `pa.list_(pa.float64(), 3)` and the like; ingest
//! never writes a null inside them. ε, ε̇, μ0 and score are NaN, never null, when undefined.
//!
//! ```
//! use arrow_schema::DataType;
//! let probes = schemas::dataset::probes_schema();
//! assert_eq!(probes.field_with_name("stamp_ns").unwrap().data_type(), &DataType::Int64);
//! assert!(probes.field_with_name("segment").unwrap().is_nullable());
//! ```

use std::sync::Arc;

use arrow_schema::{DataType, Field, Fields, Schema, SchemaRef};

/// The child field name of list and fixed-size-list columns (arrow-rs and pyarrow default).
pub const LIST_ITEM: &str = "item";

/// File name of the manifest in a dataset directory: the dataset's one commit point.
pub const MANIFEST_FILE: &str = "manifest.json";

/// One of the three tables of a dataset; each is a directory of one Parquet part per source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TableKind {
    /// `probes/`: one row per probe.
    Probes,
    /// `segments/`: one row per controller segment.
    Segments,
    /// `trials/`: one row per trial.
    Trials,
}

impl TableKind {
    /// The three tables, in the order ingest writes them.
    pub const ALL: [TableKind; 3] = [TableKind::Probes, TableKind::Segments, TableKind::Trials];

    /// The table's name, which is also its directory in the dataset.
    pub fn name(self) -> &'static str {
        match self {
            TableKind::Probes => "probes",
            TableKind::Segments => "segments",
            TableKind::Trials => "trials",
        }
    }

    /// The table's Arrow schema.
    pub fn schema(self) -> SchemaRef {
        match self {
            TableKind::Probes => probes_schema(),
            TableKind::Segments => segments_schema(),
            TableKind::Trials => trials_schema(),
        }
    }
}

impl std::fmt::Display for TableKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// `fixed_size_list<double, n>` with the default `item` child.
pub fn fixed_doubles(n: i32) -> DataType {
    DataType::FixedSizeList(Arc::new(Field::new(LIST_ITEM, DataType::Float64, true)), n)
}

/// The fields of one Contact struct in the probes' `contacts` column, in message order:
/// finger uint8, in_contact bool, position fixed_size_list<double,3> (metres, hand frame),
/// normal fixed_size_list<double,3> (outward), normal_force double (newtons).
pub fn contact_fields() -> Fields {
    Fields::from(vec![
        Field::new("finger", DataType::UInt8, true),
        Field::new("in_contact", DataType::Boolean, true),
        Field::new("position", fixed_doubles(3), true),
        Field::new("normal", fixed_doubles(3), true),
        Field::new("normal_force", DataType::Float64, true),
    ])
}

/// The type of the probes' `contacts` column: `list<struct<…>>` with the default `item` child.
pub fn contacts_type() -> DataType {
    DataType::List(Arc::new(Field::new(
        LIST_ITEM,
        DataType::Struct(contact_fields()),
        true,
    )))
}

/// The type of the trials' `object_dimensions` column: `list<double>`, default `item` child.
pub fn dimensions_type() -> DataType {
    DataType::List(Arc::new(Field::new(LIST_ITEM, DataType::Float64, true)))
}

/// The probes table: one row per recorded probe; a part's rows sorted by (trial_id, probe_index).
pub fn probes_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        Field::new("session", DataType::Utf8, false),
        Field::new("trial_id", DataType::UInt32, false),
        Field::new("probe_index", DataType::UInt32, false),
        Field::new("stamp_ns", DataType::Int64, false),
        Field::new("segment", DataType::Int32, true),
        Field::new("contact_set", DataType::Utf8, true),
        Field::new("contacts", contacts_type(), false),
        Field::new("epsilon", DataType::Float64, false),
        Field::new("epsilon_dot", DataType::Float64, false),
        Field::new("converged", DataType::Boolean, false),
    ]))
}

/// The segments table: one row per controller segment; a part's rows sorted by (trial_id, segment).
pub fn segments_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        Field::new("session", DataType::Utf8, false),
        Field::new("trial_id", DataType::UInt32, false),
        Field::new("segment", DataType::Int32, false),
        Field::new("contact_set", DataType::Utf8, false),
        Field::new("first_probe", DataType::UInt32, false),
        Field::new("last_probe", DataType::UInt32, false),
        Field::new("n_probes", DataType::UInt32, false),
        Field::new("converged", DataType::Boolean, false),
        Field::new("epsilon_final", DataType::Float64, false),
    ]))
}

/// The trials table: one row per trial; a part's rows sorted by trial_id. `object_pose` is
/// x y z qx qy qz qw (object frame in the hand frame, metres).
pub fn trials_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        Field::new("session", DataType::Utf8, false),
        Field::new("trial_id", DataType::UInt32, false),
        Field::new("object_label", DataType::Utf8, true),
        Field::new("object_dimensions", dimensions_type(), true),
        Field::new("object_pose", fixed_doubles(7), true),
        Field::new("object_mesh_uri", DataType::Utf8, true),
        Field::new("n_probes", DataType::UInt32, false),
        Field::new("end_reason", DataType::Utf8, true),
        Field::new("mu0", DataType::Float64, false),
        Field::new("score", DataType::Float64, false),
        Field::new("mu0_source", DataType::Utf8, true),
    ]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(s: &Schema) -> Vec<&str> {
        s.fields().iter().map(|f| f.name().as_str()).collect()
    }

    #[test]
    fn column_names_and_order_are_the_contract() {
        assert_eq!(
            names(&probes_schema()),
            [
                "session",
                "trial_id",
                "probe_index",
                "stamp_ns",
                "segment",
                "contact_set",
                "contacts",
                "epsilon",
                "epsilon_dot",
                "converged"
            ]
        );
        assert_eq!(
            names(&segments_schema()),
            [
                "session",
                "trial_id",
                "segment",
                "contact_set",
                "first_probe",
                "last_probe",
                "n_probes",
                "converged",
                "epsilon_final"
            ]
        );
        assert_eq!(
            names(&trials_schema()),
            [
                "session",
                "trial_id",
                "object_label",
                "object_dimensions",
                "object_pose",
                "object_mesh_uri",
                "n_probes",
                "end_reason",
                "mu0",
                "score",
                "mu0_source"
            ]
        );
    }

    #[test]
    fn only_the_listed_columns_are_nullable() {
        let nullable = |s: SchemaRef| -> Vec<String> {
            s.fields()
                .iter()
                .filter(|f| f.is_nullable())
                .map(|f| f.name().clone())
                .collect()
        };
        assert_eq!(nullable(probes_schema()), ["segment", "contact_set"]);
        assert!(nullable(segments_schema()).is_empty());
        assert_eq!(
            nullable(trials_schema()),
            [
                "object_label",
                "object_dimensions",
                "object_pose",
                "object_mesh_uri",
                "end_reason",
                "mu0_source"
            ]
        );
    }

    #[test]
    fn nested_types_are_exact() {
        let s = probes_schema();
        let DataType::List(item) = s.field_with_name("contacts").unwrap().data_type() else {
            panic!("contacts is not a list");
        };
        assert_eq!(item.name(), "item");
        let DataType::Struct(fields) = item.data_type() else {
            panic!("contacts item is not a struct");
        };
        assert_eq!(
            fields
                .iter()
                .map(|f| (f.name().as_str(), f.data_type().clone()))
                .collect::<Vec<_>>(),
            [
                ("finger", DataType::UInt8),
                ("in_contact", DataType::Boolean),
                ("position", fixed_doubles(3)),
                ("normal", fixed_doubles(3)),
                ("normal_force", DataType::Float64),
            ]
        );
        let t = trials_schema();
        assert_eq!(
            t.field_with_name("object_pose").unwrap().data_type(),
            &fixed_doubles(7)
        );
        assert_eq!(
            t.field_with_name("object_dimensions").unwrap().data_type(),
            &dimensions_type()
        );
    }
}
