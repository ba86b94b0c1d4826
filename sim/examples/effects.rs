//! Prints the effect magnitudes under self-weight with the columns held at the inverse lengths
//! of level poses (as the paper's Sec. 3.2 and 5.2 simulations drive them), and the elastic
//! contributions of canopy, shield and links.
use shieldpose_kinematics::Geometry;
use shieldpose_sim::{ClearanceParams, ColumnDrive, Effects, ElasticParams, Mechanics, SolveOptions};

fn main() {
    let g = Geometry::paper();
    let stiff = 1e30;
    let steel = ElasticParams::steel();
    let canopy_only = ElasticParams {
        rear_link_area_mm2: stiff,
        front_link_area_mm2: stiff,
        shield_area_mm2: stiff,
        shield_inertia_mm4: stiff,
        ..steel
    };
    let shield_only =
        ElasticParams { rear_link_area_mm2: stiff, front_link_area_mm2: stiff, canopy_inertia_mm4: stiff, ..steel };
    let links_only =
        ElasticParams { shield_area_mm2: stiff, shield_inertia_mm4: stiff, canopy_inertia_mm4: stiff, ..steel };
    let cases = [
        ("elastic", Effects { compression: false, clearance: None, elastic: Some(steel) }),
        ("  canopy", Effects { compression: false, clearance: None, elastic: Some(canopy_only) }),
        ("  shield", Effects { compression: false, clearance: None, elastic: Some(shield_only) }),
        ("  links", Effects { compression: false, clearance: None, elastic: Some(links_only) }),
        ("clearance", Effects { compression: false, clearance: Some(ClearanceParams::paper()), elastic: None }),
        ("all three", Effects::all()),
    ];
    println!("h_mm effect dh_mm dpitch_deg iterations residual_mm");
    for h in [2490.0, 2300.0, 2100.0, 1900.0, 1700.0] {
        let Some(inv) = g.inverse(h, 0.0).pose else { continue };
        let drives = [ColumnDrive::Length { length_mm: inv.front_mm }, ColumnDrive::Length { length_mm: inv.rear_mm }];
        for (name, effects) in cases {
            let Ok(m) = Mechanics::new(&g, effects, SolveOptions::default()) else { continue };
            match m.solve(drives, None, None) {
                Ok(e) => println!(
                    "{h} {name}: {:+.4} {:+.5} {} {:.1e}",
                    e.pose.height_mm - h,
                    e.pose.pitch_deg(),
                    e.iterations,
                    e.residual_mm
                ),
                Err(err) => println!("{h} {name}: {err}"),
            }
        }
    }
}
