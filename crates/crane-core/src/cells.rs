//! Number formats of table cells, attached to a record's fields through serde.
//!
//! A field written to CSV carries its format on its declaration, e.g.
//! `#[serde(with = "crane_core::cells::dp4")] pub path_m: f64`: in a human-readable
//! format (the harness's CSV tables) the number is written with that many decimals,
//! empty for NaN and infinities (see [`num`]); in a binary one (the harness's shard
//! records) it is written by its bits, so nothing is lost. Reading back is the reverse:
//! an empty cell is NaN.

use serde::{Deserialize, Deserializer, Serializer};

/// `x` with `d` decimals; empty for NaN and infinities, and never `-0.000`.
pub fn num(x: f64, d: usize) -> String {
    if !x.is_finite() {
        return String::new();
    }
    let s = format!("{x:.d$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// A cell read back: empty is NaN.
pub fn parse(cell: &str) -> Result<f64, std::num::ParseFloatError> {
    if cell.is_empty() {
        Ok(f64::NAN)
    } else {
        cell.parse()
    }
}

/// Writes `x` with `d` decimals in a human-readable format, by its bits otherwise.
pub fn serialize_fixed<S: Serializer>(x: f64, d: usize, s: S) -> Result<S::Ok, S::Error> {
    if s.is_human_readable() {
        s.serialize_str(&num(x, d))
    } else {
        s.serialize_u64(x.to_bits())
    }
}

/// Reads what [`serialize_fixed`] wrote.
pub fn deserialize_fixed<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    if d.is_human_readable() {
        let cell = String::deserialize(d)?;
        parse(&cell).map_err(|e| serde::de::Error::custom(format!("`{cell}`: {e}")))
    } else {
        u64::deserialize(d).map(f64::from_bits)
    }
}

macro_rules! fixed {
    ($($name:ident = $d:literal),* $(,)?) => {$(
        #[doc = concat!("An `f64` cell with ", stringify!($d), " decimals (see the module docs).")]
        pub mod $name {
            /// Writes the cell.
            pub fn serialize<S: serde::Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
                super::serialize_fixed(*x, $d, s)
            }
            /// Reads the cell.
            pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
                super::deserialize_fixed(d)
            }
        }
    )*};
}

fixed!(dp2 = 2, dp3 = 3, dp4 = 4, dp5 = 5, dp6 = 6);

/// A boolean cell: `0` or `1` in a human-readable format.
pub mod flag {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes the cell.
    pub fn serialize<S: Serializer>(b: &bool, s: S) -> Result<S::Ok, S::Error> {
        if s.is_human_readable() {
            s.serialize_str(if *b { "1" } else { "0" })
        } else {
            s.serialize_bool(*b)
        }
    }

    /// Reads the cell.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
        if d.is_human_readable() {
            match String::deserialize(d)?.as_str() {
                "0" => Ok(false),
                "1" => Ok(true),
                other => Err(serde::de::Error::custom(format!(
                    "`{other}` is not a flag (0 or 1)"
                ))),
            }
        } else {
            bool::deserialize(d)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_their_decimals_and_no_negative_zero() {
        assert_eq!(num(1.23456, 3), "1.235");
        assert_eq!(num(-0.0001, 3), "0.000");
        assert_eq!(num(-0.5, 1), "-0.5");
        assert_eq!(num(f64::NAN, 2), "");
        assert_eq!(num(f64::INFINITY, 2), "");
        assert!(parse("").unwrap().is_nan());
        assert_eq!(parse("2.50").unwrap(), 2.5);
        assert!(parse("x").is_err());
    }
}
