//! Calibration of the envelope against the rigid lower arm's mass properties.
//!
//! The deformable lower arm should weigh and swing like the rigid one: its mass
//! (1.347 kg) and its inertia about the elbow axis (the paper's 324 kg cm², 760 with
//! the 0.4 kg hand mass). Two numbers are solved for, the circumferences at the elbow
//! and at the wrist, by Newton's method on the generated mesh; the densities, aspect
//! ratios and bones stay as their sources give them. The rigid arm's centre of mass,
//! 0.140 m from the axis, is not a target: a forearm that tapers from elbow to wrist
//! has its centre of mass near 0.43 of its length (Dempster's forearm, 0.110 m here),
//! and 0.140 m came from de Leva's fraction of a longer segment plus the hand bones;
//! no taper inside the literature ranges reaches it (docs/deformable-arm.md).

use super::params::DeformableArmParams;
use super::{generate, DeformableArmError};
use crate::arm::ArmModel;

/// What the calibration matches, about the elbow axis and without the hand mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationTargets {
    pub mass: f64,
    pub inertia_about_axis: f64,
}

impl CalibrationTargets {
    /// The rigid lower arm of `arm.json`: its mass and inertia about the elbow axis.
    pub fn rigid_lower_arm(arm: &ArmModel) -> CalibrationTargets {
        CalibrationTargets {
            mass: arm.data().lower_arm.mass_kg,
            inertia_about_axis: arm.lower_arm_inertia(false),
        }
    }
}

/// Relative misfit (mass, inertia) of the arm generated with circumferences (c_e, c_w).
fn misfit(
    arm: &ArmModel,
    params: &DeformableArmParams,
    targets: &CalibrationTargets,
    c_e: f64,
    c_w: f64,
) -> Result<[f64; 2], DeformableArmError> {
    let p = DeformableArmParams {
        elbow_circumference: c_e,
        wrist_circumference: c_w,
        ..params.clone()
    };
    let d = generate(arm, &p)?;
    let m = d.mass_properties(false);
    let (c, n) = (d.frame.origin, d.frame.axis);
    Ok([
        m.mass / targets.mass - 1.0,
        m.about_axis(&c, &n) / targets.inertia_about_axis - 1.0,
    ])
}

/// The elbow and wrist circumferences [m] that give the targets' mass and inertia,
/// starting from those of `params`. Newton's method with a finite-difference Jacobian
/// (the misfit is smooth up to the sampling of the tissue fraction, ~1e-5), stopped
/// when a step is under 1 µm.
pub fn calibrate_circumferences(
    arm: &ArmModel,
    params: &DeformableArmParams,
    targets: &CalibrationTargets,
) -> Result<(f64, f64), DeformableArmError> {
    let (mut c_e, mut c_w) = (params.elbow_circumference, params.wrist_circumference);
    let h = 2e-4;
    for _ in 0..20 {
        let f = misfit(arm, params, targets, c_e, c_w)?;
        let fe = misfit(arm, params, targets, c_e + h, c_w)?;
        let fw = misfit(arm, params, targets, c_e, c_w + h)?;
        let j = [
            [(fe[0] - f[0]) / h, (fw[0] - f[0]) / h],
            [(fe[1] - f[1]) / h, (fw[1] - f[1]) / h],
        ];
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        let de = -(j[1][1] * f[0] - j[0][1] * f[1]) / det;
        let dw = -(-j[1][0] * f[0] + j[0][0] * f[1]) / det;
        c_e += de;
        c_w += dw;
        if de.abs().max(dw.abs()) < 1e-6 {
            return Ok((c_e, c_w));
        }
    }
    Err(DeformableArmError::Calibration(format!(
        "the circumferences did not settle (last: elbow {c_e:.5} m, wrist {c_w:.5} m)"
    )))
}
