//! The default face layout: three classic 8-byte frames per support
//! controller node.
//!
//! | id          | bytes 0-1 | bytes 2-3 | bytes 4-5 | bytes 6-7 |
//! |-------------|-----------|-----------|-----------|-----------|
//! | 0x180 + n   | FL length (u32 LE, um) || FR length (u32 LE, um) ||
//! | 0x280 + n   | RL length (u32 LE, um) || RR length (u32 LE, um) ||
//! | 0x380 + n   | FL pressure | FR pressure | RL pressure | RR pressure |
//!
//! Outgoing, toward node n: `0x480 + n`, DLC 2, the valve command of the front
//! (byte 0) and rear (byte 1) column groups: 0 hold, 1 raise, 2 lower
//! ([`VALVE_COMMAND_ID_BASE`]); sent by `shieldpose control`, decoded by the twin.
//!
//! Pressures are u16 little-endian in 0.01 MPa. `n` is the node number,
//! 1..=255, and also the support id. The same layout ships as
//! `config/examples/face.toml` and `config/examples/shieldpose.dbc`
//! (messages `SCnnn_LengthsFront`, `SCnnn_LengthsRear`, `SCnnn_Pressures`,
//! signals `ColumnLength_FL` ... `ColumnPressure_RR`, transmitter `SCnnn`);
//! the constants below cite those DBC definitions, and tests check that all
//! three descriptions decode alike.

use crate::Error;
use crate::decode::{ByteOrder, FrameMap, FrameMapBuilder, FrameSpec, SignalLayout, SignalSpec, ValueType};
use crate::frame::CanId;
use crate::signal::{Column, Quantity, SignalKey, SupportId, Unit};

/// First support controller node number.
pub const FIRST_NODE: u8 = 1;
/// Last support controller node number (node ids are one byte, 0 reserved).
pub const LAST_NODE: u8 = 255;

/// DBC `BO_ 0x180+n SCnnn_LengthsFront: 8 SCnnn`: front-left and
/// front-right column lengths of node n.
pub const FRONT_LENGTHS_ID_BASE: u16 = 0x180;
/// DBC `BO_ 0x280+n SCnnn_LengthsRear: 8 SCnnn`: rear-left and rear-right
/// column lengths of node n.
pub const REAR_LENGTHS_ID_BASE: u16 = 0x280;
/// DBC `BO_ 0x380+n SCnnn_Pressures: 8 SCnnn`: the four column pressures
/// of node n.
pub const PRESSURES_ID_BASE: u16 = 0x380;
/// Valve command frame `0x480+n` (DBC-style name `SCnnn_ValveCommand: 2 Control`), sent *to*
/// support controller n by `shieldpose control`: byte 0 the front group's command, byte 1 the
/// rear group's ([`VALVE_HOLD`], [`VALVE_RAISE`], [`VALVE_LOWER`]). Not part of the decoded
/// input map: the daemon never receives it as a measurement.
pub const VALVE_COMMAND_ID_BASE: u16 = 0x480;
/// Data length of a valve command frame.
pub const VALVE_COMMAND_LENGTH: u8 = 2;
/// Valve command code: valves closed.
pub const VALVE_HOLD: u8 = 0;
/// Valve command code: raise the column group.
pub const VALVE_RAISE: u8 = 1;
/// Valve command code: lower the column group.
pub const VALVE_LOWER: u8 = 2;
/// Data length of every default-layout frame.
pub const FRAME_LENGTH: u8 = 8;

/// DBC `SG_ ColumnLength_xx : 0|32@1+ (0.001,0) [0|10000] "mm"`: length raw
/// values are micrometres, so one raw step is 0.001 mm.
pub const COLUMN_LENGTH_FACTOR_MM: f64 = 0.001;
/// Width of a column length signal (u32).
pub const COLUMN_LENGTH_BITS: u8 = 32;
/// Largest plausible column length. Far beyond any longwall column (the
/// tallest shields stand about 7 m), so only sensor fault codes such as
/// 0xFFFFFFFF fall above it.
pub const COLUMN_LENGTH_MAX_MM: f64 = 10_000.0;

/// DBC `SG_ ColumnPressure_xx : 0|16@1+ (0.01,0) [0|100] "MPa"`: one raw
/// step is 0.01 MPa.
pub const COLUMN_PRESSURE_FACTOR_MPA: f64 = 0.01;
/// Width of a column pressure signal (u16).
pub const COLUMN_PRESSURE_BITS: u8 = 16;
/// Largest plausible column pressure. Support hydraulics yield at about
/// 45-55 MPa; 100 MPa leaves head-room for pressure spikes while rejecting
/// fault codes such as 0xFFFF (655.35 MPa).
pub const COLUMN_PRESSURE_MAX_MPA: f64 = 100.0;

/// The id of frame `base + node`.
pub const fn node_frame_id(base: u16, node: SupportId) -> CanId {
    match CanId::standard(base + node.get() as u16) {
        Some(id) => id,
        // 0x380 + 255 = 0x47F is below 0x7FF for every base used here.
        None => panic!("default-layout id above 0x7FF"),
    }
}

/// Layout of a column length signal starting at `start_bit`.
pub const fn column_length_layout(start_bit: u16) -> SignalLayout {
    SignalLayout {
        start_bit,
        bit_length: COLUMN_LENGTH_BITS,
        byte_order: ByteOrder::LittleEndian,
        value_type: ValueType::Unsigned,
        factor: COLUMN_LENGTH_FACTOR_MM,
        offset: 0.0,
        min: 0.0,
        max: COLUMN_LENGTH_MAX_MM,
        unit: Unit::Millimetre,
    }
}

/// Layout of a column pressure signal starting at `start_bit`.
pub const fn column_pressure_layout(start_bit: u16) -> SignalLayout {
    SignalLayout {
        start_bit,
        bit_length: COLUMN_PRESSURE_BITS,
        byte_order: ByteOrder::LittleEndian,
        value_type: ValueType::Unsigned,
        factor: COLUMN_PRESSURE_FACTOR_MPA,
        offset: 0.0,
        min: 0.0,
        max: COLUMN_PRESSURE_MAX_MPA,
        unit: Unit::MegaPascal,
    }
}

/// Adds the default frames of every node in `nodes` to `builder`.
pub fn add_default_nodes(
    builder: &mut FrameMapBuilder,
    nodes: impl IntoIterator<Item = SupportId>,
) -> Result<(), Error> {
    for support in nodes {
        let frame = |base| FrameSpec { id: node_frame_id(base, support), fd: false, length: FRAME_LENGTH };
        let signal = |quantity, layout| SignalSpec { key: SignalKey { support, quantity }, layout };
        let front = frame(FRONT_LENGTHS_ID_BASE);
        let rear = frame(REAR_LENGTHS_ID_BASE);
        let pressures = frame(PRESSURES_ID_BASE);
        for spec in [front, rear, pressures] {
            builder.frame(spec)?;
        }
        let lengths = [
            (front.id, Column::FrontLeft, 0),
            (front.id, Column::FrontRight, 32),
            (rear.id, Column::RearLeft, 0),
            (rear.id, Column::RearRight, 32),
        ];
        for (id, column, start_bit) in lengths {
            builder.signal(id, signal(Quantity::ColumnLength(column), column_length_layout(start_bit)))?;
        }
        for column in Column::ALL {
            // FL FR RL RR at bytes 0, 2, 4, 6; `index()` is below 4.
            let start_bit = 16 * column.index() as u16;
            builder
                .signal(pressures.id, signal(Quantity::ColumnPressure(column), column_pressure_layout(start_bit)))?;
        }
    }
    Ok(())
}

/// Every node number of the default layout as a support id.
pub fn all_nodes() -> impl Iterator<Item = SupportId> {
    (FIRST_NODE..=LAST_NODE).filter_map(SupportId::new)
}

/// The default layout for all 255 nodes (765 frames, 2040 signals).
pub fn default_map() -> FrameMap {
    let mut builder = FrameMapBuilder::new();
    // The definitions above are valid and distinct for every node (the test
    // `default_map_has_every_node` builds it), so neither step can fail.
    add_default_nodes(&mut builder, all_nodes()).expect("the default layout is valid");
    builder.build().expect("the default layout has no duplicates")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decode::SignalBuffer;
    use crate::frame::CanFrame;

    #[test]
    fn default_map_has_every_node() {
        let map = default_map();
        assert_eq!(map.frame_count(), 765);
        assert_eq!(map.signal_count(), 255 * 8);
        assert_eq!(map.supports().len(), 255);
        let last = SupportId::new(255).unwrap();
        assert_eq!(node_frame_id(PRESSURES_ID_BASE, last).number(), 0x47F);
        assert_eq!(map.quantities_of(last).len(), 8);
    }

    #[test]
    fn decodes_literal_default_frames() {
        let map = default_map();
        let mut out = SignalBuffer::new();
        let id = CanId::standard(0x281 + 41).unwrap();
        // RL 1 234 567 um, RR 0xFFFFFFFF (fault code).
        let frame = CanFrame::classic(id, &[0x87, 0xD6, 0x12, 0x00, 0xFF, 0xFF, 0xFF, 0xFF]).unwrap();
        let decoded = map.decode(&frame, &mut out).unwrap();
        assert_eq!(decoded.signals.len(), 2);
        let rear_left = decoded.signals[0];
        assert_eq!(rear_left.key.support.get(), 42);
        assert_eq!(rear_left.key.quantity, Quantity::ColumnLength(Column::RearLeft));
        assert_eq!(rear_left.value(), Some(1_234_567.0 * 0.001));
        assert_eq!(decoded.signals[1].value(), None);
        assert_eq!(decoded.out_of_range, 1);

        // Pressures 31.20, 31.25, 0.00, 100.00 MPa.
        let id = CanId::standard(0x380 + 7).unwrap();
        let frame = CanFrame::classic(id, &[0x30, 0x0C, 0x35, 0x0C, 0x00, 0x00, 0x10, 0x27]).unwrap();
        let decoded = map.decode(&frame, &mut out).unwrap();
        let values: Vec<_> = decoded.signals.iter().map(|s| s.value()).collect();
        assert_eq!(values, [Some(3120.0 * 0.01), Some(3125.0 * 0.01), Some(0.0), Some(10000.0 * 0.01)]);
        assert!(decoded.signals.iter().all(|s| s.unit == Unit::MegaPascal));
    }
}
