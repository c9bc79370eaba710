//! The rigid hand at the wrist.
//!
//! docs/model.md §6 keeps the wrist rigid, so the hand is part of the distal radius
//! patch: the engine adds its mass, centre and inertia to that slice's rigid body as a
//! mass lump (`fe::model::MassLump`), and likewise the optional 0.4 kg hand mass of
//! simulations 29–34. A separate body on a locked joint would behave the same but
//! add a penalty stiffness between two light bodies, which lowers the stable step.

use nalgebra::Vector3;

use super::frame::ForearmFrame;
use super::mass::MassProperties;
use super::params::DeformableArmParams;
use crate::arm::ArmModel;

type V3 = Vector3<f64>;

/// The hand bones (`arm.json` `lower_arm`: the rigid lower arm's 1.347 kg include
/// about 0.1 kg of hand bones at 0.34 m from the elbow axis): their mass, centre of
/// mass (on the forearm axis f, `hand_bones_distance` from the elbow axis) and
/// inertia, and the slice they are part of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandBody {
    pub mass_properties: MassProperties,
    /// Index into `DeformableArm::slices` of the distal radius patch.
    pub attached_to_slice: usize,
}

/// `arm.json`'s optional hand mass (simulations 29–34), a point mass on the same slice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandMassLump {
    pub mass: f64,
    pub position: V3,
    pub attached_to_slice: usize,
}

pub(crate) fn hand_body(frame: &ForearmFrame, p: &DeformableArmParams, slice: usize) -> HandBody {
    let [kn, ka, kf] = p.hand_radii_of_gyration;
    let outer = |v: &V3| v * v.transpose();
    // principal axes n, a, f with I_k = m k_k²
    let inertia = (outer(&frame.axis) * (kn * kn)
        + outer(&frame.anterior) * (ka * ka)
        + outer(&frame.forearm) * (kf * kf))
        * p.hand_bones_mass;
    HandBody {
        mass_properties: MassProperties {
            mass: p.hand_bones_mass,
            com: frame.origin + frame.forearm * p.hand_bones_distance,
            inertia_about_com: inertia,
        },
        attached_to_slice: slice,
    }
}

pub(crate) fn hand_mass_lump(arm: &ArmModel, slice: usize) -> HandMassLump {
    let h = &arm.data().lower_arm.hand_mass;
    HandMassLump {
        mass: h.mass_kg,
        position: V3::from(h.position_m),
        attached_to_slice: slice,
    }
}
