//! Decoded measurements: which support, which quantity, in which unit.

use core::fmt;
use core::num::NonZeroU8;
use core::str::FromStr;

/// A support (its controller's CAN node number), 1..=255.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SupportId(NonZeroU8);

impl SupportId {
    /// The support numbered `number`; `None` for 0 (node 0 is reserved).
    pub const fn new(number: u8) -> Option<Self> {
        match NonZeroU8::new(number) {
            Some(number) => Some(Self(number)),
            None => None,
        }
    }

    /// The support number.
    pub const fn get(self) -> u8 {
        self.0.get()
    }
}

impl fmt::Display for SupportId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "support {}", self.get())
    }
}

impl fmt::Debug for SupportId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "SupportId({})", self.get())
    }
}

/// One of a support's four legs (hydraulic columns). Left and right are as
/// seen from the travelling road facing the face; front is the face side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Column {
    /// Front left.
    FrontLeft,
    /// Front right.
    FrontRight,
    /// Rear left.
    RearLeft,
    /// Rear right.
    RearRight,
}

impl Column {
    /// All columns in FL, FR, RL, RR order (the order of the default
    /// layout's pressure frame).
    pub const ALL: [Self; 4] = [Self::FrontLeft, Self::FrontRight, Self::RearLeft, Self::RearRight];

    /// Index in [`Self::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The two-letter abbreviation used in names: `fl`, `fr`, `rl`, `rr`.
    pub const fn abbreviation(self) -> &'static str {
        match self {
            Self::FrontLeft => "fl",
            Self::FrontRight => "fr",
            Self::RearLeft => "rl",
            Self::RearRight => "rr",
        }
    }
}

/// Physical dimension of a quantity or unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dimension {
    /// A length.
    Length,
    /// A pressure.
    Pressure,
    /// An angle.
    Angle,
    /// A pure number (counts, codes, ratios).
    Dimensionless,
}

/// What a signal measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Quantity {
    /// Length of one column (pin to pin), decoded in millimetres.
    ColumnLength(Column),
    /// Hydraulic pressure in one column's piston chamber, decoded in megapascals.
    ColumnPressure(Column),
    /// Stroke of the advancing ram (support to conveyor), decoded in millimetres.
    AdvanceRamStroke,
    /// A site-specific signal the daemon passes through untouched, in the
    /// unit its definition gives (number chosen by the layout).
    Custom(u16),
}

impl Quantity {
    /// The unit values of this quantity are delivered in (`None`: the
    /// signal's own unit, for [`Self::Custom`]).
    pub const fn canonical_unit(self) -> Option<Unit> {
        match self {
            Self::ColumnLength(_) | Self::AdvanceRamStroke => Some(Unit::Millimetre),
            Self::ColumnPressure(_) => Some(Unit::MegaPascal),
            Self::Custom(_) => None,
        }
    }
}

impl fmt::Display for Quantity {
    /// The name used in TOML layouts, e.g. `column-length-fl`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ColumnLength(column) => write!(f, "column-length-{}", column.abbreviation()),
            Self::ColumnPressure(column) => {
                write!(f, "column-pressure-{}", column.abbreviation())
            }
            Self::AdvanceRamStroke => f.write_str("advance-ram-stroke"),
            Self::Custom(number) => write!(f, "custom-{number}"),
        }
    }
}

impl FromStr for Quantity {
    type Err = crate::Error;

    /// Parses the names [`Display`](fmt::Display) writes: `column-length-fl`,
    /// `column-pressure-rr`, `advance-ram-stroke`, `custom-7`.
    fn from_str(name: &str) -> Result<Self, Self::Err> {
        let column = |abbreviation: &str| Column::ALL.into_iter().find(|column| column.abbreviation() == abbreviation);
        let parsed = if let Some(rest) = name.strip_prefix("column-length-") {
            column(rest).map(Self::ColumnLength)
        } else if let Some(rest) = name.strip_prefix("column-pressure-") {
            column(rest).map(Self::ColumnPressure)
        } else if name == "advance-ram-stroke" {
            Some(Self::AdvanceRamStroke)
        } else if let Some(rest) = name.strip_prefix("custom-") {
            rest.parse().ok().map(Self::Custom)
        } else {
            None
        };
        parsed.ok_or_else(|| crate::Error::UnknownQuantity { name: name.to_owned() })
    }
}

/// A physical unit a signal definition can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Unit {
    /// µm (`um`, `µm`).
    Micrometre,
    /// mm.
    Millimetre,
    /// m.
    Metre,
    /// MPa.
    MegaPascal,
    /// kPa.
    KiloPascal,
    /// bar (0.1 MPa).
    Bar,
    /// Degrees (`deg`, `°`).
    Degree,
    /// No unit (empty string in a DBC).
    None,
}

impl Unit {
    /// Parses the unit strings found in DBC files and TOML layouts
    /// (case-sensitive where SI is: `mm`, `MPa`, `kPa`, `bar`, `um`/`µm`,
    /// `m`, `deg`/`°`, and `""` or `-` for none). `None` if unknown.
    pub fn parse(text: &str) -> Option<Self> {
        Some(match text.trim() {
            "um" | "µm" | "μm" => Self::Micrometre,
            "mm" => Self::Millimetre,
            "m" => Self::Metre,
            "MPa" => Self::MegaPascal,
            "kPa" => Self::KiloPascal,
            "bar" => Self::Bar,
            "deg" | "°" => Self::Degree,
            "" | "-" => Self::None,
            _ => return None,
        })
    }

    /// The symbol, as [`Self::parse`] accepts it.
    pub const fn symbol(self) -> &'static str {
        match self {
            Self::Micrometre => "um",
            Self::Millimetre => "mm",
            Self::Metre => "m",
            Self::MegaPascal => "MPa",
            Self::KiloPascal => "kPa",
            Self::Bar => "bar",
            Self::Degree => "deg",
            Self::None => "",
        }
    }

    /// The unit's dimension.
    pub const fn dimension(self) -> Dimension {
        match self {
            Self::Micrometre | Self::Millimetre | Self::Metre => Dimension::Length,
            Self::MegaPascal | Self::KiloPascal | Self::Bar => Dimension::Pressure,
            Self::Degree => Dimension::Angle,
            Self::None => Dimension::Dimensionless,
        }
    }

    /// Factor that converts a value in this unit into `target`, `None` when
    /// the dimensions differ. Conversions go through mm and MPa.
    pub fn factor_to(self, target: Self) -> Option<f64> {
        if self.dimension() != target.dimension() {
            return None;
        }
        Some(self.base_factor() / target.base_factor())
    }

    /// Factor from this unit to its dimension's base unit (mm, MPa, deg, 1).
    const fn base_factor(self) -> f64 {
        match self {
            Self::Micrometre => 0.001,
            Self::Millimetre | Self::MegaPascal | Self::Degree | Self::None => 1.0,
            Self::Metre => 1000.0,
            Self::KiloPascal => 0.001,
            Self::Bar => 0.1,
        }
    }
}

impl fmt::Display for Unit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.symbol())
    }
}

/// Which measurement a signal is: support and quantity. Unique within a
/// frame map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SignalKey {
    /// The support the measurement belongs to.
    pub support: SupportId,
    /// What is measured.
    pub quantity: Quantity,
}

impl fmt::Display for SignalKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}", self.support, self.quantity)
    }
}

/// A decoded value, or the reason it must not be used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// A good value in the signal's [`Signal::unit`].
    Value(f64),
    /// The value lay outside the signal's declared minimum..maximum, or was
    /// not a number. `physical` is what the frame said (in the definition's
    /// unit, before conversion), kept for diagnostics only.
    OutOfRange {
        /// The rejected physical value.
        physical: f64,
    },
}

/// One decoded signal of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Signal {
    /// Which measurement.
    pub key: SignalKey,
    /// Unit of [`Reading::Value`]: the quantity's canonical unit (mm, MPa),
    /// or the definition's unit for [`Quantity::Custom`].
    pub unit: Unit,
    /// The value, or why there is none.
    pub reading: Reading,
}

impl Signal {
    /// A placeholder for initialising buffers.
    pub const EMPTY: Self = Self {
        key: SignalKey {
            support: match SupportId::new(1) {
                Some(support) => support,
                None => unreachable!(),
            },
            quantity: Quantity::Custom(0),
        },
        unit: Unit::None,
        reading: Reading::OutOfRange { physical: f64::NAN },
    };

    /// The value if it is good, `None` if it was out of range.
    pub const fn value(&self) -> Option<f64> {
        match self.reading {
            Reading::Value(value) => Some(value),
            Reading::OutOfRange { .. } => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantity_names_round_trip() {
        let mut all = vec![Quantity::AdvanceRamStroke, Quantity::Custom(42)];
        for column in Column::ALL {
            all.push(Quantity::ColumnLength(column));
            all.push(Quantity::ColumnPressure(column));
        }
        for quantity in all {
            assert_eq!(quantity.to_string().parse::<Quantity>().ok(), Some(quantity));
        }
        assert!("column-length-xx".parse::<Quantity>().is_err());
        assert!("custom-".parse::<Quantity>().is_err());
        assert!("".parse::<Quantity>().is_err());
    }

    #[test]
    fn unit_conversion() {
        assert_eq!(Unit::Micrometre.factor_to(Unit::Millimetre), Some(0.001));
        assert_eq!(Unit::Metre.factor_to(Unit::Millimetre), Some(1000.0));
        assert_eq!(Unit::Bar.factor_to(Unit::MegaPascal), Some(0.1));
        assert_eq!(Unit::Bar.factor_to(Unit::Millimetre), None);
        assert_eq!(Unit::parse("µm"), Some(Unit::Micrometre));
        assert_eq!(Unit::parse(" MPa "), Some(Unit::MegaPascal));
        assert_eq!(Unit::parse("psi"), None);
        for unit in [Unit::Micrometre, Unit::Bar, Unit::Degree, Unit::None] {
            assert_eq!(Unit::parse(unit.symbol()), Some(unit));
        }
    }

    #[test]
    fn support_ids_exclude_zero() {
        assert!(SupportId::new(0).is_none());
        assert_eq!(SupportId::new(255).map(SupportId::get), Some(255));
    }

    #[test]
    fn out_of_range_has_no_value() {
        let mut signal = Signal::EMPTY;
        assert_eq!(signal.value(), None);
        signal.reading = Reading::Value(3.5);
        assert_eq!(signal.value(), Some(3.5));
    }
}
