use shieldpose_kinematics::Geometry;
use shieldpose_sim::*;
fn main() {
    let g = Geometry::paper();
    for h in [2490.0, 2300.0, 2100.0, 1900.0, 1700.0] {
        let inv = g.inverse(h, 0.0).pose.unwrap();
        let drives = [ColumnDrive::Length { length_mm: inv.front_mm }, ColumnDrive::Length { length_mm: inv.rear_mm }];
        for (name, eff) in [
            ("elastic", Effects { compression: false, clearance: None, elastic: Some(ElasticParams::steel()) }),
            ("clearance", Effects { compression: false, clearance: Some(ClearanceParams::paper()), elastic: None }),
            ("all", Effects::all()),
        ] {
            let m = Mechanics::new(&g, eff, SolveOptions::default()).unwrap();
            let t = std::time::Instant::now();
            let e = m.solve(drives, None, None).unwrap();
            println!(
                "h={h} {name}: dh={:.4} dpitch={:.5}deg it={} res={:.2e} N_ac={:.0} N_bd={:.0} pinE={:?} F=({:.0},{:.0}) {:?}",
                e.pose.height_mm - h,
                e.pose.pitch_deg(),
                e.iterations,
                e.residual_mm,
                e.statics.rear_link_n,
                e.statics.front_link_n,
                e.statics.pin_e,
                e.statics.front_column_n,
                e.statics.rear_column_n,
                t.elapsed()
            );
        }
    }
}
