//! The harness's one CSV writer and reader: a table is a slice of serde records, one
//! row each, its columns the records' fields in declaration order.
//!
//! A nested struct's fields are columns of their own, inline, under their own names (the
//! runner's `EpisodeMetrics` inside `EpisodeRecord`, say); a map's entries likewise,
//! under their keys (a sweep's swept fields). Every float column declares its format on
//! its field (`crane_core::cells`): a float without one is refused, so a column has one
//! format wherever it is written. Booleans are `0`/`1`, `None` an empty cell, enums'
//! unit variants their names. Reading goes the other way by column name (extra columns
//! are ignored); an empty float cell is NaN.

use std::collections::HashMap;
use std::fmt::Display;

use serde::de::{self, DeserializeOwned, IntoDeserializer, Visitor};
use serde::ser::{self, Serialize};

/// A table that could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// A record's type does not fit the table's rules (a float without a format, a
    /// sequence, ...), or a cell does not read as its field.
    #[error("{0}")]
    Cell(String),
    /// The CSV layer failed.
    #[error(transparent)]
    Csv(#[from] csv::Error),
    /// Writing the bytes failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl ser::Error for TableError {
    fn custom<T: Display>(msg: T) -> TableError {
        TableError::Cell(msg.to_string())
    }
}

impl de::Error for TableError {
    fn custom<T: Display>(msg: T) -> TableError {
        TableError::Cell(msg.to_string())
    }
}

/// One row as (column, cell) pairs, in column order.
pub fn cells<T: Serialize>(row: &T) -> Result<Vec<(String, String)>, TableError> {
    let mut s = RowSer::default();
    row.serialize(&mut s)?;
    Ok(s.out)
}

/// The column names of `T`'s rows.
pub fn columns<T: Serialize + Default>() -> Result<Vec<String>, TableError> {
    Ok(cells(&T::default())?.into_iter().map(|(c, _)| c).collect())
}

/// The bytes of a CSV table of `rows`: the header from `T`'s fields, then a row each.
pub fn table_bytes<T: Serialize + Default>(rows: &[T]) -> Result<Vec<u8>, TableError> {
    let header = columns::<T>()?;
    write_rows(
        &header,
        rows.iter()
            .map(|r| Ok(cells(r)?.into_iter().map(|(_, c)| c).collect())),
    )
}

/// The bytes of a CSV table with `header` and the rows' cells (rows whose columns are
/// only known at run time, as a sweep's).
pub fn write_rows(
    header: &[String],
    rows: impl Iterator<Item = Result<Vec<String>, TableError>>,
) -> Result<Vec<u8>, TableError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    for r in rows {
        let r = r?;
        if r.len() != header.len() {
            return Err(TableError::Cell(format!(
                "a row of {} cells under {} columns",
                r.len(),
                header.len()
            )));
        }
        w.write_record(&r)?;
    }
    w.into_inner()
        .map_err(|e| TableError::Io(std::io::Error::other(e.to_string())))
}

/// Reads a CSV table into records by column name.
pub fn read_table<T: DeserializeOwned>(bytes: &[u8]) -> Result<Vec<T>, TableError> {
    let mut r = csv::Reader::from_reader(bytes);
    let header: Vec<String> = r.headers()?.iter().map(str::to_string).collect();
    let mut out = Vec::new();
    for (k, rec) in r.records().enumerate() {
        let rec = rec?;
        let map: HashMap<&str, &str> = header.iter().map(String::as_str).zip(rec.iter()).collect();
        let row = T::deserialize(RowDe {
            map: &map,
            name: None,
        })
        .map_err(|e| TableError::Cell(format!("row {}: {e}", k + 1)))?;
        out.push(row);
    }
    Ok(out)
}

#[derive(Default)]
struct RowSer {
    key: Option<String>,
    out: Vec<(String, String)>,
}

impl RowSer {
    fn push(&mut self, cell: String) -> Result<(), TableError> {
        let key = self
            .key
            .clone()
            .ok_or_else(|| TableError::Cell(format!("a value `{cell}` outside a record")))?;
        self.out.push((key, cell));
        Ok(())
    }
}

fn unsupported(what: &str) -> TableError {
    TableError::Cell(format!("a table cannot hold {what}"))
}

impl ser::Serializer for &mut RowSer {
    type Ok = ();
    type Error = TableError;
    type SerializeSeq = ser::Impossible<(), TableError>;
    type SerializeTuple = ser::Impossible<(), TableError>;
    type SerializeTupleStruct = ser::Impossible<(), TableError>;
    type SerializeTupleVariant = ser::Impossible<(), TableError>;
    type SerializeMap = Self;
    type SerializeStruct = Self;
    type SerializeStructVariant = ser::Impossible<(), TableError>;

    fn serialize_bool(self, v: bool) -> Result<(), TableError> {
        self.push(if v { "1" } else { "0" }.into())
    }
    fn serialize_i8(self, v: i8) -> Result<(), TableError> {
        self.push(v.to_string())
    }
    fn serialize_i16(self, v: i16) -> Result<(), TableError> {
        self.push(v.to_string())
    }
    fn serialize_i32(self, v: i32) -> Result<(), TableError> {
        self.push(v.to_string())
    }
    fn serialize_i64(self, v: i64) -> Result<(), TableError> {
        self.push(v.to_string())
    }
    fn serialize_u8(self, v: u8) -> Result<(), TableError> {
        self.push(v.to_string())
    }
    fn serialize_u16(self, v: u16) -> Result<(), TableError> {
        self.push(v.to_string())
    }
    fn serialize_u32(self, v: u32) -> Result<(), TableError> {
        self.push(v.to_string())
    }
    fn serialize_u64(self, v: u64) -> Result<(), TableError> {
        self.push(v.to_string())
    }
    fn serialize_f32(self, _: f32) -> Result<(), TableError> {
        Err(self.float())
    }
    fn serialize_f64(self, _: f64) -> Result<(), TableError> {
        Err(self.float())
    }
    fn serialize_char(self, v: char) -> Result<(), TableError> {
        self.push(v.to_string())
    }
    fn serialize_str(self, v: &str) -> Result<(), TableError> {
        self.push(v.to_string())
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), TableError> {
        Err(unsupported("bytes"))
    }
    fn serialize_none(self) -> Result<(), TableError> {
        self.push(String::new())
    }
    fn serialize_some<T: ?Sized + Serialize>(self, v: &T) -> Result<(), TableError> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), TableError> {
        self.push(String::new())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), TableError> {
        self.push(String::new())
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
    ) -> Result<(), TableError> {
        self.push(variant.to_string())
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<(), TableError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), TableError> {
        Err(unsupported("an enum with data"))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, TableError> {
        Err(unsupported("a sequence"))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, TableError> {
        Err(unsupported("a tuple"))
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, TableError> {
        Err(unsupported("a tuple struct"))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, TableError> {
        Err(unsupported("an enum with data"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self, TableError> {
        Ok(self)
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, TableError> {
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, TableError> {
        Err(unsupported("an enum with data"))
    }
}

impl RowSer {
    fn float(&self) -> TableError {
        TableError::Cell(format!(
            "column `{}`: a float column needs its format (crane_core::cells)",
            self.key.as_deref().unwrap_or("?")
        ))
    }
}

impl ser::SerializeStruct for &mut RowSer {
    type Ok = ();
    type Error = TableError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), TableError> {
        self.key = Some(key.to_string());
        v.serialize(&mut **self)
    }
    fn end(self) -> Result<(), TableError> {
        Ok(())
    }
}

impl ser::SerializeMap for &mut RowSer {
    type Ok = ();
    type Error = TableError;
    fn serialize_key<T: ?Sized + Serialize>(&mut self, key: &T) -> Result<(), TableError> {
        let mut k = RowSer {
            key: Some(String::new()),
            out: Vec::new(),
        };
        key.serialize(&mut k)?;
        match k.out.as_slice() {
            [(_, name)] => {
                self.key = Some(name.clone());
                Ok(())
            }
            _ => Err(unsupported("a map whose keys are not names")),
        }
    }
    fn serialize_value<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), TableError> {
        v.serialize(&mut **self)
    }
    fn end(self) -> Result<(), TableError> {
        Ok(())
    }
}

/// A row (column name to cell) read as a record, or as a struct nested in one (`name`:
/// the field it fills, for messages).
#[derive(Clone, Copy)]
struct RowDe<'a> {
    map: &'a HashMap<&'a str, &'a str>,
    name: Option<&'static str>,
}

impl RowDe<'_> {
    fn missing(&self) -> TableError {
        TableError::Cell(format!("no column `{}`", self.name.unwrap_or("?")))
    }
}

impl<'de> de::Deserializer<'de> for RowDe<'_> {
    type Error = TableError;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, TableError> {
        Err(self.missing())
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, TableError> {
        visitor.visit_map(Fields {
            row: self,
            fields: fields.iter(),
            next: None,
        })
    }

    fn deserialize_option<V: Visitor<'de>>(self, _: V) -> Result<V::Value, TableError> {
        Err(self.missing())
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct newtype_struct seq tuple
        tuple_struct map enum identifier ignored_any
    }
}

struct Fields<'a> {
    row: RowDe<'a>,
    fields: std::slice::Iter<'static, &'static str>,
    next: Option<&'static str>,
}

impl<'de> de::MapAccess<'de> for Fields<'_> {
    type Error = TableError;

    fn next_key_seed<K: de::DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, TableError> {
        match self.fields.next() {
            Some(&f) => {
                self.next = Some(f);
                seed.deserialize(f.into_deserializer()).map(Some)
            }
            None => Ok(None),
        }
    }

    fn next_value_seed<V: de::DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, TableError> {
        let name = self.next.take();
        let named = |e: TableError| match (&e, name) {
            (TableError::Cell(m), Some(n)) if !m.starts_with("column `") => {
                TableError::Cell(format!("column `{n}`: {m}"))
            }
            _ => e,
        };
        match name.and_then(|n| self.row.map.get(n)) {
            Some(cell) => seed.deserialize(CellDe(cell)).map_err(named),
            None => seed.deserialize(RowDe {
                map: self.row.map,
                name,
            }),
        }
    }
}

/// One cell read as a value.
struct CellDe<'a>(&'a str);

impl CellDe<'_> {
    fn parse<T: std::str::FromStr>(&self) -> Result<T, TableError> {
        self.0
            .parse()
            .map_err(|_| TableError::Cell(format!("`{}` does not read as a number", self.0)))
    }
}

impl<'de> de::Deserializer<'de> for CellDe<'_> {
    type Error = TableError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, TableError> {
        v.visit_str(self.0)
    }
    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, TableError> {
        match self.0 {
            "0" => v.visit_bool(false),
            "1" => v.visit_bool(true),
            other => Err(TableError::Cell(format!("`{other}` is not 0 or 1"))),
        }
    }
    fn deserialize_u32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, TableError> {
        v.visit_u32(self.parse()?)
    }
    fn deserialize_u64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, TableError> {
        v.visit_u64(self.parse()?)
    }
    fn deserialize_i64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, TableError> {
        v.visit_i64(self.parse()?)
    }
    fn deserialize_u8<V: Visitor<'de>>(self, v: V) -> Result<V::Value, TableError> {
        v.visit_u8(self.parse()?)
    }
    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, TableError> {
        if self.0.is_empty() {
            v.visit_none()
        } else {
            v.visit_some(self)
        }
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, TableError> {
        v.visit_enum(self.0.into_deserializer())
    }

    serde::forward_to_deserialize_any! {
        i8 i16 i32 i128 u16 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct newtype_struct seq tuple
        tuple_struct map struct identifier ignored_any
    }
}

/// Writes `xs` as columns `names`, each with `d` decimals (see
/// [`crane_core::cells::serialize_fixed`]).
pub fn serialize_named<S: ser::Serializer, const N: usize>(
    names: &'static [&'static str; N],
    xs: [f64; N],
    d: usize,
    s: S,
) -> Result<S::Ok, S::Error> {
    use ser::SerializeStruct;
    struct Fixed(f64, usize);
    impl Serialize for Fixed {
        fn serialize<S: ser::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            crane_core::cells::serialize_fixed(self.0, self.1, s)
        }
    }
    let mut st = s.serialize_struct("Columns", N)?;
    for (name, x) in names.iter().zip(xs) {
        st.serialize_field(name, &Fixed(x, d))?;
    }
    st.end()
}

/// Reads what [`serialize_named`] wrote.
pub fn deserialize_named<'de, D: de::Deserializer<'de>, const N: usize>(
    names: &'static [&'static str; N],
    d: D,
) -> Result<[f64; N], D::Error> {
    struct Fixed(f64);
    impl<'de> serde::Deserialize<'de> for Fixed {
        fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Fixed, D::Error> {
            crane_core::cells::deserialize_fixed(d).map(Fixed)
        }
    }
    struct V<const N: usize>(&'static [&'static str; N]);
    impl<'de, const N: usize> Visitor<'de> for V<N> {
        type Value = [f64; N];
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "the columns {:?}", self.0)
        }
        fn visit_map<A: de::MapAccess<'de>>(self, mut m: A) -> Result<[f64; N], A::Error> {
            let mut out = [f64::NAN; N];
            let mut seen = [false; N];
            while let Some(k) = m.next_key::<String>()? {
                match self.0.iter().position(|n| *n == k) {
                    Some(i) => {
                        out[i] = m.next_value::<Fixed>()?.0;
                        seen[i] = true;
                    }
                    None => {
                        m.next_value::<de::IgnoredAny>()?;
                    }
                }
            }
            match seen.iter().position(|s| !s) {
                Some(i) => Err(de::Error::missing_field(self.0[i])),
                None => Ok(out),
            }
        }
    }
    d.deserialize_struct("Columns", names, V(names))
}

/// A field written as named columns of fixed decimals: `named!(module, Type, [names],
/// decimals, to_array, from_array)`.
macro_rules! named {
    ($(#[$doc:meta])* $m:ident, $t:ty, $names:expr, $d:literal, $to:expr, $from:expr) => {
        $(#[$doc])*
        pub mod $m {
            const NAMES: &[&str; 3] = &$names;
            /// Writes the columns.
            pub fn serialize<S: serde::Serializer>(x: &$t, s: S) -> Result<S::Ok, S::Error> {
                #[allow(clippy::redundant_closure_call)]
                super::serialize_named(NAMES, ($to)(x), $d, s)
            }
            /// Reads the columns.
            pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<$t, D::Error> {
                #[allow(clippy::redundant_closure_call)]
                super::deserialize_named(NAMES, d).map($from)
            }
        }
    };
}

named!(
    /// A target (m) as `target_x_m`, `target_y_m`, `target_z_m`, 4 decimals.
    target, crane_core::DVec3, ["target_x_m", "target_y_m", "target_z_m"], 4,
    |p: &crane_core::DVec3| p.to_array(), crane_core::DVec3::from_array
);
named!(
    /// A contact point (m; NaN when none) as `contact_x_m`, ..., 4 decimals.
    contact, crane_core::DVec3, ["contact_x_m", "contact_y_m", "contact_z_m"], 4,
    |p: &crane_core::DVec3| p.to_array(), crane_core::DVec3::from_array
);
named!(
    /// Success rate with its 95 % Wilson interval, 4 decimals.
    success_rate, [f64; 3], ["success_rate", "success_ci_low", "success_ci_high"], 4,
    |x: &[f64; 3]| *x, |x| x
);
named!(
    /// Reach rate with its 95 % Wilson interval, 4 decimals.
    reach_rate, [f64; 3], ["reach_rate", "reach_ci_low", "reach_ci_high"], 4,
    |x: &[f64; 3]| *x, |x| x
);
named!(
    /// Placement rate with its 95 % Wilson interval, 4 decimals.
    placement_rate, [f64; 3], ["placement_rate", "placement_ci_low", "placement_ci_high"], 4,
    |x: &[f64; 3]| *x, |x| x
);
named!(
    /// Set-down rate with its 95 % Wilson interval, 4 decimals.
    set_down_rate, [f64; 3], ["set_down_rate", "set_down_ci_low", "set_down_ci_high"], 4,
    |x: &[f64; 3]| *x, |x| x
);
named!(
    /// Time (s): median, first and third quartile, 3 decimals.
    time_s_quartiles, [f64; 3], ["time_s_median", "time_s_q1", "time_s_q3"], 3,
    |x: &[f64; 3]| *x, |x| x
);
named!(
    /// Largest swing (deg): median, first and third quartile, 4 decimals.
    max_swing_quartiles, [f64; 3],
    ["max_swing_deg_median", "max_swing_deg_q1", "max_swing_deg_q3"], 4,
    |x: &[f64; 3]| *x, |x| x
);

#[cfg(test)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Default, PartialEq, Serialize, Deserialize)]
    struct Inner {
        #[serde(with = "crane_core::cells::dp2")]
        b_s: f64,
        n: Option<u32>,
    }

    #[derive(Debug, Default, PartialEq, Serialize, Deserialize)]
    struct Row {
        name: String,
        #[serde(with = "target")]
        at: crane_core::DVec3,
        inner: Inner,
        #[serde(with = "crane_core::cells::flag")]
        ok: bool,
        #[serde(skip)]
        hidden: Vec<u8>,
    }

    #[test]
    fn nested_fields_are_inline_columns_and_read_back() {
        let rows = [
            Row {
                name: "a,\"b\"".into(),
                at: crane_core::DVec3::new(1.0, -2.5, 0.125_04),
                inner: Inner {
                    b_s: 1.23456,
                    n: Some(7),
                },
                ok: true,
                hidden: vec![1],
            },
            Row {
                inner: Inner {
                    b_s: f64::NAN,
                    n: None,
                },
                ..Row::default()
            },
        ];
        let bytes = table_bytes(&rows).unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert_eq!(
            text,
            "name,target_x_m,target_y_m,target_z_m,b_s,n,ok\n\
             \"a,\"\"b\"\"\",1.0000,-2.5000,0.1250,1.23,7,1\n\
             ,0.0000,0.0000,0.0000,,,0\n"
        );
        let back: Vec<Row> = read_table(&bytes).unwrap();
        assert_eq!(back[0].name, rows[0].name);
        assert_eq!(back[0].at, crane_core::DVec3::new(1.0, -2.5, 0.125));
        assert_eq!(
            back[0].inner,
            Inner {
                b_s: 1.23,
                n: Some(7)
            }
        );
        assert!(back[0].ok && back[0].hidden.is_empty());
        assert!(back[1].inner.b_s.is_nan() && back[1].inner.n.is_none());
    }

    #[test]
    fn a_float_without_a_format_and_a_missing_column_are_refused() {
        #[derive(Default, Serialize)]
        struct Bare {
            x: f64,
        }
        let err = table_bytes(&[Bare { x: 1.0 }]).unwrap_err().to_string();
        assert!(err.contains("`x`") && err.contains("format"), "{err}");
        let err = read_table::<Row>(b"name,ok\nx,1\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("target_x_m"), "{err}");
        let err =
            read_table::<Row>(b"name,target_x_m,target_y_m,target_z_m,b_s,n,ok\nx,1,2,3,4,z,1\n")
                .unwrap_err()
                .to_string();
        assert!(err.contains("`z`"), "{err}");
    }
}
