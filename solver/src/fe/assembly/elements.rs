//! Model elements → run-time elements (`forces/`), each lumping its mass onto its
//! nodes: a hex8 its row-sum masses ρ∫N_I dV (times its mass-scaling factor), a
//! muscle half its mass at each end, a point mass all of it on its node; a beam
//! (between two bodies) is massless.

use nalgebra::Vector3;

use crate::fe::assembly::{Elements, NodeTally, Slot};
use crate::fe::elements::beam::Beam;
use crate::fe::elements::hex8::{to_nodal, Hex8, Hex8Forces, HourglassControl};
use crate::fe::elements::muscle::{LawConstants, MuscleGeometry, MuscleState};
use crate::fe::elements::spring::Discrete;
use crate::fe::error::SimError;
use crate::fe::forces::beam::BeamElement;
use crate::fe::forces::discrete::DiscreteElement;
use crate::fe::forces::muscle::{Muscle, MusclePath};
use crate::fe::forces::solid::{Solid, SolidMaterial};
use crate::fe::forces::PointRef;
use crate::fe::materials::{NeoHookean, NeoHookeanLaw, OgdenProny};
use crate::fe::model::{Element, Material, Model, ViaPoint};
use crate::fe::step::time_step::mass_scaling_factor;

type V3 = Vector3<f64>;

impl Elements {
    /// Builds model element `i`, adding its mass to its nodes; returns its slot.
    pub(super) fn add(
        &mut self,
        i: usize,
        e: &Element,
        model: &Model,
        x: &[V3],
        tally: &mut NodeTally,
    ) -> Result<Slot, SimError> {
        Ok(match e {
            Element::Hex8 {
                nodes,
                material,
                part,
            } => {
                let mut s = solid(i, nodes, material, model, x, tally)?;
                s.part = part.clone();
                self.solids.push(s);
                Slot::Solid(self.solids.len() - 1)
            }
            Element::Muscle {
                name,
                origin,
                insertion,
                via,
                material: group,
                pcsa,
                l_opt,
                c_sh,
                mass: m,
                activation,
                ..
            } => {
                let Some(Material::Muscle(mat)) = model.materials.get(group) else {
                    return Err(SimError::invalid(
                        format!("elements[{i}].material"),
                        "not a muscle material",
                    ));
                };
                tally.mass[*origin] += 0.5 * m;
                tally.mass[*insertion] += 0.5 * m;
                let mut path = vec![PointRef::Node(*origin)];
                for p in via {
                    path.push(match p {
                        ViaPoint::Node { node } => PointRef::Node(*node),
                        // Offsets need the bodies: resolved (from the global position) later.
                        ViaPoint::Body { body, position } => PointRef::Body(*body, *position),
                    });
                }
                path.push(PointRef::Node(*insertion));
                for p in &path {
                    if let PointRef::Node(k) = p {
                        tally.used[*k] = true;
                    }
                }
                let geometry = MuscleGeometry {
                    pcsa: *pcsa,
                    l_opt: *l_opt,
                    c_sh: *c_sh,
                };
                self.muscles.push(Muscle {
                    element: i,
                    name: name.clone(),
                    group: group.clone(),
                    path,
                    material: mat.clone(),
                    constants: LawConstants::new(&geometry, mat),
                    geometry,
                    activation: *activation,
                    length: 0.0,
                    velocity: 0.0,
                    state: MuscleState::default(),
                    evaluated: MusclePath::default(),
                });
                Slot::Muscle(self.muscles.len() - 1)
            }
            Element::Spring {
                nodes,
                stiffness,
                damping,
                rest_length,
                tension_only,
                ..
            } => {
                let l0 = rest_length.unwrap_or_else(|| (x[nodes[1]] - x[nodes[0]]).norm());
                let law = Discrete {
                    stiffness: Some(stiffness.clone()),
                    damping: damping.clone(),
                    rest_length: l0,
                    tension_only: *tension_only,
                };
                self.discrete(i, *nodes, law, tally)
            }
            Element::Damper {
                nodes,
                damping,
                tension_only,
                ..
            } => {
                let law = Discrete {
                    stiffness: None,
                    damping: Some(damping.clone()),
                    rest_length: (x[nodes[1]] - x[nodes[0]]).norm(),
                    tension_only: *tension_only,
                };
                self.discrete(i, *nodes, law, tally)
            }
            Element::PointMass { node, mass: m } => {
                tally.mass[*node] += m;
                Slot::PointMass
            }
            Element::Beam {
                bodies,
                ends,
                up,
                section,
                ..
            } => {
                // Massless: it adds nothing to nodes or bodies.
                let beam =
                    Beam::new(ends[0], ends[1], *up, section.section()).ok_or_else(|| {
                        SimError::invalid(format!("elements[{i}].up"), "parallel to the beam")
                    })?;
                self.beams.push(BeamElement {
                    element: i,
                    bodies: *bodies,
                    // Offsets need the bodies: resolved (from the global positions) later.
                    offsets: *ends,
                    beam,
                    shares: [1.0, 1.0],
                    energy: 0.0,
                    axial_force: 0.0,
                });
                Slot::Beam(self.beams.len() - 1)
            }
        })
    }

    /// Registers a spring or damper between `nodes`.
    fn discrete(
        &mut self,
        i: usize,
        nodes: [usize; 2],
        law: Discrete,
        tally: &mut NodeTally,
    ) -> Slot {
        tally.used[nodes[0]] = true;
        tally.used[nodes[1]] = true;
        self.discretes.push(DiscreteElement::new(i, nodes, law));
        Slot::Discrete(self.discretes.len() - 1)
    }
}

/// Builds hex8 element `i` and lumps its (possibly mass-scaled) mass onto its nodes.
fn solid(
    i: usize,
    nodes: &[usize; 8],
    material: &str,
    model: &Model,
    x: &[V3],
    tally: &mut NodeTally,
) -> Result<Solid, SimError> {
    let (material, density, hourglass) = match model.materials.get(material) {
        Some(Material::NeoHookean {
            density,
            young,
            poisson,
            hourglass,
        }) => {
            let law = NeoHookeanLaw::from(&NeoHookean {
                density: *density,
                young: *young,
                poisson: *poisson,
            });
            (SolidMaterial::NeoHookean(law), *density, hourglass)
        }
        Some(Material::OgdenProny {
            density,
            ogden,
            poisson,
            prony,
            hourglass,
        }) => {
            let op = OgdenProny {
                density: *density,
                ogden: ogden.clone(),
                poisson: *poisson,
                prony: prony.clone(),
            };
            (SolidMaterial::ogden_prony(op), *density, hourglass)
        }
        _ => {
            return Err(SimError::invalid(
                format!("elements[{i}].material"),
                "not a neo_hookean or ogden_prony material",
            ))
        }
    };
    let hourglass = hourglass.map_or_else(HourglassControl::default, |c| HourglassControl {
        coefficient: c,
    });
    let reference = nodes.map(|k| x[k]);
    let hex = Hex8::new(&reference)
        .map_err(|e| SimError::invalid(format!("elements[{i}]"), e.to_string()))?;
    let lumped = hex.lumped_masses(density);
    let mut solid = Solid::new(i, *nodes, hex, material, hourglass);
    if let Some(target) = model.control.mass_scaling_dt {
        // Scaled once, from the element's stable step in the reference configuration
        // (an evaluation with Δt = 0 leaves a viscous state unchanged).
        let (rest, _) = solid
            .evaluate(
                &to_nodal(&reference),
                &[[0.0; 8]; 3],
                0.0,
                &mut Hex8Forces::default(),
            )
            .map_err(|e| SimError::invalid(format!("elements[{i}]"), e.to_string()))?;
        solid.mass_factor =
            mass_scaling_factor(target, model.control.safety_factor, rest.critical_dt_bound);
    }
    let mass_factor = solid.mass_factor;
    for (k, &node) in nodes.iter().enumerate() {
        tally.mass[node] += lumped[k] * mass_factor;
        tally.added_mass += lumped[k] * (mass_factor - 1.0);
        tally.used[node] = true;
    }
    Ok(solid)
}

#[cfg(test)]
mod tests {
    use crate::fe::assembly::{assemble, Slot};
    use crate::fe::model::Control;
    use crate::fe::test_models::two_cubes;

    #[test]
    fn a_node_mass_is_the_sum_of_its_element_shares() {
        // A parallelepiped lumps ρV/8 = 125 kg on each node. Node 1 (shared by both
        // cubes) also carries the point mass 0.25 kg and half the muscle's 0.5 kg:
        // 2·125 + 0.25 + 0.25 = 250.5 kg. Node 0 (one cube, the muscle's origin):
        // 125 + 0.25 = 125.25 kg. Node 2 (one cube only): 125 kg.
        let a = assemble(&two_cubes()).unwrap();
        assert!(
            (a.nodes.mass[1] - 250.5).abs() < 1e-9,
            "{}",
            a.nodes.mass[1]
        );
        assert!(
            (a.nodes.mass[0] - 125.25).abs() < 1e-9,
            "{}",
            a.nodes.mass[0]
        );
        assert!(
            (a.nodes.mass[2] - 125.0).abs() < 1e-9,
            "{}",
            a.nodes.mass[2]
        );
        assert_eq!(a.added_mass, 0.0);
        assert_eq!(
            a.elements.slots,
            [
                Slot::Solid(0),
                Slot::Solid(1),
                Slot::PointMass,
                Slot::Muscle(0)
            ]
        );
        assert!(a.nodes.integrated.iter().all(|&i| i));
    }

    #[test]
    fn mass_scaling_adds_exactly_the_mass_it_reports() {
        // Total lumped mass without scaling: ρ · 2 m³ = 2000 kg. With a target step
        // far above the cubes' own, every element is scaled, and the nodes carry
        // 2000 kg plus the reported added mass (point mass and muscle aside).
        let mut model = two_cubes();
        model.elements.truncate(2);
        model.control = Control {
            mass_scaling_dt: Some(1.0),
            ..Control::default()
        };
        let a = assemble(&model).unwrap();
        let total: f64 = a.nodes.mass.iter().sum();
        assert!(a.added_mass > 2000.0, "{}", a.added_mass);
        assert!(
            (total - (2000.0 + a.added_mass)).abs() < 1e-12 * total,
            "{total} vs {}",
            a.added_mass
        );
        let factor = a.elements.solids[0].mass_factor;
        assert!((a.added_mass - 2000.0 * (factor - 1.0)).abs() < 1e-9 * a.added_mass);
    }
}
