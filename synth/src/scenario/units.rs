//! Physical units in scenario files.
//!
//! A number in a scenario file is in the field's canonical unit (s, m, m/s, rad/s, deg, N·m, W,
//! rad/s for natural frequencies, 1 for ratios). A string `"<number> <unit>"` (the space is
//! optional) is converted to the canonical unit; a unit of another quantity is an error.
//!
//! | quantity | canonical | accepted |
//! |---|---|---|
//! | time | s | s, ms, min, h |
//! | length | m | m, km |
//! | speed | m/s | m/s, km/h |
//! | angular speed | rad/s | rad/s, rpm |
//! | angle | deg | deg, °, rad |
//! | torque | N*m | N*m, N·m, Nm, kN*m, kN·m, kNm |
//! | power | W | W, kW, MW |
//! | natural frequency | rad/s | rad/s, Hz (× 2π) |
//! | ratio | 1 | a bare number, % |
//! | rate of X | X/s | any unit of X followed by `/s`, `/min` or `/h` |

use std::f64::consts::PI;
use std::fmt;

use crate::sensors::Dimension;

/// A physical quantity a scenario field holds; it fixes the canonical unit and the accepted ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Time (s).
    Time,
    /// Length (m).
    Length,
    /// Speed (m/s).
    Speed,
    /// Angular speed (rad/s).
    AngularSpeed,
    /// Angle (deg).
    Angle,
    /// Torque (N·m).
    Torque,
    /// Power (W).
    Power,
    /// (Natural) frequency (rad/s); `Hz` is converted with `2π`.
    Frequency,
    /// Dimensionless ratio (-); `%` is converted with `1/100`.
    Ratio,
    /// Rate of change of a dimension per second (drift rates), e.g. `deg/s` for an angle.
    Rate(Dimension),
}

/// How a unit converts to the canonical one. Sub-units divide (so `"10 ms"` is exactly `0.01`
/// and `"12 %"` exactly `0.12`); larger units multiply.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scale {
    Mul(f64),
    Div(f64),
}

impl Scale {
    fn apply(self, value: f64) -> f64 {
        match self {
            Self::Mul(factor) => value * factor,
            Self::Div(divisor) => value / divisor,
        }
    }
}

/// Base units of the non-rate quantities: name and conversion to the canonical unit.
const TIME: &[(&str, Scale)] = &[
    ("s", Scale::Mul(1.0)),
    ("ms", Scale::Div(1e3)),
    ("min", Scale::Mul(60.0)),
    ("h", Scale::Mul(3600.0)),
];
const LENGTH: &[(&str, Scale)] = &[("m", Scale::Mul(1.0)), ("km", Scale::Mul(1e3))];
const SPEED: &[(&str, Scale)] = &[("m/s", Scale::Mul(1.0)), ("km/h", Scale::Div(3.6))];
const ANGULAR_SPEED: &[(&str, Scale)] = &[
    ("rad/s", Scale::Mul(1.0)),
    ("rpm", Scale::Mul(2.0 * PI / 60.0)),
];
const ANGLE: &[(&str, Scale)] = &[
    ("deg", Scale::Mul(1.0)),
    ("°", Scale::Mul(1.0)),
    ("rad", Scale::Mul(180.0 / PI)),
];
const TORQUE: &[(&str, Scale)] = &[
    ("N*m", Scale::Mul(1.0)),
    ("N·m", Scale::Mul(1.0)),
    ("Nm", Scale::Mul(1.0)),
    ("kN*m", Scale::Mul(1e3)),
    ("kN·m", Scale::Mul(1e3)),
    ("kNm", Scale::Mul(1e3)),
];
const POWER: &[(&str, Scale)] = &[
    ("W", Scale::Mul(1.0)),
    ("kW", Scale::Mul(1e3)),
    ("MW", Scale::Mul(1e6)),
];
const FREQUENCY: &[(&str, Scale)] = &[("rad/s", Scale::Mul(1.0)), ("Hz", Scale::Mul(2.0 * PI))];
const RATIO: &[(&str, Scale)] = &[("%", Scale::Div(100.0))];

/// Accepted aliases not listed in messages, to keep them short.
const HIDDEN: [&str; 2] = ["°", "kN·m"];

/// Time units a rate may be divided by, with their length in seconds.
const PER_TIME: &[(&str, f64)] = &[("/s", 1.0), ("/min", 60.0), ("/h", 3600.0)];

/// The non-rate quantities, in the order used to name the quantity of a misplaced unit.
const BASES: [Quantity; 9] = [
    Quantity::Time,
    Quantity::Length,
    Quantity::Speed,
    Quantity::AngularSpeed,
    Quantity::Angle,
    Quantity::Torque,
    Quantity::Power,
    Quantity::Frequency,
    Quantity::Ratio,
];

impl From<Dimension> for Quantity {
    fn from(dimension: Dimension) -> Self {
        match dimension {
            Dimension::Speed => Self::Speed,
            Dimension::AngularSpeed => Self::AngularSpeed,
            Dimension::Angle => Self::Angle,
            Dimension::Torque => Self::Torque,
            Dimension::Power => Self::Power,
            Dimension::Ratio => Self::Ratio,
            Dimension::Time => Self::Time,
            Dimension::Frequency => Self::Frequency,
        }
    }
}

impl Quantity {
    /// Base units (name, conversion) of a non-rate quantity; a rate's base table.
    fn table(self) -> &'static [(&'static str, Scale)] {
        match self {
            Self::Time => TIME,
            Self::Length => LENGTH,
            Self::Speed => SPEED,
            Self::AngularSpeed => ANGULAR_SPEED,
            Self::Angle => ANGLE,
            Self::Torque => TORQUE,
            Self::Power => POWER,
            Self::Frequency => FREQUENCY,
            Self::Ratio => RATIO,
            Self::Rate(dimension) => Self::from(dimension).table(),
        }
    }

    /// The canonical unit, in which plain numbers are read (`"1"` for ratios).
    pub fn canonical_unit(self) -> String {
        match self {
            Self::Ratio => "1".to_owned(),
            Self::Rate(dimension) => format!("{}/s", Self::from(dimension).canonical_unit()),
            _ => self.table().first().map_or("", |u| u.0).to_owned(),
        }
    }

    /// The canonical unit as a suffix for messages: `" m/s"`, or empty for ratios.
    pub fn unit_suffix(self) -> String {
        match self {
            Self::Ratio => String::new(),
            _ => format!(" {}", self.canonical_unit()),
        }
    }

    /// The quantity's name with an article, e.g. `"an angle"`.
    pub fn noun(self) -> &'static str {
        match self {
            Self::Time => "a time",
            Self::Length => "a length",
            Self::Speed => "a speed",
            Self::AngularSpeed => "an angular speed",
            Self::Angle => "an angle",
            Self::Torque => "a torque",
            Self::Power => "a power",
            Self::Frequency => "a frequency",
            Self::Ratio => "a ratio",
            Self::Rate(_) => "a rate",
        }
    }

    /// The accepted units, as listed in messages.
    pub fn unit_names(self) -> Vec<String> {
        match self {
            Self::Ratio => vec!["a number".to_owned(), "%".to_owned()],
            Self::Rate(dimension) => Self::from(dimension)
                .table()
                .iter()
                .filter(|(name, _)| !HIDDEN.contains(name))
                .map(|(name, _)| format!("{name}/s"))
                .collect(),
            _ => self
                .table()
                .iter()
                .filter(|(name, _)| !HIDDEN.contains(name))
                .map(|(name, _)| (*name).to_owned())
                .collect(),
        }
    }

    /// Description used in messages, e.g. `"an angle (deg, rad)"`.
    pub fn describe(self) -> String {
        format!("{} ({})", self.noun(), self.unit_names().join(", "))
    }

    /// An example string of this quantity, for hints.
    pub fn example(self) -> String {
        match self {
            Self::Time => "10 min".to_owned(),
            Self::Length => "600 m".to_owned(),
            Self::Speed => "12 m/s".to_owned(),
            Self::AngularSpeed => "1.4 rad/s".to_owned(),
            Self::Angle => "5 deg".to_owned(),
            Self::Torque => "100 N*m".to_owned(),
            Self::Power => "4.8 MW".to_owned(),
            Self::Frequency => "5.73 rad/s".to_owned(),
            Self::Ratio => "50 %".to_owned(),
            Self::Rate(_) => format!("0.1 {}", self.canonical_unit()),
        }
    }

    /// `value` in `unit` converted to the canonical unit, if `unit` is one of this quantity's.
    pub fn apply(self, value: f64, unit: &str) -> Option<f64> {
        match self {
            Self::Rate(dimension) => PER_TIME.iter().find_map(|(per, seconds)| {
                let base = unit.strip_suffix(per)?;
                Some(Self::from(dimension).apply(value, base)? / seconds)
            }),
            _ => self
                .table()
                .iter()
                .find(|(name, _)| *name == unit)
                .map(|(_, scale)| scale.apply(value)),
        }
    }

    /// `true` when `unit` is one of this quantity's units.
    pub fn accepts(self, unit: &str) -> bool {
        self.apply(1.0, unit).is_some()
    }

    /// The quantity `unit` belongs to, among the non-rate quantities and rates of them.
    pub fn of_unit(unit: &str) -> Option<Self> {
        if let Some(q) = BASES.into_iter().find(|q| q.accepts(unit)) {
            return Some(q);
        }
        const DIMENSIONS: [Dimension; 5] = [
            Dimension::Speed,
            Dimension::AngularSpeed,
            Dimension::Angle,
            Dimension::Torque,
            Dimension::Power,
        ];
        DIMENSIONS
            .into_iter()
            .map(Self::Rate)
            .find(|q| q.accepts(unit))
    }
}

impl fmt::Display for Quantity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.describe())
    }
}

/// Why a unit string could not be converted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum UnitError {
    /// The string does not start with a finite number.
    NotANumber {
        /// The whole string.
        text: String,
    },
    /// The unit is not known at all.
    UnknownUnit {
        /// The unit as written.
        unit: String,
    },
    /// The unit is known but measures another quantity.
    WrongQuantity {
        /// The unit as written.
        unit: String,
        /// The quantity it measures.
        actual: Quantity,
    },
}

impl UnitError {
    /// What was found, for messages: ``"`m/s`"``, ``"unknown unit `x`"`` or ``"`abc`"``.
    pub fn found(&self) -> String {
        match self {
            Self::NotANumber { text } => format!("`{text}`, which does not start with a number"),
            Self::UnknownUnit { unit } => format!("unknown unit `{unit}`"),
            Self::WrongQuantity { unit, .. } => format!("`{unit}`"),
        }
    }
}

impl fmt::Display for UnitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::WrongQuantity { unit, actual } => {
                write!(f, "`{unit}` is a unit of {}", actual.describe())
            }
            _ => write!(f, "found {}", self.found()),
        }
    }
}

impl std::error::Error for UnitError {}

/// Splits `"<number><space?><unit>"` into the number's text and the trimmed unit.
fn split_number(text: &str) -> (&str, &str) {
    let bytes = text.as_bytes();
    let mut i = 0;
    if matches!(bytes.first(), Some(b'+' | b'-')) {
        i = 1;
    }
    let digits_start = i;
    while i < bytes.len() && (bytes[i].is_ascii_digit() || bytes[i] == b'.') {
        i += 1;
    }
    if i == digits_start {
        return ("", text);
    }
    if matches!(bytes.get(i), Some(b'e' | b'E')) {
        let mut j = i + 1;
        if matches!(bytes.get(j), Some(b'+' | b'-')) {
            j += 1;
        }
        if bytes.get(j).is_some_and(u8::is_ascii_digit) {
            while j < bytes.len() && bytes[j].is_ascii_digit() {
                j += 1;
            }
            i = j;
        }
    }
    (&text[..i], text[i..].trim())
}

/// Converts `value` given in `unit` to `quantity`'s canonical unit.
pub fn convert(value: f64, unit: &str, quantity: Quantity) -> Result<f64, UnitError> {
    if let Some(converted) = quantity.apply(value, unit) {
        return Ok(converted);
    }
    match Quantity::of_unit(unit) {
        Some(actual) => Err(UnitError::WrongQuantity {
            unit: unit.to_owned(),
            actual,
        }),
        None => Err(UnitError::UnknownUnit {
            unit: unit.to_owned(),
        }),
    }
}

/// Parses `"<number> <unit>"` (or a bare number, read in the canonical unit) into `quantity`'s
/// canonical unit.
pub fn parse_quantity(text: &str, quantity: Quantity) -> Result<f64, UnitError> {
    let trimmed = text.trim();
    let (number, unit) = split_number(trimmed);
    let value: f64 = match number.parse() {
        Ok(v) if f64::is_finite(v) => v,
        _ => {
            return Err(UnitError::NotANumber {
                text: text.to_owned(),
            });
        }
    };
    if unit.is_empty() {
        return Ok(value);
    }
    let converted = convert(value, unit, quantity)?;
    if converted.is_finite() {
        Ok(converted)
    } else {
        Err(UnitError::NotANumber {
            text: text.to_owned(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn sub_units_convert_exactly() {
        assert_eq!(parse_quantity("10 ms", Quantity::Time), Ok(0.01));
        assert_eq!(parse_quantity("1 ms", Quantity::Time), Ok(0.001));
        assert_eq!(parse_quantity("12 %", Quantity::Ratio), Ok(0.12));
    }

    #[test]
    fn times() {
        assert!(close(
            parse_quantity("10 min", Quantity::Time).unwrap(),
            600.0
        ));
        assert!(close(
            parse_quantity("1.5 h", Quantity::Time).unwrap(),
            5400.0
        ));
        assert!(close(
            parse_quantity("20 ms", Quantity::Time).unwrap(),
            0.02
        ));
        assert!(close(parse_quantity("30s", Quantity::Time).unwrap(), 30.0));
        assert!(close(
            parse_quantity(" 4400 ", Quantity::Time).unwrap(),
            4400.0
        ));
    }

    #[test]
    fn speeds_and_angles() {
        assert!(close(
            parse_quantity("36 km/h", Quantity::Speed).unwrap(),
            10.0
        ));
        assert!(close(
            parse_quantity("-1.5 m/s", Quantity::Speed).unwrap(),
            -1.5
        ));
        assert!(close(
            parse_quantity("60 rpm", Quantity::AngularSpeed).unwrap(),
            2.0 * PI
        ));
        assert!(close(
            parse_quantity("5 deg", Quantity::Angle).unwrap(),
            5.0
        ));
        assert!(close(parse_quantity("5°", Quantity::Angle).unwrap(), 5.0));
        assert!(close(
            parse_quantity("1 rad", Quantity::Angle).unwrap(),
            180.0 / PI
        ));
    }

    #[test]
    fn torque_power_frequency_ratio() {
        for text in [
            "100 N*m",
            "100 N·m",
            "100 Nm",
            "0.1 kN*m",
            "0.1 kNm",
            "0.1 kN·m",
        ] {
            assert!(
                close(parse_quantity(text, Quantity::Torque).unwrap(), 100.0),
                "{text}"
            );
        }
        assert!(close(
            parse_quantity("4.8 MW", Quantity::Power).unwrap(),
            4.8e6
        ));
        assert!(close(
            parse_quantity("2 kW", Quantity::Power).unwrap(),
            2000.0
        ));
        assert!(close(
            parse_quantity("1 Hz", Quantity::Frequency).unwrap(),
            2.0 * PI
        ));
        assert!(close(parse_quantity("50 %", Quantity::Ratio).unwrap(), 0.5));
        assert!(close(parse_quantity("92%", Quantity::Ratio).unwrap(), 0.92));
        assert!(close(
            parse_quantity("1e3 W", Quantity::Power).unwrap(),
            1000.0
        ));
    }

    #[test]
    fn rates() {
        let angle_rate = Quantity::Rate(Dimension::Angle);
        assert!(close(parse_quantity("0.1 deg/s", angle_rate).unwrap(), 0.1));
        assert!(close(parse_quantity("6 deg/min", angle_rate).unwrap(), 0.1));
        assert!(close(
            parse_quantity("0.01 rad/s", angle_rate).unwrap(),
            0.01 * 180.0 / PI
        ));
        let speed_rate = Quantity::Rate(Dimension::AngularSpeed);
        assert!(close(
            parse_quantity("0.01 rad/s/s", speed_rate).unwrap(),
            0.01
        ));
        assert_eq!(speed_rate.canonical_unit(), "rad/s/s");
        assert_eq!(angle_rate.unit_names(), ["deg/s", "rad/s"]);
    }

    #[test]
    fn wrong_quantity_names_the_unit() {
        let err = parse_quantity("5 m/s", Quantity::Angle).unwrap_err();
        assert_eq!(
            err,
            UnitError::WrongQuantity {
                unit: "m/s".to_owned(),
                actual: Quantity::Speed
            }
        );
        assert_eq!(err.found(), "`m/s`");
        assert_eq!(Quantity::Angle.describe(), "an angle (deg, rad)");
        assert_eq!(
            Quantity::Torque.describe(),
            "a torque (N*m, N·m, Nm, kN*m, kNm)"
        );
        let rate = parse_quantity("0.1 deg/s", Quantity::Angle).unwrap_err();
        assert_eq!(
            rate,
            UnitError::WrongQuantity {
                unit: "deg/s".to_owned(),
                actual: Quantity::Rate(Dimension::Angle)
            }
        );
    }

    #[test]
    fn unknown_units_and_garbage() {
        assert_eq!(
            parse_quantity("5 furlongs", Quantity::Length),
            Err(UnitError::UnknownUnit {
                unit: "furlongs".to_owned()
            })
        );
        assert!(matches!(
            parse_quantity("fast", Quantity::Speed),
            Err(UnitError::NotANumber { .. })
        ));
        assert!(matches!(
            parse_quantity("1e999 m", Quantity::Length),
            Err(UnitError::NotANumber { .. })
        ));
        // Units are case-sensitive: mW is not MW.
        assert!(parse_quantity("1 mW", Quantity::Power).is_err());
    }

    #[test]
    fn dimensions_map_to_quantities() {
        assert_eq!(Quantity::from(Dimension::Angle), Quantity::Angle);
        assert_eq!(Quantity::from(Dimension::Torque).canonical_unit(), "N*m");
        assert_eq!(Quantity::Ratio.unit_suffix(), "");
        assert_eq!(Quantity::Speed.unit_suffix(), " m/s");
    }
}
