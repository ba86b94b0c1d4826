//! Digital-twin scenario files (`config/examples/twin-*.toml`) for `shieldpose twin`: parsed
//! into a validated [`shieldpose_sim::Scenario`].
//!
//! ```toml
//! [twin]            # supports = 3, first_node = 1, duration_s, frame_period_s, max_step_s,
//!                   # seed, start_time_s (unix time of t = 0)
//! [effects]         # compression / clearance / elastic = true|false
//! [effects.pins]    # diametral clearances a_mm .. e_mm, smoothing_n (default: Table 4)
//! [effects.sections]  # youngs_modulus_mpa, *_area_mm2, *_inertia_mm4 (default: steel)
//! [hydraulics]      # raise_rate_mm_s, lower_rate_mm_s, setting_pressure_mpa, yield_pressure_mpa
//! [initial]         # front_mm, rear_mm: initial flow lengths
//! [roof]            # height_mm (absent: no roof), step_per_support_mm, stiffness_n_per_mm,
//!                   # contact_length_mm
//! [sensors]         # length_noise_mm, pressure_noise_mpa, drop_probability, left_right_mm
//! [truth]           # height_sigma_mm, pitch_sigma_deg (reference instrument noise)
//! [[stuck]]         # support, column = "fl"|"fr"|"rl"|"rr", from_s, length_mm?, pressure?
//! [[event]]         # t_s, support? (absent: all), front?/rear? = "raise"|"lower"|"hold",
//!                   # roof_rate_mm_s?, roof_height_mm?
//! ```

use std::path::Path;

use serde::Deserialize;
use shieldpose_adapters::{Column, SupportId};
use shieldpose_sim::{
    Action, ClearanceParams, Effects, ElasticParams, Event, Hydraulics, RoofSpec, Scenario, SensorSpec, StuckSensor,
    Target, ValveCommand,
};

use crate::ConfigError;

/// Loads and validates a scenario file.
///
/// # Errors
/// [`ConfigError`] with the file, the key and the reason.
pub fn load(path: &Path) -> Result<Scenario, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: path.into(), source })?;
    from_toml_str(&text, &path.display().to_string())
}

/// Parses and validates scenario TOML; `origin` names it in errors.
///
/// # Errors
/// As [`load`].
pub fn from_toml_str(text: &str, origin: &str) -> Result<Scenario, ConfigError> {
    let raw: RawScenario =
        toml::from_str(text).map_err(|e| ConfigError::Parse { origin: origin.into(), message: e.to_string() })?;
    raw.into_scenario(origin)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    twin: RawTwin,
    #[serde(default)]
    effects: RawEffects,
    #[serde(default)]
    hydraulics: RawHydraulics,
    initial: RawInitial,
    #[serde(default)]
    roof: RawRoof,
    #[serde(default)]
    sensors: RawSensors,
    #[serde(default)]
    truth: RawTruth,
    #[serde(default)]
    stuck: Vec<RawStuck>,
    #[serde(default)]
    event: Vec<RawEvent>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTwin {
    #[serde(default = "one")]
    supports: u8,
    #[serde(default = "one")]
    first_node: u8,
    duration_s: f64,
    #[serde(default = "default_period")]
    frame_period_s: f64,
    max_step_s: Option<f64>,
    #[serde(default)]
    seed: u64,
    #[serde(default = "default_start")]
    start_time_s: f64,
}

fn one() -> u8 {
    1
}
fn default_period() -> f64 {
    0.1
}
fn default_start() -> f64 {
    1_700_000_000.0
}
fn yes() -> bool {
    true
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEffects {
    #[serde(default = "yes")]
    compression: bool,
    #[serde(default = "yes")]
    clearance: bool,
    #[serde(default = "yes")]
    elastic: bool,
    pins: Option<RawPins>,
    sections: Option<RawSections>,
}

impl Default for RawEffects {
    fn default() -> Self {
        Self { compression: true, clearance: true, elastic: true, pins: None, sections: None }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPins {
    a_mm: Option<f64>,
    b_mm: Option<f64>,
    c_mm: Option<f64>,
    d_mm: Option<f64>,
    e_mm: Option<f64>,
    smoothing_n: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSections {
    youngs_modulus_mpa: Option<f64>,
    rear_link_area_mm2: Option<f64>,
    front_link_area_mm2: Option<f64>,
    shield_area_mm2: Option<f64>,
    shield_inertia_mm4: Option<f64>,
    canopy_inertia_mm4: Option<f64>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawHydraulics {
    raise_rate_mm_s: Option<f64>,
    lower_rate_mm_s: Option<f64>,
    setting_pressure_mpa: Option<f64>,
    yield_pressure_mpa: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    front_mm: f64,
    rear_mm: f64,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawRoof {
    height_mm: Option<f64>,
    step_per_support_mm: Option<f64>,
    stiffness_n_per_mm: Option<f64>,
    contact_length_mm: Option<f64>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSensors {
    #[serde(default)]
    length_noise_mm: f64,
    #[serde(default)]
    pressure_noise_mpa: f64,
    #[serde(default)]
    drop_probability: f64,
    #[serde(default)]
    left_right_mm: [f64; 2],
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawTruth {
    #[serde(default)]
    height_sigma_mm: f64,
    #[serde(default)]
    pitch_sigma_deg: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStuck {
    support: u8,
    column: String,
    from_s: f64,
    length_mm: Option<f64>,
    #[serde(default)]
    pressure: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEvent {
    t_s: f64,
    support: Option<u8>,
    front: Option<String>,
    rear: Option<String>,
    roof_rate_mm_s: Option<f64>,
    roof_height_mm: Option<f64>,
}

impl RawScenario {
    fn into_scenario(self, origin: &str) -> Result<Scenario, ConfigError> {
        let invalid =
            |key: &str, reason: String| ConfigError::Invalid { origin: origin.into(), key: key.into(), reason };
        let node = |key: &str, n: u8| SupportId::new(n).ok_or_else(|| invalid(key, "node 0 is reserved".into()));
        let mut sc = Scenario::new([self.initial.front_mm, self.initial.rear_mm]);
        sc.first_node = node("twin.first_node", self.twin.first_node)?;
        sc.supports = self.twin.supports;
        sc.duration_s = self.twin.duration_s;
        sc.frame_period_s = self.twin.frame_period_s;
        sc.max_step_s = self.twin.max_step_s.unwrap_or(self.twin.frame_period_s);
        sc.seed = self.twin.seed;
        if !(self.twin.start_time_s.is_finite() && (0.0..1.8e10).contains(&self.twin.start_time_s)) {
            return Err(invalid("twin.start_time_s", "must be a unix time in seconds".into()));
        }
        sc.start_time_ns = (self.twin.start_time_s * 1e9).round() as u64;

        let e = &self.effects;
        let mut pins = ClearanceParams::paper();
        if let Some(p) = &e.pins {
            pins.a_mm = p.a_mm.unwrap_or(pins.a_mm);
            pins.b_mm = p.b_mm.unwrap_or(pins.b_mm);
            pins.c_mm = p.c_mm.unwrap_or(pins.c_mm);
            pins.d_mm = p.d_mm.unwrap_or(pins.d_mm);
            pins.e_mm = p.e_mm.unwrap_or(pins.e_mm);
            pins.smoothing_n = p.smoothing_n.unwrap_or(pins.smoothing_n);
        }
        let mut sections = ElasticParams::steel();
        if let Some(s) = &e.sections {
            sections.youngs_modulus_mpa = s.youngs_modulus_mpa.unwrap_or(sections.youngs_modulus_mpa);
            sections.rear_link_area_mm2 = s.rear_link_area_mm2.unwrap_or(sections.rear_link_area_mm2);
            sections.front_link_area_mm2 = s.front_link_area_mm2.unwrap_or(sections.front_link_area_mm2);
            sections.shield_area_mm2 = s.shield_area_mm2.unwrap_or(sections.shield_area_mm2);
            sections.shield_inertia_mm4 = s.shield_inertia_mm4.unwrap_or(sections.shield_inertia_mm4);
            sections.canopy_inertia_mm4 = s.canopy_inertia_mm4.unwrap_or(sections.canopy_inertia_mm4);
        }
        sc.effects = Effects {
            compression: e.compression,
            clearance: e.clearance.then_some(pins),
            elastic: e.elastic.then_some(sections),
        };

        let d = Hydraulics::default();
        let h = &self.hydraulics;
        sc.hydraulics = Hydraulics {
            raise_rate_mm_s: h.raise_rate_mm_s.unwrap_or(d.raise_rate_mm_s),
            lower_rate_mm_s: h.lower_rate_mm_s.unwrap_or(d.lower_rate_mm_s),
            setting_pressure_mpa: h.setting_pressure_mpa.unwrap_or(d.setting_pressure_mpa),
            yield_pressure_mpa: h.yield_pressure_mpa.unwrap_or(d.yield_pressure_mpa),
        };
        let r = RoofSpec::default();
        sc.roof = RoofSpec {
            height_mm: self.roof.height_mm,
            step_per_support_mm: self.roof.step_per_support_mm.unwrap_or(r.step_per_support_mm),
            stiffness_n_per_mm: self.roof.stiffness_n_per_mm.unwrap_or(r.stiffness_n_per_mm),
            contact_length_mm: self.roof.contact_length_mm.unwrap_or(r.contact_length_mm),
        };
        sc.sensors = SensorSpec {
            length_noise_mm: self.sensors.length_noise_mm,
            pressure_noise_mpa: self.sensors.pressure_noise_mpa,
            drop_probability: self.sensors.drop_probability,
            left_right_mm: self.sensors.left_right_mm,
        };
        sc.truth_noise = [self.truth.height_sigma_mm, self.truth.pitch_sigma_deg];
        for s in &self.stuck {
            let column = match s.column.as_str() {
                "fl" => Column::FrontLeft,
                "fr" => Column::FrontRight,
                "rl" => Column::RearLeft,
                "rr" => Column::RearRight,
                other => return Err(invalid("stuck.column", format!("`{other}`: expected fl, fr, rl or rr"))),
            };
            sc.stuck.push(StuckSensor {
                support: node("stuck.support", s.support)?,
                column,
                from_s: s.from_s,
                length_mm: s.length_mm,
                pressure: s.pressure,
            });
        }
        let valve = |key: &str, v: &Option<String>| -> Result<Option<ValveCommand>, ConfigError> {
            v.as_deref()
                .map(|text| {
                    ValveCommand::parse(text)
                        .ok_or_else(|| invalid(key, format!("`{text}`: expected raise, lower or hold")))
                })
                .transpose()
        };
        for ev in &self.event {
            let target = match ev.support {
                Some(n) => Target::Support(node("event.support", n)?),
                None => Target::All,
            };
            let front = valve("event.front", &ev.front)?;
            let rear = valve("event.rear", &ev.rear)?;
            let mut actions = Vec::new();
            if front.is_some() || rear.is_some() {
                actions.push(Action::Valves { front, rear });
            }
            if let Some(mm_per_s) = ev.roof_rate_mm_s {
                actions.push(Action::RoofRate { mm_per_s });
            }
            if let Some(height_mm) = ev.roof_height_mm {
                actions.push(Action::RoofHeight { height_mm });
            }
            if actions.is_empty() {
                return Err(invalid(
                    "event",
                    format!(
                        "the event at t_s = {} does nothing: give front, rear, roof_rate_mm_s or roof_height_mm",
                        ev.t_s
                    ),
                ));
            }
            sc.events.extend(actions.into_iter().map(|action| Event { t_s: ev.t_s, target, action }));
        }
        sc.validate().map_err(|e| match e {
            shieldpose_sim::SimError::InvalidParameter { name, value, why } => invalid(name, format!("{value}: {why}")),
            other => invalid("twin", other.to_string()),
        })?;
        Ok(sc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLES: [(&str, &str); 6] = [
        ("twin-setting.toml", include_str!("../examples/twin-setting.toml")),
        ("twin-yield.toml", include_str!("../examples/twin-yield.toml")),
        ("twin-lowering.toml", include_str!("../examples/twin-lowering.toml")),
        ("twin-noise.toml", include_str!("../examples/twin-noise.toml")),
        ("twin-dropped.toml", include_str!("../examples/twin-dropped.toml")),
        ("twin-stuck.toml", include_str!("../examples/twin-stuck.toml")),
    ];

    #[test]
    fn shipped_examples_load() {
        for (name, text) in EXAMPLES {
            let sc = from_toml_str(text, name).unwrap_or_else(|e| panic!("{e}"));
            assert!(!sc.events.is_empty(), "{name}");
        }
    }

    #[test]
    fn errors_name_the_key() {
        let base = "[twin]\nduration_s = 1.0\n[initial]\nfront_mm = 2000.0\nrear_mm = 2000.0\n";
        assert!(from_toml_str(base, "t").is_ok());
        let bad_valve = format!("{base}[[event]]\nt_s = 0.0\nfront = \"up\"\n");
        let err = from_toml_str(&bad_valve, "t").unwrap_err().to_string();
        assert!(err.contains("event.front") && err.contains("up"), "{err}");
        let bad_column = format!("{base}[[stuck]]\nsupport = 1\ncolumn = \"xx\"\nfrom_s = 1.0\n");
        assert!(from_toml_str(&bad_column, "t").unwrap_err().to_string().contains("stuck.column"));
        let unknown = format!("{base}[roof]\nheigth_mm = 3.0\n");
        assert!(from_toml_str(&unknown, "t").unwrap_err().to_string().contains("heigth_mm"));
        let period = base.replace("duration_s = 1.0", "duration_s = 1.0\nframe_period_s = -1.0");
        assert!(from_toml_str(&period, "t").unwrap_err().to_string().contains("frame_period_s"));
        let other = format!("{base}[[event]]\nt_s = 0.0\nsupport = 9\nfront = \"raise\"\n");
        assert!(from_toml_str(&other, "t").unwrap_err().to_string().contains("events.support"));
    }
}
