//! The column hydraulic cylinders: areas, group force from pressure, and the oil-column stiffness
//! of Eq. (17)-(18) with the compression it implies.

use crate::GeometryError;

/// One column hydraulic cylinder and how many of them form a group (front or rear), Table 5.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnSpec {
    /// Cylinder bore (mm): 230.
    pub bore_mm: f64,
    /// Piston rod diameter (mm): 210.
    pub rod_mm: f64,
    /// Effective stroke L (mm): 1071.
    pub stroke_mm: f64,
    /// Column length minus rodless-chamber oil height, L0 - L1 (mm): 1193 (Eq. 18).
    pub dead_length_mm: f64,
    /// Shortest column length the cylinder allows (mm); by default the dead length (L1 = 0).
    pub min_length_mm: f64,
    /// Longest column length the cylinder allows (mm); by default dead length + stroke.
    pub max_length_mm: f64,
    /// Columns per group (front pair, rear pair): 2.
    pub per_group: u32,
    /// Effective bulk modulus of the emulsion beta_e (MPa): 1820 for a 5 % emulsion.
    pub bulk_modulus_mpa: f64,
}

impl ColumnSpec {
    /// The paper's column (Sec. 6.1, Table 5).
    pub fn paper() -> Self {
        ColumnSpec {
            bore_mm: 230.0,
            rod_mm: 210.0,
            stroke_mm: 1071.0,
            dead_length_mm: 1193.0,
            min_length_mm: 1193.0,
            max_length_mm: 1193.0 + 1071.0,
            per_group: 2,
            bulk_modulus_mpa: 1820.0,
        }
    }

    /// Rodless-chamber piston area A1 = pi/4 bore^2 (mm^2); 41547.5628 for the paper's column.
    pub fn a1_mm2(&self) -> f64 {
        core::f64::consts::FRAC_PI_4 * self.bore_mm * self.bore_mm
    }

    /// Rod-side annulus area A2 = pi/4 (bore^2 - rod^2) (mm^2); 6911.5038 for the paper's column.
    pub fn a2_mm2(&self) -> f64 {
        core::f64::consts::FRAC_PI_4 * (self.bore_mm * self.bore_mm - self.rod_mm * self.rod_mm)
    }

    /// Axial force of a column group, F = n * p * A1 (N), from the rodless-chamber pressure (MPa).
    pub fn group_force_n(&self, pressure_mpa: f64) -> f64 {
        f64::from(self.per_group) * pressure_mpa * self.a1_mm2()
    }

    /// Rodless-chamber pressure (MPa) that makes a group carry `force_n` (inverse of
    /// [`ColumnSpec::group_force_n`]).
    pub fn group_pressure_mpa(&self, force_n: f64) -> f64 {
        force_n / (f64::from(self.per_group) * self.a1_mm2())
    }

    /// Whether a column length lies within the cylinder's stroke.
    pub fn in_stroke(&self, length_mm: f64) -> bool {
        length_mm >= self.min_length_mm && length_mm <= self.max_length_mm
    }

    /// Rodless-chamber oil height L1 = L0 - dead length (Eq. 18), mm.
    pub fn oil_height_mm(&self, length_mm: f64) -> f64 {
        length_mm - self.dead_length_mm
    }

    /// Stiffness of one column at length L0 (N/mm), Eq. (17):
    /// k = beta_e A1 / L1 + beta_e A2 / (L - L1), L1 from Eq. (18).
    ///
    /// `None` outside 0 < L1 < L, where an oil column of zero height makes Eq. (17) infinite.
    /// For L0 = 2119.2297 mm this gives 168528.04 N/mm (the paper prints 168528.1897 with a
    /// misprinted L1, see REFERENCE.md).
    pub fn stiffness_n_per_mm(&self, length_mm: f64) -> Option<f64> {
        let l1 = self.oil_height_mm(length_mm);
        if !(l1 > 0.0 && l1 < self.stroke_mm) {
            return None;
        }
        let b = self.bulk_modulus_mpa;
        Some(b * self.a1_mm2() / l1 + b * self.a2_mm2() / (self.stroke_mm - l1))
    }

    /// Shortening of a column group under its axial force (mm): dS = F / (n k(L0)).
    ///
    /// `None` where the stiffness is undefined (see [`ColumnSpec::stiffness_n_per_mm`]).
    pub fn group_compression_mm(&self, force_n: f64, length_mm: f64) -> Option<f64> {
        self.stiffness_n_per_mm(length_mm).map(|k| force_n / (f64::from(self.per_group) * k))
    }

    pub(crate) fn validate(&self) -> Result<(), GeometryError> {
        if !(self.rod_mm > 0.0 && self.rod_mm < self.bore_mm) {
            return Err(GeometryError::OutOfRange {
                name: "columns.rod_mm",
                value: self.rod_mm,
                why: "must be positive and smaller than columns.bore_mm",
            });
        }
        if !(self.dead_length_mm.is_finite() && self.dead_length_mm > 0.0) {
            return Err(GeometryError::NotPositive { name: "columns.dead_length_mm", value: self.dead_length_mm });
        }
        if self.per_group == 0 {
            return Err(GeometryError::OutOfRange { name: "columns.per_group", value: 0.0, why: "must be at least 1" });
        }
        let lo = self.dead_length_mm;
        let hi = self.dead_length_mm + self.stroke_mm;
        if !(self.min_length_mm.is_finite() && self.min_length_mm >= lo && self.min_length_mm < hi) {
            return Err(GeometryError::OutOfRange {
                name: "columns.min_length_mm",
                value: self.min_length_mm,
                why: "must lie within [dead_length_mm, dead_length_mm + stroke_mm)",
            });
        }
        if !(self.max_length_mm.is_finite() && self.max_length_mm > self.min_length_mm && self.max_length_mm <= hi) {
            return Err(GeometryError::OutOfRange {
                name: "columns.max_length_mm",
                value: self.max_length_mm,
                why: "must lie within (min_length_mm, dead_length_mm + stroke_mm]",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// REFERENCE.md: A1 = 41547.5628, A2 = 6911.5038 mm^2.
    #[test]
    fn areas_match_reference() {
        let c = ColumnSpec::paper();
        assert!((c.a1_mm2() - 41547.5628).abs() < 1e-4);
        assert!((c.a2_mm2() - 6911.5038).abs() < 1e-4);
    }

    /// REFERENCE.md: k(2119.2297) = 168528.04 N/mm, k(2112.7186) = 165366.33 N/mm, within 0.01.
    #[test]
    fn stiffness_matches_reference() {
        let c = ColumnSpec::paper();
        let k1 = c.stiffness_n_per_mm(2119.2297).unwrap();
        let k2 = c.stiffness_n_per_mm(2112.7186).unwrap();
        assert!((k1 - 168528.04).abs() < 0.01, "k1 = {k1}");
        assert!((k2 - 165366.33).abs() < 0.01, "k2 = {k2}");
    }

    /// REFERENCE.md: 5200 kN on four columns is about 31.3 MPa and compresses each column ~8 mm.
    #[test]
    fn rated_load_compression() {
        let c = ColumnSpec::paper();
        let p = 5_200_000.0 / (4.0 * c.a1_mm2());
        assert!((p - 31.3).abs() < 0.05, "p = {p}");
        let ds = c.group_compression_mm(c.group_force_n(p), 2119.2297).unwrap();
        assert!((7.0..9.0).contains(&ds), "dS = {ds}");
    }

    #[test]
    fn stiffness_undefined_at_stroke_ends() {
        let c = ColumnSpec::paper();
        assert!(c.stiffness_n_per_mm(1193.0).is_none());
        assert!(c.stiffness_n_per_mm(1193.0 + 1071.0).is_none());
        assert!(c.stiffness_n_per_mm(f64::NAN).is_none());
    }
}
