//! Frame maps from DBC files, parsed with `can-dbc` at start-up.
//!
//! A DBC file says where each signal sits and how it scales, but not which
//! support and quantity it measures; a [`DbcBinding`] says that. Each rule
//! maps a signal-name pattern to a [`Quantity`]. The support id comes from
//! the pattern's `{support}` placeholder (for names like `S042_LengthFL`:
//! pattern `S{support}_LengthFL`), or, if the pattern has none, from the
//! trailing digits of the message's transmitter node (`BO_ 385
//! SC001_LengthsFront: 8 SC001` is node 1). [`DbcBinding::shieldpose_default`]
//! binds `config/examples/shieldpose.dbc`.
//!
//! Every message becomes a frame of the map, so frames of unbound messages
//! are known (decoded to no signals) rather than counted as unknown ids.
//! CAN FD is taken from the `VFrameFormat` message attribute (a value
//! naming `..._FD`, or index 14/15 of Vector's usual enum) or a size above
//! 8 bytes. A DBC minimum and maximum of both 0 mean "no range", as in the
//! DBC convention (and cantools).

use can_dbc::{
    AttributeDefinition, AttributeValue, AttributeValueType, Dbc, MessageId, MultiplexIndicator, NumericValue,
    SignalExtendedValueType,
};

use crate::Error;
use crate::decode::{ByteOrder, FrameMapBuilder, FrameSpec, SignalLayout, SignalSpec, ValueType};
use crate::frame::CanId;
use crate::signal::{Column, Quantity, SignalKey, SupportId, Unit};

/// The placeholder for the support number in a [`DbcBinding`] pattern.
pub const SUPPORT_PLACEHOLDER: &str = "{support}";

/// Vector's `VFrameFormat` attribute, which marks CAN FD messages.
const FRAME_FORMAT_ATTRIBUTE: &str = "VFrameFormat";

#[derive(Debug, Clone, PartialEq, Eq)]
struct SignalRule {
    /// Text before the placeholder (the whole name when there is none).
    prefix: String,
    /// Text after the placeholder; `None` when the pattern has no placeholder.
    suffix: Option<String>,
    quantity: Quantity,
}

/// What a name matched: the quantity, and the support digits if the pattern
/// had a placeholder.
type Binding<'a> = (Quantity, Option<&'a str>);

/// Which DBC signals measure what (see the module docs).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct DbcBinding {
    rules: Vec<SignalRule>,
}

impl DbcBinding {
    /// A binding with no rules (binds nothing).
    pub fn new() -> Self {
        Self::default()
    }

    /// The binding for `config/examples/shieldpose.dbc`: signals
    /// `ColumnLength_FL` .. `ColumnLength_RR` and `ColumnPressure_FL` ..
    /// `ColumnPressure_RR`, support from the transmitter `SCnnn`.
    pub fn shieldpose_default() -> Self {
        let mut binding = Self::new();
        for column in Column::ALL {
            let suffix = column.abbreviation().to_ascii_uppercase();
            for (name, quantity) in
                [("ColumnLength", Quantity::ColumnLength(column)), ("ColumnPressure", Quantity::ColumnPressure(column))]
            {
                binding.rules.push(SignalRule { prefix: format!("{name}_{suffix}"), suffix: None, quantity });
            }
        }
        binding
    }

    /// Adds a rule: signals whose name matches `pattern` measure `quantity`.
    /// `pattern` is a literal name with at most one [`SUPPORT_PLACEHOLDER`],
    /// which matches the support number's decimal digits.
    pub fn add_rule(&mut self, pattern: &str, quantity: Quantity) -> Result<(), Error> {
        let bad = |reason| Error::DbcBadPattern { pattern: pattern.to_owned(), reason };
        if pattern.is_empty() {
            return Err(bad("the pattern is empty"));
        }
        let rule = match pattern.split_once(SUPPORT_PLACEHOLDER) {
            None => SignalRule { prefix: pattern.to_owned(), suffix: None, quantity },
            Some((prefix, suffix)) => {
                if suffix.contains(SUPPORT_PLACEHOLDER) {
                    return Err(bad("the pattern has more than one {support}"));
                }
                if suffix.starts_with(|c: char| c.is_ascii_digit()) {
                    return Err(bad("a digit right after {support} makes the number ambiguous"));
                }
                SignalRule { prefix: prefix.to_owned(), suffix: Some(suffix.to_owned()), quantity }
            }
        };
        self.rules.push(rule);
        Ok(())
    }

    /// [`Self::add_rule`], by value, for chaining.
    pub fn with_rule(mut self, pattern: &str, quantity: Quantity) -> Result<Self, Error> {
        self.add_rule(pattern, quantity)?;
        Ok(self)
    }

    /// Number of rules.
    pub fn len(&self) -> usize {
        self.rules.len()
    }

    /// `true` when there are no rules.
    pub fn is_empty(&self) -> bool {
        self.rules.is_empty()
    }

    /// The first rule matching `name`.
    fn bind<'a>(&self, name: &'a str) -> Option<Binding<'a>> {
        self.rules.iter().find_map(|rule| match &rule.suffix {
            None => (name == rule.prefix).then_some((rule.quantity, None)),
            Some(suffix) => {
                let digits = name.strip_prefix(rule.prefix.as_str())?.strip_suffix(suffix.as_str())?;
                let all_digits = !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit());
                all_digits.then_some((rule.quantity, Some(digits)))
            }
        })
    }
}

/// What [`FrameMapBuilder::add_dbc`] took from a DBC file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DbcReport {
    /// Messages added as frames.
    pub frames: usize,
    /// Signals bound to a quantity and added.
    pub bound_signals: usize,
    /// Signals no rule matched (their frames are still known).
    pub ignored_signals: usize,
    /// Messages skipped because their id is not a CAN id (e.g. Vector's
    /// `VECTOR__INDEPENDENT_SIG_MSG` pseudo-message).
    pub skipped_messages: usize,
}

fn numeric(value: NumericValue) -> f64 {
    match value {
        NumericValue::Uint(value) => value as f64,
        NumericValue::Int(value) => value as f64,
        NumericValue::Double(value) => value,
    }
}

/// Trailing decimal digits of `name` as a support id.
fn trailing_support(name: &str) -> Option<SupportId> {
    let digits_start = name.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    name[digits_start..].parse().ok().and_then(SupportId::new)
}

/// `true` when the message is CAN FD by its `VFrameFormat` attribute.
fn is_fd_by_attribute(dbc: &Dbc, id: MessageId) -> bool {
    let Some(value) = dbc.resolved_message_attribute(id, FRAME_FORMAT_ATTRIBUTE) else {
        return false;
    };
    let enum_names = dbc.attribute_definitions.iter().find_map(|definition| match definition {
        AttributeDefinition::Message(name, AttributeValueType::Enum(names)) if name == FRAME_FORMAT_ATTRIBUTE => {
            Some(names)
        }
        _ => None,
    });
    let index = match value {
        AttributeValue::String(text) => return text.ends_with("_FD"),
        AttributeValue::Uint(index) => *index,
        AttributeValue::Int(index) => u64::try_from(*index).unwrap_or(u64::MAX),
        AttributeValue::Double(index) => *index as u64,
    };
    match enum_names {
        Some(names) => {
            usize::try_from(index).ok().and_then(|index| names.get(index)).is_some_and(|name| name.ends_with("_FD"))
        }
        // Vector's enum: 14 = StandardCAN_FD, 15 = ExtendedCAN_FD.
        None => matches!(index, 14 | 15),
    }
}

impl FrameMapBuilder {
    /// Adds every message of the DBC `text` as a frame and every signal
    /// `binding` matches as a signal. Errors name the message and signal at
    /// fault.
    pub fn add_dbc(&mut self, text: &str, binding: &DbcBinding) -> Result<DbcReport, Error> {
        let dbc = Dbc::try_from(text)?;
        let mut report = DbcReport::default();
        for message in &dbc.messages {
            let id = match message.id {
                MessageId::Standard(id) => CanId::standard(id),
                MessageId::Extended(id) => CanId::extended(id),
            };
            let Some(id) = id else {
                report.skipped_messages += 1;
                continue;
            };
            let fd = message.size > 8 || is_fd_by_attribute(&dbc, message.id);
            let length = u8::try_from(message.size).unwrap_or(u8::MAX);
            self.frame(FrameSpec { id, fd, length })?;
            report.frames += 1;
            for signal in &message.signals {
                let Some((quantity, digits)) = binding.bind(&signal.name) else {
                    report.ignored_signals += 1;
                    continue;
                };
                let context = || (message.name.clone(), signal.name.clone());
                let support = match digits {
                    Some(digits) => digits.parse().ok().and_then(SupportId::new),
                    None => message.transmitter.as_deref().and_then(trailing_support),
                };
                let Some(support) = support else {
                    let (message, signal) = context();
                    return Err(Error::DbcNoSupport { message, signal });
                };
                if matches!(
                    signal.multiplexer_indicator,
                    MultiplexIndicator::MultiplexedSignal(_) | MultiplexIndicator::MultiplexorAndMultiplexedSignal(_)
                ) {
                    let (message, signal) = context();
                    return Err(Error::DbcMultiplexed { message, signal });
                }
                let Some(unit) = Unit::parse(&signal.unit) else {
                    let (message, signal_name) = context();
                    return Err(Error::DbcUnknownUnit { message, signal: signal_name, unit: signal.unit.clone() });
                };
                let key = SignalKey { support, quantity };
                let value_type = match dbc.extended_value_type_for_signal(message.id, &signal.name) {
                    Some(SignalExtendedValueType::IEEEfloat32Bit) => ValueType::Float32,
                    Some(SignalExtendedValueType::IEEEdouble64bit) => ValueType::Float64,
                    Some(SignalExtendedValueType::SignedOrUnsignedInteger) | None => match signal.value_type {
                        can_dbc::ValueType::Signed => ValueType::Signed,
                        can_dbc::ValueType::Unsigned => ValueType::Unsigned,
                    },
                };
                let (min, max) = match (numeric(signal.min), numeric(signal.max)) {
                    (min, max) if min == 0.0 && max == 0.0 => (f64::NEG_INFINITY, f64::INFINITY),
                    range => range,
                };
                let invalid = |reason: &str| Error::InvalidSignal {
                    id,
                    key,
                    reason: format!("DBC signal {}: {reason}", signal.name),
                };
                let layout = SignalLayout {
                    start_bit: u16::try_from(signal.start_bit).map_err(|_| invalid("start bit above 65535"))?,
                    bit_length: u8::try_from(signal.size).map_err(|_| invalid("size above 255"))?,
                    byte_order: match signal.byte_order {
                        can_dbc::ByteOrder::LittleEndian => ByteOrder::LittleEndian,
                        can_dbc::ByteOrder::BigEndian => ByteOrder::BigEndian,
                    },
                    value_type,
                    factor: signal.factor,
                    offset: signal.offset,
                    min,
                    max,
                    unit,
                };
                self.signal(id, SignalSpec { key, layout })?;
                report.bound_signals += 1;
            }
        }
        Ok(report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decode::{DecodeErrorKind, SignalBuffer};
    use crate::frame::CanFrame;

    const SMALL_DBC: &str = r#"VERSION ""

NS_ :

BS_:

BU_: SC001 SC002 Gateway

BO_ 385 SC001_LengthsFront: 8 SC001
 SG_ ColumnLength_FL : 0|32@1+ (0.001,0) [0|10000] "mm" Gateway
 SG_ ColumnLength_FR : 32|32@1+ (0.001,0) [0|10000] "mm" Gateway

BO_ 2147484290 Motorola_Ext: 8 Gateway
 SG_ S002_PressFL : 7|16@0- (0.1,0) [-100|5000] "bar" Gateway
 SG_ Temperature : 23|8@0+ (1,-40) [0|0] "degC" Gateway

BO_ 1 FdFrame: 12 SC002
 SG_ ColumnLength_RL : 0|32@1+ (1,0) [0|0] "um" Gateway

BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","StandardCAN_FD","ExtendedCAN_FD";
BA_DEF_DEF_ "VFrameFormat" "StandardCAN";
BA_ "VFrameFormat" BO_ 1 14;
"#;

    fn binding() -> DbcBinding {
        DbcBinding::shieldpose_default()
            .with_rule("S{support}_PressFL", Quantity::ColumnPressure(Column::FrontLeft))
            .unwrap()
    }

    #[test]
    fn builds_a_map_from_dbc_text() {
        let mut builder = FrameMapBuilder::new();
        let report = builder.add_dbc(SMALL_DBC, &binding()).unwrap();
        assert_eq!(report, DbcReport { frames: 3, bound_signals: 4, ignored_signals: 1, skipped_messages: 0 });
        let map = builder.build().unwrap();
        let extended = CanId::extended(642).unwrap();
        assert!(map.frame(extended).is_some_and(|spec| !spec.fd));
        let fd = map.frame(CanId::standard(1).unwrap()).unwrap();
        assert!(fd.fd && fd.length == 12);

        let mut out = SignalBuffer::new();
        // Motorola signed: 0xFF38 = -200 -> -20 bar = -2 MPa.
        let frame = CanFrame::classic(extended, &[0xFF, 0x38, 0, 0, 0, 0, 0, 0]).unwrap();
        let decoded = map.decode(&frame, &mut out).unwrap();
        assert_eq!(decoded.signals.len(), 1);
        assert_eq!(decoded.signals[0].key.support.get(), 2);
        let value = decoded.signals[0].value().unwrap();
        assert!((value + 2.0).abs() < 1e-12, "{value}");

        // um with [0|0] range: unbounded, converted to mm.
        let frame = CanFrame::fd(CanId::standard(1).unwrap(), &[0xFF; 12], 0).unwrap();
        let decoded = map.decode(&frame, &mut out).unwrap();
        assert_eq!(decoded.signals[0].value(), Some(f64::from(u32::MAX) * 0.001));
        let classic = CanFrame::classic(CanId::standard(1).unwrap(), &[0; 8]).unwrap();
        assert_eq!(map.decode(&classic, &mut out), Err(DecodeErrorKind::FdMismatch));
    }

    #[test]
    fn reports_unusable_bindings() {
        let furlongs = SMALL_DBC.replace("\"mm\"", "\"furlong\"");
        let error = FrameMapBuilder::new().add_dbc(&furlongs, &binding()).unwrap_err();
        assert!(matches!(error, Error::DbcUnknownUnit { ref unit, .. } if unit == "furlong"), "{error}");

        let no_support = SMALL_DBC.replace("Motorola_Ext: 8 Gateway", "Motorola_Ext: 8 Vector__XXX");
        let binding = DbcBinding::new().with_rule("S002_PressFL", Quantity::ColumnPressure(Column::FrontLeft)).unwrap();
        let error = FrameMapBuilder::new().add_dbc(&no_support, &binding).unwrap_err();
        assert!(matches!(error, Error::DbcNoSupport { .. }), "{error}");

        let error = FrameMapBuilder::new().add_dbc("BO_ nonsense", &binding).unwrap_err();
        assert!(matches!(error, Error::DbcParse { .. }), "{error}");

        for pattern in ["", "A{support}{support}", "A{support}1"] {
            assert!(DbcBinding::new().with_rule(pattern, Quantity::Custom(0)).is_err());
        }
    }

    #[test]
    fn patterns_match_digits_only() {
        let binding = binding();
        assert_eq!(binding.bind("S042_PressFL"), Some((Quantity::ColumnPressure(Column::FrontLeft), Some("042"))));
        assert_eq!(binding.bind("S_PressFL"), None);
        assert_eq!(binding.bind("Sx1_PressFL"), None);
        assert_eq!(binding.bind("ColumnPressure_RR"), Some((Quantity::ColumnPressure(Column::RearRight), None)));
        assert_eq!(trailing_support("SC042"), SupportId::new(42));
        assert_eq!(trailing_support("SC000"), None);
        assert_eq!(trailing_support("Gateway"), None);
    }
}
