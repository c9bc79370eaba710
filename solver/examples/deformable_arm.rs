//! Generates the deformable lower arm with the default parameters and prints its
//! summary: `cargo run --release -p solver --example deformable_arm`. With
//! `-- --calibrate` it first solves for the elbow and wrist circumferences that give
//! the rigid lower arm's mass and inertia about the elbow axis, and uses those.

use solver::arm::deformable::{
    calibrate_circumferences, generate, CalibrationTargets, DeformableArmParams,
};
use solver::arm::ArmModel;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arm = ArmModel::bundled()?;
    let mut params = DeformableArmParams::default();
    if std::env::args().any(|a| a == "--calibrate") {
        let targets = CalibrationTargets::rigid_lower_arm(&arm);
        let (c_e, c_w) = calibrate_circumferences(&arm, &params, &targets)?;
        println!(
            "calibrated: elbow circumference {:.3} mm, wrist circumference {:.3} mm \
             (targets {:.4} kg, {:.1} kg cm²)",
            c_e * 1e3,
            c_w * 1e3,
            targets.mass,
            targets.inertia_about_axis * 1e4
        );
        params.elbow_circumference = c_e;
        params.wrist_circumference = c_w;
    }
    let lower = generate(&arm, &params)?;
    println!("{}", lower.summary());
    for s in &lower.slices {
        println!(
            "{:6} {:2} {:?}: length {:5.1} mm, outer diameter {:4.1} mm, mass {:5.1} g, {} tied nodes",
            s.bone.name(),
            s.index_in_bone,
            s.kind,
            s.length * 1e3,
            s.outer_diameter * 1e3,
            s.mass * 1e3,
            s.tied_nodes.len()
        );
    }
    Ok(())
}
