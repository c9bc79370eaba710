//! The open-loop driver: the FE arm with its lower arm following a prescribed
//! rotation, group activations set once per sample, and the elbow moment read from
//! the drive's reaction (the formula is in the module doc of [`super`]) and, as a
//! second measure, summed from the muscles and the joint spring. A deformable lower
//! arm writes its mesh series if asked; an FE failure ends the run with the samples
//! so far.

use std::time::Instant;

use super::analysis::muscle_moment;
use super::{
    run_output, ElbowJoint, LowerArm, Profile, RunOptions, ScenarioError, Schedule, Trace,
};
use crate::arm::contact_elbow::record::ElbowRecorder;
use crate::arm::fe_model::{self, ElbowDrive, FeArmOptions, ELBOW_JOINT, LOWER_ARM_BODY};
use crate::arm::ArmModel;
use crate::cosim::master::Stopped;
use crate::fe::curve::{Curve, Extrapolation};
use crate::fe::{SimError, Simulation};

/// The drive's θ(t) as the engine takes it, a table over `duration` (and a little
/// beyond) for an FE step of `step`. The engine's angular velocity over a step is the
/// table's secant, so a table no coarser than the step keeps the drive's acceleration
/// (and with it the reaction) smooth: breakpoints every half step.
pub(crate) fn drive_table(duration: f64, step: f64, angle: impl Fn(f64) -> f64) -> Curve {
    let table_dt = 0.5 * step;
    let n_table = (duration / table_dt).ceil() as usize + 4;
    Curve::Table {
        points: (0..=n_table)
            .map(|k| {
                let t = k as f64 * table_dt;
                [t, angle(t)]
            })
            .collect(),
        extrapolation: Extrapolation::Constant,
    }
}

/// Runs a prescribed-motion FE simulation of the arm: the lower arm follows
/// `profile` for `duration` seconds, activations follow `schedule`.
pub fn run_prescribed(
    arm: &ArmModel,
    profile: &Profile,
    schedule: &Schedule,
    duration: f64,
    muscle_damping: bool,
    opts: &RunOptions,
    id: u32,
) -> Result<Trace, ScenarioError> {
    if !(opts.dt.is_finite() && opts.dt > 0.0) {
        return Err(ScenarioError::Options(format!(
            "dt {} must be > 0",
            opts.dt
        )));
    }
    if !(opts.sample_interval.is_finite() && opts.sample_interval >= opts.dt) {
        return Err(ScenarioError::Options(format!(
            "sample interval {} must be ≥ the step {}",
            opts.sample_interval, opts.dt
        )));
    }
    let sim_err = |source| ScenarioError::Sim { id, source };
    let (a_f0, a_e0) = schedule.activations(0.0);
    let fe = fe_model::build(
        arm,
        &FeArmOptions {
            drive: ElbowDrive::Prescribed {
                angle: drive_table(duration, opts.dt, |t| profile.angle(t)),
            },
            muscle_damping,
            flexor_activation: a_f0,
            extensor_activation: a_e0,
            gravity: false,
            dt_max: opts.dt,
            lower_arm: opts.lower_arm.unwrap_or(LowerArm::Rigid).fe_model(),
            elbow: opts.elbow.unwrap_or(ElbowJoint::Revolute).fe_model(None),
            ..FeArmOptions::default()
        },
    )?;
    let started = Instant::now();
    let mut sim = Simulation::new(&fe.model).map_err(sim_err)?;
    let n_muscles = fe.muscle_elements.len();
    let mut tr = Trace {
        muscle_force: vec![Vec::new(); n_muscles],
        muscle_length: vec![Vec::new(); n_muscles],
        elbow: ElbowRecorder::new(&fe, &sim),
        ..Trace::default()
    };
    let n_samples = (duration / opts.sample_interval).round() as usize;
    // The figures of merit need a rest sample and at least one more.
    if n_samples < 2 {
        return Err(ScenarioError::Options(format!(
            "simulation {id}: {duration} s is shorter than two {} s samples",
            opts.sample_interval
        )));
    }
    let groups = [
        (fe_model::FLEXOR_MATERIAL, 0usize),
        (fe_model::EXTENSOR_MATERIAL, 1usize),
    ];
    let mesh_err = |e: crate::report::mesh::MeshError| {
        ScenarioError::Options(format!("simulation {id}: mesh files: {e}"))
    };
    let mut mesh = run_output::mesh_writer(&fe, opts.mesh.as_ref())?;
    if let Some(w) = mesh.as_mut() {
        w.observe(&mut sim).map_err(mesh_err)?;
    }
    let bar = run_output::simulated_time_bar(duration, opts.progress);
    for k in 1..=n_samples {
        let t_prev = (k - 1) as f64 * opts.sample_interval;
        let t = k as f64 * opts.sample_interval;
        // Activations are held over each sample interval, set at its start.
        let (a_f, a_e) = schedule.activations(t_prev);
        for (name, i) in groups {
            let a = if i == 0 { a_f } else { a_e };
            sim.set_group_activation(name, a).map_err(sim_err)?;
        }
        if let Err(e) = sim.advance(t) {
            // A numerical failure of the model (an inverted element, a non-finite
            // state): keep the samples so far, if there are any to analyse.
            if tr.time.len() < 2 {
                return Err(sim_err(e));
            }
            tr.stopped = Some(Stopped {
                time: sim.time(),
                message: e.to_string(),
            });
            break;
        }
        run_output::show_time(&bar, sim.time());
        if let Some(w) = mesh.as_mut() {
            w.observe(&mut sim).map_err(mesh_err)?;
        }
        let body = sim.body(LOWER_ARM_BODY).ok_or(ScenarioError::Sim {
            id,
            source: SimError::NoSuch {
                what: "body",
                index: LOWER_ARM_BODY,
            },
        })?;
        let t_r = body.reaction_time;
        // The drive's moment on the lower arm: the constraint's reaction on the hinge,
        // the torsional coupling's on the contact elbow (its moment on B is minus
        // the joint's resisting moment).
        let drive = match fe.drive_joint {
            None => fe.axis.dot(&body.reaction_moment_about(&fe.axis_point)),
            Some(j) => -sim.joint_report(j).map_err(sim_err)?.moment,
        };
        let moment = fe.inertia_about_axis * profile.acceleration(t_r) - drive;
        let report = sim.joint_report(ELBOW_JOINT).map_err(sim_err)?;
        tr.time.push(t);
        tr.angle.push(report.angle);
        tr.angular_velocity.push(report.angular_velocity);
        tr.moment.push(moment);
        tr.moment_angle.push(profile.angle(t_r));
        tr.joint_moment.push(-report.spring_moment);
        tr.flexor_activation.push(a_f);
        tr.extensor_activation.push(a_e);
        for (i, &e) in fe.muscle_elements.iter().enumerate() {
            let f = sim.element_force(e).map_err(sim_err)?;
            tr.muscle_force[i].push(f);
            tr.muscle_length[i].push(sim.muscle(e).map_or(f64::NAN, |m| m.length));
        }
        tr.max_energy_drift = tr.max_energy_drift.max(sim.energies().drift);
        if let Some(e) = tr.elbow.as_mut() {
            e.record(&mut sim).map_err(sim_err)?;
        }
    }
    bar.finish_and_clear();
    let muscles = muscle_moment(arm, &tr.muscle_force, &tr.angle);
    tr.element_moment = muscles
        .iter()
        .zip(&tr.joint_moment)
        .map(|(m, j)| m + j)
        .collect();
    tr.steps = sim.steps();
    tr.wall_time_s = started.elapsed().as_secs_f64();
    Ok(tr)
}
