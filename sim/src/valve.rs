//! Valve commands: the twin's input, in-process ([`ValveCommand`]) or as CAN frames.
//!
//! # Proposed valve frame (not yet in the adapters' default layout)
//!
//! | id          | byte 0                | byte 1               | bytes 2-7 |
//! |-------------|-----------------------|----------------------|-----------|
//! | 0x480 + n   | front group command   | rear group command   | absent    |
//!
//! Classic frame, DLC 2 (longer frames are accepted, the extra bytes ignored). Command codes:
//! 0 = hold (valves closed), 1 = raise (pressure to the rodless chamber), 2 = lower (rodless
//! chamber to return). Any other code is rejected as a whole frame (the support keeps its last
//! command), so a corrupted command never moves a column. `n` is the node number 1..=255 as in
//! the sensor frames 0x180/0x280/0x380 + n; 0x480 + 255 = 0x57F stays an 11-bit id.

use shieldpose_adapters::{CanFrame, CanId, FrameKind, SupportId};

/// First id of the proposed valve command frames (0x480 + node).
pub const VALVE_COMMAND_ID_BASE: u16 = 0x480;
/// Data length of a valve command frame.
pub const VALVE_COMMAND_LENGTH: usize = 2;

/// What a column group's valve does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ValveCommand {
    /// Valves closed: the oil volume is locked (the column may still yield at rated pressure).
    #[default]
    Hold,
    /// Pressure to the rodless chamber at the configured raise flow rate, up to the setting
    /// (pump) pressure.
    Raise,
    /// Rodless chamber to return at the configured lower flow rate.
    Lower,
}

impl ValveCommand {
    /// The frame code (0 hold, 1 raise, 2 lower).
    pub const fn code(self) -> u8 {
        match self {
            Self::Hold => 0,
            Self::Raise => 1,
            Self::Lower => 2,
        }
    }

    /// The command of a frame code; `None` for an unknown code.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::Hold),
            1 => Some(Self::Raise),
            2 => Some(Self::Lower),
            _ => None,
        }
    }

    /// Lower-case name (`hold`, `raise`, `lower`), as in scenario files and the truth log.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::Raise => "raise",
            Self::Lower => "lower",
        }
    }

    /// Parses [`Self::as_str`]'s names.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "hold" => Some(Self::Hold),
            "raise" => Some(Self::Raise),
            "lower" => Some(Self::Lower),
            _ => None,
        }
    }
}

/// A column group of a support: the two front or the two rear columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Group {
    /// Front columns (S1).
    Front = 0,
    /// Rear columns (S2).
    Rear = 1,
}

impl Group {
    /// Both groups, front first.
    pub const BOTH: [Group; 2] = [Group::Front, Group::Rear];

    /// 0 for front, 1 for rear.
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// Commands for both groups of one support.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ValveCommands {
    /// Front group.
    pub front: ValveCommand,
    /// Rear group.
    pub rear: ValveCommand,
}

/// The valve frame id of `node`.
pub fn valve_frame_id(node: SupportId) -> CanId {
    // 0x480 + 255 = 0x57F < 0x7FF, so the id always fits 11 bits.
    CanId::standard(VALVE_COMMAND_ID_BASE + u16::from(node.get())).unwrap_or(CanId::from_canid_t(0))
}

/// Builds a valve command frame for `node`.
pub fn encode_valve_frame(node: SupportId, commands: ValveCommands) -> CanFrame {
    // Two bytes always fit a classic frame.
    CanFrame::classic(valve_frame_id(node), &[commands.front.code(), commands.rear.code()]).unwrap_or(CanFrame::EMPTY)
}

/// Why a frame was not taken as a valve command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValveFrameError {
    /// Not a valve command id (another frame on the bus: ignore it).
    NotAValveFrame,
    /// A valve id, but not a classic data frame of at least two bytes.
    BadShape,
    /// A command code other than 0, 1, 2.
    UnknownCode(u8),
}

/// Decodes a valve command frame into its node and commands.
///
/// # Errors
/// [`ValveFrameError`] says whether the frame is simply another frame or a malformed command.
pub fn decode_valve_frame(frame: &CanFrame) -> Result<(SupportId, ValveCommands), ValveFrameError> {
    let id = frame.id();
    let number = id.number();
    let base = u32::from(VALVE_COMMAND_ID_BASE);
    if id.is_extended() || !(base + 1..=base + 255).contains(&number) {
        return Err(ValveFrameError::NotAValveFrame);
    }
    // number - base lies in 1..=255 here.
    let node = SupportId::new((number - base) as u8).ok_or(ValveFrameError::NotAValveFrame)?;
    if frame.kind() != FrameKind::Classic || frame.len() < VALVE_COMMAND_LENGTH {
        return Err(ValveFrameError::BadShape);
    }
    let data = frame.data();
    let front = ValveCommand::from_code(data[0]).ok_or(ValveFrameError::UnknownCode(data[0]))?;
    let rear = ValveCommand::from_code(data[1]).ok_or(ValveFrameError::UnknownCode(data[1]))?;
    Ok((node, ValveCommands { front, rear }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use shieldpose_adapters::candump::parse_frame;

    #[test]
    fn literal_frames_decode() {
        let frame = parse_frame(b"48C#0102").unwrap();
        let (node, cmd) = decode_valve_frame(&frame).unwrap();
        assert_eq!(node.get(), 12);
        assert_eq!(cmd, ValveCommands { front: ValveCommand::Raise, rear: ValveCommand::Lower });
        assert_eq!(decode_valve_frame(&parse_frame(b"181#0000").unwrap()), Err(ValveFrameError::NotAValveFrame));
        assert_eq!(decode_valve_frame(&parse_frame(b"480#0000").unwrap()), Err(ValveFrameError::NotAValveFrame));
        assert_eq!(decode_valve_frame(&parse_frame(b"481#01").unwrap()), Err(ValveFrameError::BadShape));
        assert_eq!(decode_valve_frame(&parse_frame(b"481#0103").unwrap()), Err(ValveFrameError::UnknownCode(3)));
        assert_eq!(decode_valve_frame(&parse_frame(b"57F#0000FFFF").unwrap()).unwrap().0.get(), 255);
    }

    #[test]
    fn encode_round_trips() {
        let node = SupportId::new(200).unwrap();
        let cmd = ValveCommands { front: ValveCommand::Hold, rear: ValveCommand::Raise };
        let frame = encode_valve_frame(node, cmd);
        assert_eq!(frame.id().number(), 0x480 + 200);
        assert_eq!(decode_valve_frame(&frame), Ok((node, cmd)));
        for c in [ValveCommand::Hold, ValveCommand::Raise, ValveCommand::Lower] {
            assert_eq!(ValveCommand::parse(c.as_str()), Some(c));
        }
    }
}
