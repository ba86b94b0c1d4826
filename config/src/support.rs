//! The support's geometry file (`paper-support.toml`): serde structures, the conversion into the
//! kinematics parameters, and the validation that names the offending key.

use crate::ConfigError;
use serde::Deserialize;
use shieldpose_kinematics::{ColumnSpec, Geometry, GeometryError, GeometryParams, MassParams, SolverParams, Vec2};
use std::path::Path;

/// The shipped description of the paper's support; also the built-in default.
pub const PAPER_SUPPORT_TOML: &str = include_str!("../examples/paper-support.toml");

/// A loaded and validated support configuration.
#[derive(Debug, Clone, Copy)]
pub struct SupportConfig {
    /// The validated geometry, ready for the solvers.
    pub geometry: Geometry,
    /// Sensor settings.
    pub sensors: SensorConfig,
    /// Rated working resistance of the support (kN), for alarms and the twin.
    pub rated_resistance_kn: f64,
}

/// Column length sensor settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorConfig {
    /// One standard deviation of a column-group length measurement (mm).
    pub length_sigma_mm: f64,
}

impl SupportConfig {
    /// The paper's support (the embedded `paper-support.toml`).
    pub fn paper() -> Self {
        // The embedded file is tested to load; failing here is a build defect, not a user error.
        Self::from_toml_str(PAPER_SUPPORT_TOML, "built-in paper-support.toml").expect("the built-in support loads")
    }

    /// Loads and validates a support file.
    ///
    /// # Errors
    /// [`ConfigError`] with the file's path, the key and the reason.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: path.into(), source })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// `load(path)` when a path is given, else [`SupportConfig::paper`].
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, ConfigError> {
        path.map_or_else(|| Ok(Self::paper()), Self::load)
    }

    /// Parses and validates TOML text; `origin` names it in error messages.
    ///
    /// # Errors
    /// As [`SupportConfig::load`].
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let raw: RawSupport =
            toml::from_str(text).map_err(|e| ConfigError::Parse { origin: origin.into(), message: e.to_string() })?;
        raw.into_config(origin)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSupport {
    base: RawBase,
    links: RawLinks,
    shield: RawShield,
    canopy: RawCanopy,
    columns: RawColumns,
    #[serde(default)]
    assembly: RawAssembly,
    #[serde(default)]
    solver: RawSolver,
    #[serde(default)]
    sensors: RawSensors,
    #[serde(default)]
    statics: RawStatics,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBase {
    front_column_socket: RawPoint,
    rear_column_socket: RawPoint,
    rear_link_pin: RawPoint,
    front_link_pin: RawPoint,
}

/// A pin position: absolute, or relative to another base pin by an offset or a length along a
/// direction.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPoint {
    at_mm: Option<[f64; 2]>,
    from: Option<String>,
    offset_mm: Option<[f64; 2]>,
    length_mm: Option<f64>,
    direction: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLinks {
    rear_mm: f64,
    front_mm: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawShield {
    cd_mm: f64,
    ce_mm: f64,
    offset_rad: f64,
    mass_kg: Option<f64>,
    cg_mm: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCanopy {
    eg_mm: f64,
    fg_mm: f64,
    offset_rad: f64,
    tip_along_mm: f64,
    tip_up_mm: f64,
    mass_kg: Option<f64>,
    cg_mm: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawColumns {
    bore_mm: f64,
    rod_mm: f64,
    stroke_mm: f64,
    dead_length_mm: f64,
    min_length_mm: Option<f64>,
    max_length_mm: Option<f64>,
    per_group: u32,
    bulk_modulus_mpa: f64,
    rated_resistance_kn: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAssembly {
    link_side: i8,
    shield_branch: i8,
    canopy_branch: i8,
}

impl Default for RawAssembly {
    fn default() -> Self {
        RawAssembly { link_side: 1, shield_branch: -1, canopy_branch: -1 }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawSolver {
    tolerance_mm: f64,
    max_iterations: u32,
    toggle_min_sine: f64,
    max_pitch_deg: f64,
}

impl Default for RawSolver {
    fn default() -> Self {
        let d = SolverParams::default();
        RawSolver {
            tolerance_mm: d.tolerance_mm,
            max_iterations: d.max_iterations,
            toggle_min_sine: d.toggle_min_sine,
            max_pitch_deg: d.max_pitch_deg,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawSensors {
    length_sigma_mm: f64,
}

impl Default for RawSensors {
    fn default() -> Self {
        RawSensors { length_sigma_mm: 0.1 }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawStatics {
    gravity_mps2: f64,
}

impl Default for RawStatics {
    fn default() -> Self {
        RawStatics { gravity_mps2: 9.806_65 }
    }
}

/// The configuration key of a [`GeometryParams`] field named in a [`GeometryError`].
fn key_of(param: &str) -> String {
    let mapped = match param {
        "rear_link_mm" => "links.rear_mm",
        "front_link_mm" => "links.front_mm",
        "shield_cd_mm" => "shield.cd_mm",
        "shield_ce_mm" => "shield.ce_mm",
        "shield_offset_rad" => "shield.offset_rad",
        "canopy_eg_mm" => "canopy.eg_mm",
        "canopy_fg_mm" => "canopy.fg_mm",
        "canopy_offset_rad" => "canopy.offset_rad",
        "tip_along_mm" => "canopy.tip_along_mm",
        "tip_up_mm" => "canopy.tip_up_mm",
        "link_side" => "assembly.link_side",
        "shield_branch" => "assembly.shield_branch",
        "canopy_branch" => "assembly.canopy_branch",
        "masses.canopy_kg" => "canopy.mass_kg",
        "masses.canopy_cg_mm" => "canopy.cg_mm",
        "masses.shield_kg" => "shield.mass_kg",
        "masses.shield_cg_mm" => "shield.cg_mm",
        "masses.gravity_mps2" => "statics.gravity_mps2",
        "front_column_base.x" | "front_column_base.y" => "base.front_column_socket",
        "rear_column_base.x" | "rear_column_base.y" => "base.rear_column_socket",
        "rear_link_base.x" | "rear_link_base.y" => "base.rear_link_pin",
        "front_link_base.x" | "front_link_base.y" => "base.front_link_pin",
        other => other,
    };
    mapped.to_string()
}

fn geometry_error(origin: &str, e: GeometryError) -> ConfigError {
    let (key, reason) = match e {
        GeometryError::NotPositive { name, .. }
        | GeometryError::NotFinite { name, .. }
        | GeometryError::OutOfRange { name, .. }
        | GeometryError::BadBranch { name, .. } => (key_of(name), e.to_string()),
        GeometryError::FourBarNeverCloses => ("links".to_string(), e.to_string()),
        GeometryError::DoesNotAssemble { .. } => ("assembly".to_string(), e.to_string()),
        GeometryError::Inconsistent { .. } => ("base".to_string(), e.to_string()),
    };
    ConfigError::Invalid { origin: origin.into(), key, reason }
}

impl RawPoint {
    fn resolve(&self, key: &str, origin: &str, known: &[(&str, Vec2)]) -> Result<Vec2, ConfigError> {
        let invalid = |reason: String| ConfigError::Invalid { origin: origin.into(), key: key.into(), reason };
        let finite2 = |v: [f64; 2], what: &str| {
            if v.iter().all(|c| c.is_finite()) {
                Ok(Vec2::from(v))
            } else {
                Err(invalid(format!("{what} must be finite")))
            }
        };
        match (&self.at_mm, &self.from) {
            (Some(at), None) => {
                if self.offset_mm.is_some() || self.length_mm.is_some() || self.direction.is_some() {
                    return Err(invalid(
                        "`at_mm` is absolute: give no offset_mm, length_mm or direction with it".into(),
                    ));
                }
                finite2(*at, "at_mm")
            }
            (None, Some(from)) => {
                let base = known.iter().find(|(n, _)| *n == from.as_str()).map(|(_, p)| *p).ok_or_else(|| {
                    let names: Vec<&str> = known.iter().map(|(n, _)| *n).collect();
                    invalid(format!("`from = \"{from}\"` must name one of {names:?}"))
                })?;
                let rel = match (self.offset_mm, self.length_mm, self.direction) {
                    (Some(off), None, None) => finite2(off, "offset_mm")?,
                    (None, Some(len), Some(dir)) => {
                        let d = finite2(dir, "direction")?;
                        if !(len.is_finite() && len > 0.0) {
                            return Err(invalid(format!("length_mm must be positive (got {len})")));
                        }
                        if d.norm() == 0.0 {
                            return Err(invalid("direction must be a non-zero vector".into()));
                        }
                        d.normalize() * len
                    }
                    _ => return Err(invalid("give either offset_mm, or length_mm with direction".into())),
                };
                Ok(base + rel)
            }
            _ => Err(invalid("give either at_mm = [x, y], or from = \"PIN\" with an offset".into())),
        }
    }
}

impl RawSupport {
    fn into_config(self, origin: &str) -> Result<SupportConfig, ConfigError> {
        let b = &self.base;
        let i = b.front_column_socket.resolve("base.front_column_socket", origin, &[])?;
        let h = b.rear_column_socket.resolve("base.rear_column_socket", origin, &[("I", i)])?;
        let a = b.rear_link_pin.resolve("base.rear_link_pin", origin, &[("I", i), ("H", h)])?;
        let bb = b.front_link_pin.resolve("base.front_link_pin", origin, &[("I", i), ("H", h), ("A", a)])?;
        let defaults = MassParams::paper_defaults();
        let c = &self.columns;
        let sign = |key: &str, v: i8| -> Result<f64, ConfigError> {
            match v {
                1 | -1 => Ok(f64::from(v)),
                _ => Err(ConfigError::Invalid {
                    origin: origin.into(),
                    key: format!("assembly.{key}"),
                    reason: format!("must be 1 or -1 (got {v})"),
                }),
            }
        };
        if !(c.rated_resistance_kn.is_finite() && c.rated_resistance_kn > 0.0) {
            return Err(ConfigError::Invalid {
                origin: origin.into(),
                key: "columns.rated_resistance_kn".into(),
                reason: format!("must be positive (got {})", c.rated_resistance_kn),
            });
        }
        if !(self.sensors.length_sigma_mm.is_finite() && self.sensors.length_sigma_mm >= 0.0) {
            return Err(ConfigError::Invalid {
                origin: origin.into(),
                key: "sensors.length_sigma_mm".into(),
                reason: format!("must be zero or positive (got {})", self.sensors.length_sigma_mm),
            });
        }
        let params = GeometryParams {
            front_column_base: [i.x, i.y],
            rear_column_base: [h.x, h.y],
            rear_link_base: [a.x, a.y],
            front_link_base: [bb.x, bb.y],
            rear_link_mm: self.links.rear_mm,
            front_link_mm: self.links.front_mm,
            shield_cd_mm: self.shield.cd_mm,
            shield_ce_mm: self.shield.ce_mm,
            shield_offset_rad: self.shield.offset_rad,
            canopy_eg_mm: self.canopy.eg_mm,
            canopy_fg_mm: self.canopy.fg_mm,
            canopy_offset_rad: self.canopy.offset_rad,
            tip_along_mm: self.canopy.tip_along_mm,
            tip_up_mm: self.canopy.tip_up_mm,
            link_side: sign("link_side", self.assembly.link_side)?,
            shield_branch: sign("shield_branch", self.assembly.shield_branch)?,
            canopy_branch: sign("canopy_branch", self.assembly.canopy_branch)?,
            columns: ColumnSpec {
                bore_mm: c.bore_mm,
                rod_mm: c.rod_mm,
                stroke_mm: c.stroke_mm,
                dead_length_mm: c.dead_length_mm,
                min_length_mm: c.min_length_mm.unwrap_or(c.dead_length_mm),
                max_length_mm: c.max_length_mm.unwrap_or(c.dead_length_mm + c.stroke_mm),
                per_group: c.per_group,
                bulk_modulus_mpa: c.bulk_modulus_mpa,
            },
            masses: MassParams {
                canopy_kg: self.canopy.mass_kg.unwrap_or(defaults.canopy_kg),
                canopy_cg_mm: self.canopy.cg_mm.unwrap_or(defaults.canopy_cg_mm),
                shield_kg: self.shield.mass_kg.unwrap_or(defaults.shield_kg),
                shield_cg_mm: self.shield.cg_mm.unwrap_or(defaults.shield_cg_mm),
                gravity_mps2: self.statics.gravity_mps2,
            },
            solver: SolverParams {
                tolerance_mm: self.solver.tolerance_mm,
                max_iterations: self.solver.max_iterations,
                toggle_min_sine: self.solver.toggle_min_sine,
                max_pitch_deg: self.solver.max_pitch_deg,
            },
        };
        let geometry = Geometry::new(params).map_err(|e| geometry_error(origin, e))?;
        Ok(SupportConfig {
            geometry,
            sensors: SensorConfig { length_sigma_mm: self.sensors.length_sigma_mm },
            rated_resistance_kn: c.rated_resistance_kn,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped file is exactly the kinematics crate's paper geometry.
    #[test]
    fn shipped_file_is_the_paper() {
        let cfg = SupportConfig::paper();
        let want = GeometryParams::paper();
        let got = cfg.geometry.params();
        for (x, y) in [
            (got.rear_link_base, want.rear_link_base),
            (got.front_link_base, want.front_link_base),
            (got.rear_column_base, want.rear_column_base),
            (got.front_column_base, want.front_column_base),
        ] {
            assert!((x[0] - y[0]).abs() < 1e-12 && (x[1] - y[1]).abs() < 1e-12, "{x:?} vs {y:?}");
        }
        assert_eq!(got.columns, want.columns);
        assert_eq!(got.masses, want.masses);
        assert_eq!(got.solver, want.solver);
        assert_eq!(cfg.rated_resistance_kn, 5200.0);
    }

    fn with(replace: &str, by: &str) -> Result<SupportConfig, ConfigError> {
        assert!(PAPER_SUPPORT_TOML.contains(replace), "test edits a line that exists: {replace}");
        SupportConfig::from_toml_str(&PAPER_SUPPORT_TOML.replacen(replace, by, 1), "test.toml")
    }

    #[test]
    fn errors_name_file_key_and_reason() {
        let e = with("rear_mm = 990.0", "rear_mm = -990.0").unwrap_err().to_string();
        assert!(e.contains("test.toml") && e.contains("links.rear_mm") && e.contains("positive"), "{e}");
        let e = with("rear_mm = 990.0", "rear_mmm = 990.0").unwrap_err().to_string();
        assert!(e.contains("test.toml") && e.contains("rear_mmm"), "{e}");
        let e = with("canopy_branch = -1", "canopy_branch = 2").unwrap_err().to_string();
        assert!(e.contains("assembly.canopy_branch"), "{e}");
        let e = with("rod_mm = 210.0", "rod_mm = 240.0").unwrap_err().to_string();
        assert!(e.contains("columns.rod_mm") && e.contains("bore"), "{e}");
        let e = with("from = \"A\"", "from = \"Q\"").unwrap_err().to_string();
        assert!(e.contains("base.front_link_pin") && e.contains("\"Q\""), "{e}");
        let e = with("front_mm = 1125.0", "front_mm = 100.0").unwrap_err().to_string();
        assert!(e.contains("four-bar") || e.contains("assemble"), "{e}");
        let e = with("bore_mm = 230.0", "bore_mm = \"wide\"").unwrap_err().to_string();
        assert!(e.contains("bore_mm"), "{e}");
        let e = SupportConfig::load(Path::new("/nonexistent/support.toml")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/support.toml") && e.contains("cannot read"), "{e}");
    }

    #[test]
    fn offsets_and_defaults() {
        let cfg = with(
            "rear_column_socket = { from = \"I\", length_mm = 850.0, direction = [1.0, 0.0] }",
            "rear_column_socket = { from = \"I\", offset_mm = [850.0, 0.0] }",
        )
        .unwrap();
        assert_eq!(cfg.geometry.params().rear_column_base, [850.0, 175.0]);
        let no_solver = PAPER_SUPPORT_TOML.split("[solver]").next().unwrap();
        let cfg = SupportConfig::from_toml_str(no_solver, "x").unwrap();
        assert_eq!(cfg.geometry.params().solver, SolverParams::default());
    }
}
