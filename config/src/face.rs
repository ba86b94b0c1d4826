//! The face's CAN layout file (`face.toml`): serde structures and the loader that compiles them
//! into a [`shieldpose_adapters::FrameMap`].
//!
//! The file describes frames three ways, freely combined: `[[group]]` (one frame definition
//! repeated for a range of nodes, id = group id + node), `[[frame]]` (one frame, each signal
//! naming its support) and `[dbc]` (a DBC file and the rules binding its signal names to
//! quantities). `config/examples/face.toml` is the default layout and documents every key; it
//! is embedded as [`DEFAULT_FACE_TOML`]. All checking happens here, at start-up: bit ranges,
//! units, duplicate ids and measurements; errors name the file and the `group[i].signal[j]`
//! at fault.

use std::path::Path;

use serde::Deserialize;
use shieldpose_adapters::{
    ByteOrder, CanId, DbcBinding, DbcReport, FrameMap, FrameMapBuilder, FrameSpec, Quantity, SignalKey, SignalLayout,
    SignalSpec, SupportId, Unit, ValueType,
};

use crate::ConfigError;

/// The shipped default layout (`config/examples/face.toml`).
pub const DEFAULT_FACE_TOML: &str = include_str!("../examples/face.toml");

/// A face layout file as written (see `config/examples/face.toml`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaceLayoutFile {
    /// Frame definitions repeated over a range of nodes.
    #[serde(default)]
    pub group: Vec<GroupDef>,
    /// Single frames.
    #[serde(default)]
    pub frame: Vec<FrameDef>,
    /// Frames from a DBC file.
    pub dbc: Option<DbcDef>,
}

/// `[[group]]`: the same frame for every node in `nodes`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupDef {
    /// A label for messages.
    pub name: Option<String>,
    /// First and last node, inclusive (1..=255); the node number is the support id.
    pub nodes: [u8; 2],
    /// Frame id of node `n` is `id + n`.
    pub id: u32,
    /// 29-bit ids (default: 11-bit).
    #[serde(default)]
    pub extended: bool,
    /// CAN FD frames (default: classic).
    #[serde(default)]
    pub fd: bool,
    /// Required data length in bytes.
    pub length: u8,
    /// The signals of each frame.
    pub signal: Vec<SignalDef>,
}

/// `[[frame]]`: one frame.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameDef {
    /// The frame id.
    pub id: u32,
    /// 29-bit id (default: 11-bit).
    #[serde(default)]
    pub extended: bool,
    /// CAN FD frame (default: classic).
    #[serde(default)]
    pub fd: bool,
    /// Required data length in bytes.
    pub length: u8,
    /// The frame's signals (may be empty: the id is then known but carries nothing used).
    #[serde(default)]
    pub signal: Vec<SignalDef>,
}

/// `[[group.signal]]` or `[[frame.signal]]`: one signal, its bits and scaling.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SignalDef {
    /// The support (1..=255) the measurement belongs to: required in a `[[frame]]`, not allowed
    /// in a `[[group]]` (there the node is the support).
    pub support: Option<u8>,
    /// Quantity name, e.g. `column-length-fl`.
    pub quantity: String,
    /// Start bit in DBC numbering (LSB for little-endian, MSB for big-endian).
    pub start_bit: u16,
    /// Width in bits.
    pub bits: u8,
    /// `little` (Intel, default) or `big` (Motorola).
    #[serde(default)]
    pub byte_order: ByteOrderDef,
    /// `unsigned` (default), `signed`, `float32` or `float64`.
    #[serde(default)]
    pub value_type: ValueTypeDef,
    /// `physical = raw * factor + offset`; default 1.
    #[serde(default = "one")]
    pub factor: f64,
    /// Default 0.
    #[serde(default)]
    pub offset: f64,
    /// Smallest good physical value; no bound if absent.
    pub min: Option<f64>,
    /// Largest good physical value; no bound if absent.
    pub max: Option<f64>,
    /// Unit of the physical value (`mm`, `um`, `m`, `MPa`, `kPa`, `bar`, `deg`, `""`).
    pub unit: String,
}

fn one() -> f64 {
    1.0
}

/// Byte order keyword.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ByteOrderDef {
    /// Intel.
    #[default]
    Little,
    /// Motorola.
    Big,
}

/// Value type keyword.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ValueTypeDef {
    /// Unsigned integer.
    #[default]
    Unsigned,
    /// Two's complement integer.
    Signed,
    /// IEEE single.
    Float32,
    /// IEEE double.
    Float64,
}

/// `[dbc]`: frames from a DBC file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DbcDef {
    /// Path of the DBC file, relative to the layout file.
    pub file: String,
    /// Bind shieldpose.dbc's signal names (`ColumnLength_FL` ..), default true.
    #[serde(default = "yes")]
    pub default_rules: bool,
    /// Further bindings.
    #[serde(default)]
    pub rule: Vec<DbcRuleDef>,
}

fn yes() -> bool {
    true
}

/// `[[dbc.rule]]`: DBC signals named like `pattern` measure `quantity`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DbcRuleDef {
    /// A signal name, optionally with one `{support}` placeholder for the support's digits.
    pub pattern: String,
    /// Quantity name.
    pub quantity: String,
}

/// A loaded layout: the compiled frame map, and what the DBC file (if any) contributed.
#[derive(Debug, Clone)]
pub struct FaceLayout {
    /// The decode table.
    pub map: FrameMap,
    /// What `[dbc]` added, if the file has one.
    pub dbc: Option<DbcReport>,
}

impl FaceLayout {
    /// The default layout (the embedded `face.toml`).
    pub fn default_layout() -> Self {
        // The embedded file is tested to load; failing here is a build defect, not a user error.
        Self::from_toml_str(DEFAULT_FACE_TOML, "built-in face.toml", None).expect("the built-in face layout loads")
    }

    /// Loads a layout file; a `[dbc]` file is looked up relative to it.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file, the definition (`group[i].signal[j]`) and the reason.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: path.into(), source })?;
        Self::from_toml_str(&text, &path.display().to_string(), path.parent())
    }

    /// Parses and compiles TOML text; `origin` names it in errors, `base_dir` resolves a
    /// relative `[dbc] file` (the current directory when `None`).
    ///
    /// # Errors
    /// As [`FaceLayout::load`].
    pub fn from_toml_str(text: &str, origin: &str, base_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let file: FaceLayoutFile =
            toml::from_str(text).map_err(|e| ConfigError::Parse { origin: origin.into(), message: e.to_string() })?;
        file.compile(origin, base_dir)
    }
}

impl FaceLayoutFile {
    /// Compiles the definitions into a [`FaceLayout`].
    ///
    /// # Errors
    /// As [`FaceLayout::load`].
    pub fn compile(&self, origin: &str, base_dir: Option<&Path>) -> Result<FaceLayout, ConfigError> {
        let invalid = |key: String, reason: String| ConfigError::Invalid { origin: origin.into(), key, reason };
        let mut builder = FrameMapBuilder::new();

        for (g, group) in self.group.iter().enumerate() {
            let key = |suffix: &str| match &group.name {
                Some(name) => format!("group[{g}] ({name}){suffix}"),
                None => format!("group[{g}]{suffix}"),
            };
            let [first, last] = group.nodes;
            if first == 0 || first > last {
                return Err(invalid(key(".nodes"), format!("[{first}, {last}] is not a range within 1..=255")));
            }
            let quantities = group
                .signal
                .iter()
                .enumerate()
                .map(|(s, signal)| {
                    let signal_key = || key(&format!(".signal[{s}]"));
                    if signal.support.is_some() {
                        return Err(invalid(
                            signal_key(),
                            "`support` is not allowed in a [[group]]: the node is the support".into(),
                        ));
                    }
                    parse_quantity(&signal.quantity).map_err(|reason| invalid(signal_key(), reason))
                })
                .collect::<Result<Vec<_>, _>>()?;
            for node in first..=last {
                // `first` >= 1, so every node is non-zero.
                let support = SupportId::new(node).expect("nodes start at 1");
                let id = can_id(group.id.checked_add(u32::from(node)), group.extended)
                    .map_err(|reason| invalid(key(".id"), format!("{reason} (for node {node})")))?;
                builder
                    .frame(FrameSpec { id, fd: group.fd, length: group.length })
                    .map_err(|e| invalid(key(""), format!("node {node}: {e}")))?;
                for (s, (signal, quantity)) in group.signal.iter().zip(&quantities).enumerate() {
                    let signal_key = || key(&format!(".signal[{s}]"));
                    let layout = signal.to_layout().map_err(|reason| invalid(signal_key(), reason))?;
                    builder
                        .signal(id, SignalSpec { key: SignalKey { support, quantity: *quantity }, layout })
                        .map_err(|e| invalid(signal_key(), e.to_string()))?;
                }
            }
        }

        for (f, frame) in self.frame.iter().enumerate() {
            let key = |suffix: &str| format!("frame[{f}]{suffix}");
            let id = can_id(Some(frame.id), frame.extended).map_err(|reason| invalid(key(".id"), reason))?;
            builder
                .frame(FrameSpec { id, fd: frame.fd, length: frame.length })
                .map_err(|e| invalid(key(""), e.to_string()))?;
            for (s, signal) in frame.signal.iter().enumerate() {
                let signal_key = || key(&format!(".signal[{s}]"));
                let support = signal
                    .support
                    .and_then(SupportId::new)
                    .ok_or_else(|| invalid(signal_key(), "`support` (1..=255) is required in a [[frame]]".into()))?;
                let quantity = parse_quantity(&signal.quantity).map_err(|reason| invalid(signal_key(), reason))?;
                let layout = signal.to_layout().map_err(|reason| invalid(signal_key(), reason))?;
                builder
                    .signal(id, SignalSpec { key: SignalKey { support, quantity }, layout })
                    .map_err(|e| invalid(signal_key(), e.to_string()))?;
            }
        }

        let dbc = match &self.dbc {
            None => None,
            Some(dbc) => {
                let mut binding = if dbc.default_rules { DbcBinding::shieldpose_default() } else { DbcBinding::new() };
                for (r, rule) in dbc.rule.iter().enumerate() {
                    let rule_key = || format!("dbc.rule[{r}]");
                    let quantity = parse_quantity(&rule.quantity).map_err(|reason| invalid(rule_key(), reason))?;
                    binding.add_rule(&rule.pattern, quantity).map_err(|e| invalid(rule_key(), e.to_string()))?;
                }
                let path = base_dir.map_or_else(|| Path::new(&dbc.file).to_path_buf(), |dir| dir.join(&dbc.file));
                let text =
                    std::fs::read_to_string(&path).map_err(|source| ConfigError::Io { path: path.clone(), source })?;
                let report = builder
                    .add_dbc(&text, &binding)
                    .map_err(|e| invalid("dbc.file".into(), format!("{}: {e}", path.display())))?;
                Some(report)
            }
        };

        let map = builder.build().map_err(|e| invalid("(layout)".into(), e.to_string()))?;
        Ok(FaceLayout { map, dbc })
    }
}

impl SignalDef {
    /// The adapters layout, or why the definition is unusable.
    fn to_layout(&self) -> Result<SignalLayout, String> {
        let unit = Unit::parse(&self.unit)
            .ok_or_else(|| format!("unknown unit `{}` (known: mm, um, m, MPa, kPa, bar, deg, \"\")", self.unit))?;
        Ok(SignalLayout {
            start_bit: self.start_bit,
            bit_length: self.bits,
            byte_order: match self.byte_order {
                ByteOrderDef::Little => ByteOrder::LittleEndian,
                ByteOrderDef::Big => ByteOrder::BigEndian,
            },
            value_type: match self.value_type {
                ValueTypeDef::Unsigned => ValueType::Unsigned,
                ValueTypeDef::Signed => ValueType::Signed,
                ValueTypeDef::Float32 => ValueType::Float32,
                ValueTypeDef::Float64 => ValueType::Float64,
            },
            factor: self.factor,
            offset: self.offset,
            min: self.min.unwrap_or(f64::NEG_INFINITY),
            max: self.max.unwrap_or(f64::INFINITY),
            unit,
        })
    }
}

fn parse_quantity(name: &str) -> Result<Quantity, String> {
    name.parse::<Quantity>().map_err(|e| e.to_string())
}

fn can_id(number: Option<u32>, extended: bool) -> Result<CanId, String> {
    let number = number.ok_or("id overflows")?;
    let id = if extended { CanId::extended(number) } else { u16::try_from(number).ok().and_then(CanId::standard) };
    id.ok_or_else(|| {
        if extended {
            format!("{number:#X} exceeds 29 bits (0x1FFFFFFF)")
        } else {
            format!("{number:#X} exceeds 11 bits (0x7FF); set extended = true for a 29-bit id")
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use shieldpose_adapters::layout::default_map;
    use shieldpose_adapters::{CanFrame, SignalBuffer};

    #[test]
    fn the_shipped_file_is_the_default_layout() {
        let layout = FaceLayout::default_layout();
        let reference = default_map();
        assert_eq!(layout.map.frame_count(), reference.frame_count());
        assert_eq!(layout.map.signal_count(), reference.signal_count());
        assert!(layout.dbc.is_none());
        let ours: Vec<_> = layout.map.signals().collect();
        let theirs: Vec<_> = reference.signals().collect();
        assert_eq!(ours, theirs, "face.toml and shieldpose_adapters::layout differ");
        assert_eq!(layout.map.frames().collect::<Vec<_>>(), reference.frames().collect::<Vec<_>>());
    }

    #[test]
    fn the_shipped_dbc_loads_through_the_dbc_section() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
        let text = "[dbc]\nfile = \"shieldpose.dbc\"\n";
        let layout = FaceLayout::from_toml_str(text, "inline", Some(&dir)).unwrap();
        let report = layout.dbc.unwrap();
        assert_eq!((report.frames, report.bound_signals, report.ignored_signals), (765, 2040, 0));
        let ours: Vec<_> = layout.map.signals().collect();
        let theirs: Vec<_> = default_map().signals().collect();
        assert_eq!(ours, theirs, "shieldpose.dbc and shieldpose_adapters::layout differ");
    }

    #[test]
    fn single_frames_and_big_endian_signals() {
        let text = r#"
[[frame]]
id = 0x18FF0A01
extended = true
length = 2

[[frame.signal]]
support = 7
quantity = "advance-ram-stroke"
start_bit = 7
bits = 16
byte_order = "big"
factor = 0.1
min = 0
max = 1200
unit = "mm"
"#;
        let layout = FaceLayout::from_toml_str(text, "inline", None).unwrap();
        let id = CanId::extended(0x18FF_0A01).unwrap();
        let frame = CanFrame::classic(id, &[0x01, 0x2C]).unwrap();
        let mut out = SignalBuffer::new();
        let decoded = layout.map.decode(&frame, &mut out).unwrap();
        assert_eq!(decoded.signals[0].key.support.get(), 7);
        assert_eq!(decoded.signals[0].value(), Some(300.0 * 0.1));
    }

    fn error_of(text: &str) -> String {
        FaceLayout::from_toml_str(text, "bad.toml", None).unwrap_err().to_string()
    }

    #[test]
    fn errors_name_the_definition() {
        let group = "[[group]]\nnodes = [1, 2]\nid = 0x180\nlength = 8\n[[group.signal]]\nstart_bit = 0\nbits = 32\n";
        let text = format!("{group}quantity = \"column-length-fl\"\nunit = \"bar\"\n");
        let message = error_of(&text);
        assert!(message.contains("bad.toml") && message.contains("group[0].signal[0]"), "{message}");
        assert!(message.contains("bar"), "{message}");

        let message = error_of(&format!("{group}quantity = \"column-length-xx\"\nunit = \"mm\"\n"));
        assert!(message.contains("unknown quantity"), "{message}");

        let message = error_of(&format!("{group}quantity = \"column-length-fl\"\nunit = \"furlong\"\n"));
        assert!(message.contains("furlong"), "{message}");

        let message = error_of(&text.replace("id = 0x180", "id = 0x7FF"));
        assert!(message.contains("11 bits"), "{message}");

        let message = error_of(&text.replace("nodes = [1, 2]", "nodes = [3, 2]"));
        assert!(message.contains("group[0].nodes"), "{message}");

        let message = error_of("[[frame]]\nid = 1\nlength = 8\nsurprise = 1\n");
        assert!(message.contains("surprise"), "{message}");

        let twice = "[[frame]]\nid = 0x181\nlength = 8\n";
        let message = error_of(&format!("{twice}{twice}"));
        assert!(message.contains("frame[1]") && message.contains("defined twice"), "{message}");

        let message = error_of("[dbc]\nfile = \"/nonexistent/face.dbc\"\n");
        assert!(message.contains("/nonexistent/face.dbc"), "{message}");
    }
}
