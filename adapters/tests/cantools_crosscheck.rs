//! The decoder against cantools: every frame in `data/crosscheck_frames.tsv`
//! was encoded by cantools from a DBC file and decoded by cantools again
//! (see `data/cantools_crosscheck.py`, which regenerates the file and runs
//! this test). Here the same frames go through shieldpose's frame maps,
//! built from the DBC files with `can-dbc` and, for the default layout, in
//! code; values must agree bit for bit, out-of-range flags must agree, and
//! re-encoding cantools' values must give cantools' bytes.

use std::collections::HashMap;
use std::path::PathBuf;

use shieldpose_adapters::candump::parse_line;
use shieldpose_adapters::layout::default_map;
use shieldpose_adapters::{
    Column, DbcBinding, FrameMap, FrameMapBuilder, Quantity, Reading, SignalBuffer, SignalKey, SupportId,
};

/// Signal names of crosscheck.dbc, bound as custom quantities by index.
const CROSSCHECK_SIGNALS: [&str; 9] = [
    "X_IntelOdd",
    "X_IntelSigned",
    "X_MotoSigned",
    "X_Flag",
    "X_Float",
    "X_MotoU24",
    "X_Double",
    "X_FdMoto",
    "X_FdTail",
];

fn manifest_path(relative: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(relative)
}

fn read(relative: &str) -> String {
    let path = manifest_path(relative);
    std::fs::read_to_string(&path).unwrap_or_else(|error| panic!("{}: {error}", path.display()))
}

fn dbc_map(relative: &str, binding: &DbcBinding) -> FrameMap {
    let mut builder = FrameMapBuilder::new();
    builder.add_dbc(&read(relative), binding).unwrap_or_else(|error| panic!("{relative}: {error}"));
    builder.build().expect("the DBC defines each measurement once")
}

/// The quantity a DBC signal name stands for in each fixture DBC.
fn quantity_of(dbc: &str, name: &str) -> Quantity {
    if dbc == "crosscheck" {
        let index = CROSSCHECK_SIGNALS
            .iter()
            .position(|known| *known == name)
            .unwrap_or_else(|| panic!("unknown cross-check signal {name}"));
        return Quantity::Custom(u16::try_from(index).unwrap());
    }
    let (kind, column) = name.split_once('_').expect("Quantity_Column");
    let column = match column {
        "FL" => Column::FrontLeft,
        "FR" => Column::FrontRight,
        "RL" => Column::RearLeft,
        "RR" => Column::RearRight,
        other => panic!("unknown column {other}"),
    };
    match kind {
        "ColumnLength" => Quantity::ColumnLength(column),
        "ColumnPressure" => Quantity::ColumnPressure(column),
        other => panic!("unknown quantity {other}"),
    }
}

struct Expected {
    key: SignalKey,
    physical: f64,
    out_of_range: bool,
}

#[test]
fn decoder_agrees_with_cantools() {
    let mut crosscheck_binding = DbcBinding::new();
    for (index, name) in CROSSCHECK_SIGNALS.iter().enumerate() {
        crosscheck_binding.add_rule(name, Quantity::Custom(u16::try_from(index).unwrap())).unwrap();
    }
    let mut maps: HashMap<&str, Vec<(&str, FrameMap)>> = HashMap::new();
    maps.insert(
        "shieldpose",
        vec![
            ("default layout in code", default_map()),
            (
                "shieldpose.dbc via can-dbc",
                dbc_map("../config/examples/shieldpose.dbc", &DbcBinding::shieldpose_default()),
            ),
        ],
    );
    maps.insert(
        "crosscheck",
        vec![("crosscheck.dbc via can-dbc", dbc_map("tests/data/crosscheck.dbc", &crosscheck_binding))],
    );
    assert_eq!(maps["shieldpose"][1].1.frame_count(), 765);

    let fixture = read("tests/data/crosscheck_frames.tsv");
    let mut out = SignalBuffer::new();
    let (mut cases, mut values, mut rejected, mut encoded) = (0, 0, 0, 0);
    for (line_number, case) in fixture.lines().enumerate() {
        let context = format!("crosscheck_frames.tsv line {}", line_number + 1);
        let mut columns = case.split('\t');
        let (Some(dbc), Some(log_line), Some(message), Some(fields), None) =
            (columns.next(), columns.next(), columns.next(), columns.next(), columns.next())
        else {
            panic!("{context}: expected four tab-separated columns");
        };
        let record = parse_line(log_line.as_bytes()).unwrap_or_else(|kind| panic!("{context}: candump line: {kind}"));
        // Messages are named SCnnn_...: the support is the transmitter's number.
        let support = SupportId::new(message[2..5].parse().expect("SCnnn")).expect("non-zero");
        let expected: Vec<Expected> = fields
            .split(';')
            .map(|field| {
                let (name, rest) = field.split_once('=').expect("name=value:flag");
                let (physical, flag) = rest.rsplit_once(':').expect("value:flag");
                Expected {
                    key: SignalKey { support, quantity: quantity_of(dbc, name) },
                    // Python's repr ("nan", "inf", "-1e-30") parses exactly.
                    physical: physical.parse().expect("a float"),
                    out_of_range: flag == "out",
                }
            })
            .collect();

        for (map_name, map) in &maps[dbc] {
            let decoded = map
                .decode(&record.frame, &mut out)
                .unwrap_or_else(|kind| panic!("{context} ({map_name}): rejected: {kind}"));
            assert_eq!(decoded.signals.len(), expected.len(), "{context} ({map_name})");
            for want in &expected {
                let got = decoded
                    .signals
                    .iter()
                    .find(|signal| signal.key == want.key)
                    .unwrap_or_else(|| panic!("{context} ({map_name}): no {}", want.key));
                match (got.reading, want.out_of_range) {
                    (Reading::Value(value), false) => {
                        assert_eq!(
                            value.to_bits(),
                            want.physical.to_bits(),
                            "{context} ({map_name}) {}: {value} vs cantools {}",
                            want.key,
                            want.physical
                        );
                        values += 1;
                    }
                    (Reading::OutOfRange { physical }, true) => {
                        let same = physical.to_bits() == want.physical.to_bits()
                            || (physical.is_nan() && want.physical.is_nan());
                        assert!(same, "{context} ({map_name}) {}: {physical}", want.key);
                        rejected += 1;
                    }
                    (reading, out) => panic!(
                        "{context} ({map_name}) {}: got {reading:?}, cantools says out of range: {out}",
                        want.key
                    ),
                }
            }

            // Encoding cantools' physical values must give cantools' bytes
            // (NaN payloads are not compared).
            if expected.iter().all(|want| !want.physical.is_nan()) {
                let frame = map
                    .encode_frame(record.frame.id(), |key| {
                        expected.iter().find(|want| want.key == key).map(|want| want.physical)
                    })
                    .unwrap_or_else(|error| panic!("{context} ({map_name}): encode: {error}"));
                assert_eq!(frame, record.frame, "{context} ({map_name}): re-encoded bytes");
                encoded += 1;
            }
        }
        cases += 1;
    }
    assert!(cases >= 400, "the fixture has {cases} cases");
    assert!(values > 500 && rejected > 200, "{values} good, {rejected} out of range");
    assert!(encoded > 600, "{encoded} frames re-encoded");
}
