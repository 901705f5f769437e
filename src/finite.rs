//! Outputs hold finite numbers only.
//!
//! serde_json writes a NaN or an infinity as `null`, and a CSV writer as
//! `NaN` or `inf`: either way a reader gets a value that looks like data.
//! Every file vsphere writes (CSV rows, JSON lines, `summary.json`,
//! reports) passes through [`check`] first, so a non-finite number becomes
//! an error at the source, naming the field that held it, instead of a
//! silent hole in the output. Absent values are `Option::None` and are
//! written as empty fields or `null` on purpose; only a number that is
//! present and not finite is refused.

use serde::ser::{self, Serialize};
use std::fmt;

/// A number that is not finite, and where it was.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}` is {value}, where a finite number belongs")]
pub struct NonFinite {
    /// The field's path in the value, e.g. `velocity[3]` or `max_abs_w`.
    pub field: String,
    /// The value found (NaN or ±inf).
    pub value: f64,
}

/// `Ok` when every floating-point number in `value` is finite; otherwise
/// the first one that is not, with its path.
pub fn check<T: Serialize + ?Sized>(value: &T) -> Result<(), NonFinite> {
    let mut path = Vec::new();
    match value.serialize(Walker { path: &mut path }) {
        Ok(()) => Ok(()),
        Err(Found::NonFinite(e)) => Err(e),
        // A type whose Serialize fails on its own fails again where it is
        // written, with its own message; nothing non-finite was seen.
        Err(Found::Custom(_)) => Ok(()),
    }
}

/// Why a value cannot be written as JSON.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BadJson {
    /// A number is NaN or infinite.
    #[error(transparent)]
    NonFinite(#[from] NonFinite),
    /// A field is `null`: vsphere's JSON leaves an absent value out rather
    /// than writing `null`, so a `null` can only be a non-finite number
    /// that went through `serde_json::json!` (which turns NaN into `null`).
    #[error("`{field}` is null, where a finite number belongs")]
    Null {
        /// The field's path.
        field: String,
    },
}

/// `value` as JSON text (`pretty`: indented), refusing any non-finite
/// number and any `null`. Every JSON file and line vsphere writes goes
/// through here.
pub fn json_text<T: Serialize + ?Sized>(value: &T, pretty: bool) -> Result<String, BadJson> {
    check(value)?;
    let tree = serde_json::to_value(value).map_err(|e| BadJson::Null {
        field: format!("(not representable: {e})"),
    })?;
    if let Some(field) = first_null(&tree, &mut String::new()) {
        return Err(BadJson::Null { field });
    }
    let text = if pretty {
        serde_json::to_string_pretty(&tree)
    } else {
        serde_json::to_string(&tree)
    };
    // Serialising a Value of finite numbers cannot fail.
    Ok(text.unwrap_or_default())
}

/// The path of the first `null` in `value`.
fn first_null(value: &serde_json::Value, path: &mut String) -> Option<String> {
    use serde_json::Value;
    match value {
        Value::Null => Some(path.clone()),
        Value::Array(items) => items.iter().enumerate().find_map(|(i, v)| {
            let len = path.len();
            path.push_str(&format!("[{i}]"));
            let found = first_null(v, path);
            path.truncate(len);
            found
        }),
        Value::Object(fields) => fields.iter().find_map(|(k, v)| {
            let len = path.len();
            if !path.is_empty() {
                path.push('.');
            }
            path.push_str(k);
            let found = first_null(v, path);
            path.truncate(len);
            found
        }),
        _ => None,
    }
}

/// The larger of `a` and `b`, or NaN when either is NaN: unlike
/// [`f64::max`], which returns the other argument, a NaN folded in stays.
pub fn max_or_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// The 95th percentile of `values` by nearest rank (the ⌈0.95 n⌉-th
/// smallest: the 19th of 20); `None` when there is none or one is NaN.
pub fn p95(values: &[f64]) -> Option<f64> {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    Some(sorted[(0.95 * sorted.len() as f64).ceil() as usize - 1])
}

/// The median of `values`, the mean of the middle two for an even count;
/// `None` when there is none or one is NaN (a NaN has no rank).
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    Some(if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    })
}

/// The walker's error: a non-finite number, or a type's own failure.
#[derive(Debug)]
enum Found {
    NonFinite(NonFinite),
    Custom(String),
}

impl fmt::Display for Found {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Found::NonFinite(e) => e.fmt(f),
            Found::Custom(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for Found {}

impl ser::Error for Found {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Found::Custom(msg.to_string())
    }
}

/// Walks a value; `path` holds the field names and indices down to it.
struct Walker<'a> {
    path: &'a mut Vec<String>,
}

impl Walker<'_> {
    fn float(self, value: f64) -> Result<(), Found> {
        if value.is_finite() {
            return Ok(());
        }
        let mut field = String::new();
        for part in self.path.iter() {
            if !part.starts_with('[') && !field.is_empty() {
                field.push('.');
            }
            field.push_str(part);
        }
        Err(Found::NonFinite(NonFinite { field, value }))
    }

    fn child<T: Serialize + ?Sized>(&mut self, part: String, value: &T) -> Result<(), Found> {
        self.path.push(part);
        let result = value.serialize(Walker {
            path: &mut *self.path,
        });
        self.path.pop();
        result
    }
}

/// A compound value being walked: its next index.
struct Compound<'a> {
    walker: Walker<'a>,
    index: usize,
}

impl Compound<'_> {
    fn element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Found> {
        let part = format!("[{}]", self.index);
        self.index += 1;
        self.walker.child(part, value)
    }

    fn field<T: Serialize + ?Sized>(&mut self, key: &str, value: &T) -> Result<(), Found> {
        self.walker.child(key.to_string(), value)
    }
}

macro_rules! nothing_to_check {
    ($($method:ident: $ty:ty),* $(,)?) => {
        $(fn $method(self, _: $ty) -> Result<(), Found> { Ok(()) })*
    };
}

impl<'a> ser::Serializer for Walker<'a> {
    type Ok = ();
    type Error = Found;
    type SerializeSeq = Compound<'a>;
    type SerializeTuple = Compound<'a>;
    type SerializeTupleStruct = Compound<'a>;
    type SerializeTupleVariant = Compound<'a>;
    type SerializeMap = Compound<'a>;
    type SerializeStruct = Compound<'a>;
    type SerializeStructVariant = Compound<'a>;

    nothing_to_check!(
        serialize_bool: bool, serialize_i8: i8, serialize_i16: i16, serialize_i32: i32,
        serialize_i64: i64, serialize_u8: u8, serialize_u16: u16, serialize_u32: u32,
        serialize_u64: u64, serialize_char: char, serialize_str: &str, serialize_bytes: &[u8],
        serialize_unit_struct: &'static str,
    );

    fn serialize_f32(self, v: f32) -> Result<(), Found> {
        self.float(v as f64)
    }
    fn serialize_f64(self, v: f64) -> Result<(), Found> {
        self.float(v)
    }
    fn serialize_none(self) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<(), Found> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<(), Found> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        mut self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        value: &T,
    ) -> Result<(), Found> {
        self.child(variant.to_string(), value)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Compound<'a>, Found> {
        Ok(Compound {
            walker: self,
            index: 0,
        })
    }
    fn serialize_tuple(self, _: usize) -> Result<Compound<'a>, Found> {
        self.serialize_seq(None)
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Compound<'a>, Found> {
        self.serialize_seq(None)
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Result<Compound<'a>, Found> {
        self.path.push(variant.to_string());
        self.serialize_seq(None)
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Compound<'a>, Found> {
        self.serialize_seq(None)
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Compound<'a>, Found> {
        self.serialize_seq(None)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Result<Compound<'a>, Found> {
        self.path.push(variant.to_string());
        self.serialize_seq(None)
    }
}

impl Compound<'_> {
    /// Leave a variant's name on the path again (pushed by the
    /// `*_variant` constructors; harmless for the others, whose walkers
    /// are dropped with the value).
    fn end_variant(self) -> Result<(), Found> {
        self.walker.path.pop();
        Ok(())
    }
}

/// The sequence-like compounds: each element is walked under its index;
/// a variant's compound leaves its name on the path at the end.
macro_rules! indexed_compound {
    ($($trait:ident, $method:ident, $end:expr;)*) => {
        $(impl ser::$trait for Compound<'_> {
            type Ok = ();
            type Error = Found;
            fn $method<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Found> {
                self.element(value)
            }
            fn end(self) -> Result<(), Found> {
                $end(self)
            }
        })*
    };
}

indexed_compound! {
    SerializeSeq, serialize_element, |_| Ok(());
    SerializeTuple, serialize_element, |_| Ok(());
    SerializeTupleStruct, serialize_field, |_| Ok(());
    SerializeTupleVariant, serialize_field, Compound::end_variant;
}

impl ser::SerializeMap for Compound<'_> {
    type Ok = ();
    type Error = Found;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Result<(), Found> {
        // Keys are names here; a float key would be checked as a value.
        let mut name = KeyName(None);
        let _ = key.serialize(&mut name);
        self.walker.path.push(name.0.unwrap_or_else(|| "?".into()));
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Found> {
        let result = value.serialize(Walker {
            path: &mut *self.walker.path,
        });
        self.walker.path.pop();
        result
    }
    fn end(self) -> Result<(), Found> {
        Ok(())
    }
}

/// The struct-like compounds: each field is walked under its name.
macro_rules! named_compound {
    ($($trait:ident, $end:expr;)*) => {
        $(impl ser::$trait for Compound<'_> {
            type Ok = ();
            type Error = Found;
            fn serialize_field<T: Serialize + ?Sized>(
                &mut self,
                key: &'static str,
                value: &T,
            ) -> Result<(), Found> {
                self.field(key, value)
            }
            fn end(self) -> Result<(), Found> {
                $end(self)
            }
        })*
    };
}

named_compound! {
    SerializeStruct, |_| Ok(());
    SerializeStructVariant, Compound::end_variant;
}

/// Reads a map key as text: strings as they are, numbers printed.
struct KeyName(Option<String>);

impl ser::Serializer for &mut KeyName {
    type Ok = ();
    type Error = Found;
    type SerializeSeq = ser::Impossible<(), Found>;
    type SerializeTuple = ser::Impossible<(), Found>;
    type SerializeTupleStruct = ser::Impossible<(), Found>;
    type SerializeTupleVariant = ser::Impossible<(), Found>;
    type SerializeMap = ser::Impossible<(), Found>;
    type SerializeStruct = ser::Impossible<(), Found>;
    type SerializeStructVariant = ser::Impossible<(), Found>;

    fn serialize_str(self, v: &str) -> Result<(), Found> {
        self.0 = Some(v.to_string());
        Ok(())
    }
    fn serialize_u64(self, v: u64) -> Result<(), Found> {
        self.0 = Some(v.to_string());
        Ok(())
    }
    fn serialize_i64(self, v: i64) -> Result<(), Found> {
        self.0 = Some(v.to_string());
        Ok(())
    }
    fn serialize_u32(self, v: u32) -> Result<(), Found> {
        self.serialize_u64(v.into())
    }
    fn serialize_i32(self, v: i32) -> Result<(), Found> {
        self.serialize_i64(v.into())
    }
    fn serialize_bool(self, _: bool) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_i8(self, v: i8) -> Result<(), Found> {
        self.serialize_i64(v.into())
    }
    fn serialize_i16(self, v: i16) -> Result<(), Found> {
        self.serialize_i64(v.into())
    }
    fn serialize_u8(self, v: u8) -> Result<(), Found> {
        self.serialize_u64(v.into())
    }
    fn serialize_u16(self, v: u16) -> Result<(), Found> {
        self.serialize_u64(v.into())
    }
    fn serialize_f32(self, _: f32) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_f64(self, _: f64) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_char(self, v: char) -> Result<(), Found> {
        self.0 = Some(v.to_string());
        Ok(())
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_none(self) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<(), Found> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
    ) -> Result<(), Found> {
        self.0 = Some(variant.to_string());
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<(), Found> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, Found> {
        Err(ser::Error::custom("a sequence as a map key"))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, Found> {
        Err(ser::Error::custom("a tuple as a map key"))
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, Found> {
        Err(ser::Error::custom("a tuple as a map key"))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, Found> {
        Err(ser::Error::custom("a tuple as a map key"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Found> {
        Err(ser::Error::custom("a map as a map key"))
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self::SerializeStruct, Found> {
        Err(ser::Error::custom("a struct as a map key"))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, Found> {
        Err(ser::Error::custom("a struct as a map key"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Serialize;
    use std::collections::BTreeMap;

    #[derive(Serialize)]
    struct Inner {
        velocity: [f64; 3],
        radius: Option<f64>,
    }

    #[derive(Serialize)]
    enum Stop {
        Lost { iteration: u32, distance: f64 },
    }

    #[derive(Serialize)]
    struct Outer {
        name: String,
        inner: Inner,
        rows: Vec<Inner>,
        stop: Stop,
        by_name: BTreeMap<String, f32>,
    }

    fn outer() -> Outer {
        Outer {
            name: "nan".into(), // text that reads "nan" is not a number
            inner: Inner {
                velocity: [1.0, -2.0, 0.0],
                radius: None,
            },
            rows: vec![
                Inner {
                    velocity: [0.0; 3],
                    radius: Some(0.2),
                },
                Inner {
                    velocity: [0.0; 3],
                    radius: Some(1e308),
                },
            ],
            stop: Stop::Lost {
                iteration: 3,
                distance: 1.5,
            },
            by_name: [("c4".to_string(), 0.5f32)].into(),
        }
    }

    #[test]
    fn finite_values_and_absent_ones_pass() {
        assert_eq!(check(&outer()), Ok(()));
        assert_eq!(check(&f64::MAX), Ok(()));
        assert_eq!(check(&Option::<f64>::None), Ok(()));
    }

    #[test]
    fn each_non_finite_value_is_found_with_its_path() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut o = outer();
            o.inner.velocity[2] = bad;
            let e = check(&o).unwrap_err();
            assert_eq!(e.field, "inner.velocity[2]");
            assert!(e.value.is_nan() == bad.is_nan() && (e.value.is_nan() || e.value == bad));

            let mut o = outer();
            o.rows[1].radius = Some(bad);
            assert_eq!(check(&o).unwrap_err().field, "rows[1].radius");

            let mut o = outer();
            o.stop = Stop::Lost {
                iteration: 3,
                distance: bad,
            };
            assert_eq!(check(&o).unwrap_err().field, "stop.Lost.distance");

            let mut o = outer();
            o.by_name.insert("c5".into(), bad as f32);
            assert_eq!(check(&o).unwrap_err().field, "by_name.c5");
        }
        let e = check(&[0.0, f64::NAN]).unwrap_err();
        assert_eq!(e.field, "[1]");
        assert!(e.to_string().contains("`[1]` is NaN"), "{e}");
    }

    #[test]
    fn json_text_refuses_nan_infinity_and_null_naming_the_field() {
        #[derive(Serialize)]
        struct S {
            a: f64,
            #[serde(skip_serializing_if = "Option::is_none")]
            b: Option<f64>,
        }
        assert_eq!(
            json_text(&S { a: 1.5, b: None }, false).unwrap(),
            r#"{"a":1.5}"#
        );
        let e = json_text(
            &S {
                a: f64::INFINITY,
                b: None,
            },
            false,
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "`a` is inf, where a finite number belongs");
        // json! has already turned the NaN into null: caught as a null.
        let made = serde_json::json!({ "run": { "w": [0.0, f64::NAN] } });
        let e = json_text(&made, true).unwrap_err();
        assert_eq!(
            e,
            BadJson::Null {
                field: "run.w[1]".into()
            }
        );
    }

    #[test]
    fn the_median_has_no_value_for_a_nan_or_nothing() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[1.0, f64::NAN, 3.0]), None);
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn the_p95_is_the_nearest_rank_and_has_no_value_for_a_nan_or_nothing() {
        let values: Vec<f64> = (1..=20).rev().map(f64::from).collect();
        assert_eq!(p95(&values), Some(19.0));
        assert_eq!(p95(&[5.0]), Some(5.0));
        assert_eq!(p95(&[1.0, f64::NAN]), None);
        assert_eq!(p95(&[]), None);
    }

    #[test]
    fn max_or_nan_keeps_a_nan_that_f64_max_drops() {
        assert!(f64::NAN.max(1.0) == 1.0 && 1.0f64.max(f64::NAN) == 1.0);
        assert!(max_or_nan(f64::NAN, 1.0).is_nan() && max_or_nan(1.0, f64::NAN).is_nan());
        assert_eq!(max_or_nan(-1.0, 2.0), 2.0);
        assert!([1.0, f64::NAN, 3.0]
            .into_iter()
            .fold(0.0, max_or_nan)
            .is_nan());
    }

    #[test]
    fn a_json_value_is_checked_too() {
        // serde_json::Value holds finite numbers only, so a NaN put in it
        // has already become null: the check must run on the source.
        let v = serde_json::json!({ "w": f64::NAN });
        assert!(v["w"].is_null());
        assert!(check(&serde_json::json!({ "w": [1.0, 2.0] })).is_ok());
    }
}
