//! `shieldpose statics`: forces of the rigid pose from column lengths and pressures.

use crate::output::SolveRecord;
use crate::{Common, Failure};
use anyhow::anyhow;
use serde::Serialize;
use shieldpose_config::SupportConfig;

/// Arguments of `shieldpose statics`.
#[derive(Debug, clap::Args)]
pub struct StaticsArgs {
    /// Front column length S1 (mm).
    #[arg(long, value_name = "MM")]
    front: f64,
    /// Rear column length S2 (mm).
    #[arg(long, value_name = "MM")]
    rear: f64,
    /// Rodless-chamber pressure of the front columns (MPa, group mean).
    #[arg(long = "p-front", value_name = "MPA")]
    p_front: f64,
    /// Rodless-chamber pressure of the rear columns (MPa, group mean).
    #[arg(long = "p-rear", value_name = "MPA")]
    p_rear: f64,
    #[command(flatten)]
    common: Common,
}

#[derive(Serialize)]
struct Out {
    pose: SolveRecord,
    front_column_kn: f64,
    rear_column_kn: f64,
    roof_load_kn: f64,
    load_from_tip_mm: Option<f64>,
    load_x_mm: Option<f64>,
    rear_link_kn: f64,
    front_link_kn: f64,
    pin_kn: Pins,
    front_column_compression_mm: Option<f64>,
    rear_column_compression_mm: Option<f64>,
    imbalance_n: f64,
}

#[derive(Serialize)]
struct Pins {
    a: [f64; 2],
    b: [f64; 2],
    c: [f64; 2],
    d: [f64; 2],
    e: [f64; 2],
}

/// Runs the command.
pub fn run(a: StaticsArgs) -> Result<(), Failure> {
    let cfg = SupportConfig::load_or_default(a.common.geometry.as_deref())?;
    let g = cfg.geometry;
    for (name, p) in [("--p-front", a.p_front), ("--p-rear", a.p_rear)] {
        if !(p.is_finite() && (0.0..=100.0).contains(&p)) {
            return Err(anyhow!("{name} {p}: a rodless-chamber pressure must lie in 0..=100 MPa").into());
        }
    }
    let sol = g.forward_cold(a.front, a.rear);
    let Some(pose) = sol.pose else {
        eprintln!("shieldpose: no pose for S1 = {} mm, S2 = {} mm: {}", a.front, a.rear, sol.status);
        return Err(Failure::Reported);
    };
    let (f1, f2) = (g.group_force_n(a.p_front), g.group_force_n(a.p_rear));
    let st = g.statics(&pose, f1, f2).ok_or_else(|| anyhow!("the equilibrium equations are singular at this pose"))?;
    let imb = g.imbalance(&pose, &st);
    let kn = |v: shieldpose_kinematics::Vec2| [v.x / 1e3, v.y / 1e3];
    let out = Out {
        pose: SolveRecord::new(&g, &sol, cfg.sensors.length_sigma_mm),
        front_column_kn: f1 / 1e3,
        rear_column_kn: f2 / 1e3,
        roof_load_kn: st.roof_load_n / 1e3,
        load_from_tip_mm: st.load_from_tip_mm,
        load_x_mm: st.load_x_mm,
        rear_link_kn: st.rear_link_n / 1e3,
        front_link_kn: st.front_link_n / 1e3,
        pin_kn: Pins { a: kn(st.pin_a), b: kn(st.pin_b), c: kn(st.pin_c), d: kn(st.pin_d), e: kn(st.pin_e) },
        front_column_compression_mm: g.columns().group_compression_mm(f1, a.front),
        rear_column_compression_mm: g.columns().group_compression_mm(f2, a.rear),
        imbalance_n: imb.canopy_force_n.norm().max(imb.shield_force_n.norm()),
    };
    if a.common.json {
        println!("{}", serde_json::to_string_pretty(&out).map_err(anyhow::Error::from)?);
    } else {
        println!("pose            {} (h = {:.3} mm, pitch = {:.4} deg)", sol.status, pose.height_mm, pose.pitch_deg());
        println!("column forces   front {:.1} kN, rear {:.1} kN (F = n p A1)", out.front_column_kn, out.rear_column_kn);
        match out.load_from_tip_mm {
            Some(t) => println!("roof load       {:.1} kN at {t:.0} mm from the canopy tip", out.roof_load_kn),
            None => println!("roof load       {:.1} kN (too small to place: canopy not loaded)", out.roof_load_kn),
        }
        println!(
            "links           rear {:.1} kN, front {:.1} kN (compression positive)",
            out.rear_link_kn, out.front_link_kn
        );
        let m = |v: [f64; 2]| (v[0] * v[0] + v[1] * v[1]).sqrt();
        println!(
            "pin forces      A {:.1}  B {:.1}  C {:.1}  D {:.1}  E {:.1} kN",
            m(out.pin_kn.a),
            m(out.pin_kn.b),
            m(out.pin_kn.c),
            m(out.pin_kn.d),
            m(out.pin_kn.e)
        );
        if let (Some(cf), Some(cr)) = (out.front_column_compression_mm, out.rear_column_compression_mm) {
            println!("oil compression front {cf:.3} mm, rear {cr:.3} mm (Eq. 17, dS = F / (n k))");
        }
        println!("equilibrium     largest net force {:.2e} N", out.imbalance_n);
    }
    if sol.status.is_good() { Ok(()) } else { Err(Failure::Reported) }
}
