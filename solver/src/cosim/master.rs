//! The co-simulation master (docs/model.md §8): the FE arm and the controller, coupled at a
//! fixed macro step H.
//!
//! # Ordering (Gauss–Seidel, controller first)
//!
//! With t_k = t_0 + k·H (computed, never accumulated) and the FE state at t_k:
//!
//! 1. read θ(t_k) from the FE elbow joint;
//! 2. give the controller θ(t_k) and the reference, and step it from t_k to t_{k+1}
//!    (`fmi2SetReal` + `fmi2DoStep`; FMI holds inputs constant over the step);
//! 3. read its activations at t_{k+1} and set them on every flexor / extensor element;
//! 4. advance the FE model from t_k to t_{k+1} with its own stable sub-steps, the
//!    activations held.
//!
//! So the FE uses the controller's newest output (Gauss–Seidel), the controller sees
//! the angle at the start of the step. The controller itself delays the angle by
//! 34 ms, and its activations are first-order filters: holding them over H changes
//! the loop only by a time shift of O(H), which is why the results converge at first
//! order as H shrinks (`docs/closed-loop.md` states the measured rate).
//!
//! The controller is anything that implements [`ControllerLink`]: the packaged FMU
//! through the FMI importer ([`super::fmu_link::FmuController`]) or the `controller`
//! crate linked in ([`InProcessController`]). Both see exactly the same calls.

use std::time::Instant;

use crate::arm::contact_elbow::record::ElbowRecorder;
use crate::arm::fe_model::FeArm;
use crate::fe::{ReducedSimulation, SimError, Simulation, StepProfile};

pub use super::plant::{Integrator, Plant};

/// Inputs of the controller for one macro step [rad].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkInputs {
    pub elbow_angle: f64,
    pub elbow_angle_reference: f64,
}

/// What the master reads back from the controller after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkOutputs {
    pub flexor_activation: f64,
    pub extensor_activation: f64,
    /// u [N m].
    pub moment_demand: f64,
    pub flexor_excitation: f64,
    pub extensor_excitation: f64,
}

/// Why the closed loop stopped.
#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    #[error("controller ({link}) at t = {time} s: {message}")]
    Controller {
        link: String,
        time: f64,
        message: String,
    },
    #[error("FE arm at t = {time} s: {source}")]
    Fe {
        time: f64,
        #[source]
        source: SimError,
    },
    #[error("master options: {0}")]
    Options(String),
    /// The observer (e.g. the mesh writer) failed.
    #[error("output at t = {time} s: {message}")]
    Output { time: f64, message: String },
}

/// Called with the arm at t = 0 and after every macro step (e.g. to write mesh
/// files, through [`Plant::fe`]); an error stops the run.
pub type Observer<'a> = dyn FnMut(&mut dyn Plant) -> Result<(), String> + 'a;

/// A controller the master can drive. Implementations: the FMU
/// ([`super::fmu_link::FmuController`]) and [`InProcessController`].
pub trait ControllerLink {
    /// What this is, for messages and summaries ("in-process", "fmu <path>").
    fn describe(&self) -> String;
    /// Outputs at the controller's current time.
    fn outputs(&mut self) -> Result<LinkOutputs, String>;
    /// Sets the inputs and steps from `time` to `time + h`.
    fn do_step(&mut self, time: f64, h: f64, inputs: LinkInputs) -> Result<(), String>;
}

/// The `controller` crate linked directly (no FMU): the same law, for comparison
/// and speed.
pub struct InProcessController {
    inner: controller::Controller,
}

impl InProcessController {
    /// A controller at rest at `start_time` with the initial inputs.
    pub fn new(
        params: controller::Params,
        start_time: f64,
        inputs: LinkInputs,
    ) -> Result<InProcessController, String> {
        controller::Controller::new(params, start_time, to_inputs(inputs))
            .map(|inner| InProcessController { inner })
            .map_err(|e| e.to_string())
    }
}

fn to_inputs(i: LinkInputs) -> controller::Inputs {
    controller::Inputs {
        elbow_angle: i.elbow_angle,
        elbow_angle_reference: i.elbow_angle_reference,
    }
}

impl ControllerLink for InProcessController {
    fn describe(&self) -> String {
        "in-process".into()
    }
    fn outputs(&mut self) -> Result<LinkOutputs, String> {
        let o = self.inner.outputs();
        Ok(LinkOutputs {
            flexor_activation: o.flexor_activation,
            extensor_activation: o.extensor_activation,
            moment_demand: o.moment_demand,
            flexor_excitation: o.flexor_excitation,
            extensor_excitation: o.extensor_excitation,
        })
    }
    fn do_step(&mut self, time: f64, h: f64, inputs: LinkInputs) -> Result<(), String> {
        // The crate keeps its own clock; a master that skipped or repeated a step
        // would be a bug here, so say so rather than silently continue.
        let t = self.inner.time();
        if (t - time).abs() > 1e-9 * time.abs().max(1.0) {
            return Err(format!(
                "step requested at t = {time} s, controller is at {t} s"
            ));
        }
        self.inner
            .do_step(to_inputs(inputs), h)
            .map_err(|e| e.to_string())
    }
}

/// How to couple.
#[derive(Clone, Debug, PartialEq)]
pub struct MasterOptions {
    /// Macro (communication) step H [s].
    pub macro_step: f64,
    /// End time [s] (the run starts at 0).
    pub stop: f64,
    /// The reference angle r [rad] (the posture to hold).
    pub reference: f64,
    /// Time the FE step's phases (`fe::StepProfile`, in the trace's `fe_profile`;
    /// the FE integrator only).
    pub profile: bool,
    /// The FE engine, or the elbow angle as the one coordinate (rigid lower arm,
    /// revolute elbow).
    pub integrator: Integrator,
    /// Stop the run when the elbow angle is further than this from the reference
    /// [rad], and say why: the loop diverged, and the text given here is the
    /// likely cause (e.g. the gains). None: no such check.
    pub max_deviation: Option<(f64, String)>,
}

/// The coupled histories, one sample at t = 0 and one after every macro step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ClosedLoopTrace {
    pub time: Vec<f64>,
    /// θ [rad] from the FE joint.
    pub angle: Vec<f64>,
    /// dθ/dt [rad/s].
    pub angular_velocity: Vec<f64>,
    /// The joint spring's moment on the lower arm [N m] (flexion +).
    pub joint_moment: Vec<f64>,
    /// The elbow damper's moment on the lower arm, −c·θ̇ [N m] (the joint's own
    /// damping, as the engine applied it at the sample).
    pub damper_moment: Vec<f64>,
    /// Controller outputs that acted on the FE arm over the step ending at `time`
    /// (at t = 0: the initial outputs).
    pub moment_demand: Vec<f64>,
    pub flexor_activation: Vec<f64>,
    pub extensor_activation: Vec<f64>,
    pub flexor_excitation: Vec<f64>,
    pub extensor_excitation: Vec<f64>,
    /// Per muscle (arm.json order), axial force [N].
    pub muscle_force: Vec<Vec<f64>>,
    /// Hand–handle spring force [N] (tension +), when the rig is built.
    pub rig_spring_force: Option<Vec<f64>>,
    pub macro_steps: u64,
    pub fe_steps: u64,
    /// Wall time in FE advances, in controller calls, in recording the trace and
    /// showing the state to the observer (mesh files), each timed on every eighth
    /// macro step and scaled to all (`PhaseClock`), and in total, read exactly [s].
    pub fe_time_s: f64,
    pub controller_time_s: f64,
    pub output_time_s: f64,
    pub wall_time_s: f64,
    /// The FE step's phases, if `MasterOptions::profile`.
    pub fe_profile: Option<StepProfile>,
    /// Why the run stopped before `MasterOptions::stop`, if it did: the FE model
    /// failed while advancing (an inverted element, a non-finite state, the energy
    /// balance), or the controller failed after the start (an FMI status other
    /// than fmi2OK or fmi2Warning, a call over the time limit, a non-finite
    /// output). The history above runs up to the last macro step it completed.
    pub stopped: Option<Stopped>,
    /// The contact elbow's samples (out-of-plane motion, contacts, ligaments),
    /// when the arm has one.
    pub elbow: Option<ElbowRecorder>,
    /// The largest energy-balance error and drift of the FE model at the samples
    /// (`fe::energy`: relative to the largest energy so far).
    pub energy_balance_error_max: f64,
    pub energy_drift_max: f64,
}

/// A failure that ended a run early ([`ClosedLoopTrace::stopped`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Stopped {
    /// When it was detected [s] (the FE model's time; for the controller, the
    /// time of the failing call).
    pub time: f64,
    /// The engine's message (it names the element, its part and the quantity), or
    /// the controller's (it names the FMU, the function and the status).
    pub message: String,
}

/// Runs the closed loop from t = 0 to `opts.stop` (the last macro step is shorter
/// if the stop time is not a multiple of H). The FE model must have been built
/// with the controller's initial activations (so t = 0 is consistent), and the
/// controller must be initialized at t = 0. If the FE model fails while advancing
/// (an inverted element, a non-finite state) or the controller fails after t = 0
/// (its step or its outputs), the run ends there and returns the history so far
/// with [`ClosedLoopTrace::stopped`] set; set-up and coupling failures, and the
/// controller's at t = 0, are errors.
pub fn run(
    fe: &FeArm,
    link: &mut dyn ControllerLink,
    opts: &MasterOptions,
) -> Result<ClosedLoopTrace, MasterError> {
    run_observed(fe, link, opts, &mut |_| Ok(()))
}

/// [`run`], showing the FE state to `observe` at t = 0 and after every macro step.
pub fn run_observed(
    fe: &FeArm,
    link: &mut dyn ControllerLink,
    opts: &MasterOptions,
    observe: &mut Observer,
) -> Result<ClosedLoopTrace, MasterError> {
    let h = opts.macro_step;
    if !(h.is_finite() && h > 0.0) {
        return Err(MasterError::Options(format!(
            "macro step {h} s must be > 0"
        )));
    }
    if !(opts.stop.is_finite() && opts.stop >= h) {
        return Err(MasterError::Options(format!(
            "stop time {} s must be at least one macro step ({h} s)",
            opts.stop
        )));
    }
    // Whole steps up to the stop time; a stop time that is not a multiple of H
    // (beyond round-off) gets one shorter last step, which the controller handles
    // (any h > 0 is allowed, docs/model.md §4 numerics).
    let whole = opts.stop / h;
    let n = if (whole - whole.round()).abs() <= 1e-9 * whole {
        whole.round() as u64
    } else {
        whole.ceil() as u64
    };
    let started = Instant::now();
    let fe_err = |time| move |source| MasterError::Fe { time, source };
    let link_name = link.describe();
    let ctl_err = |time: f64| {
        let link = link_name.clone();
        move |message| MasterError::Controller {
            link,
            time,
            message,
        }
    };
    let mut plant: Box<dyn Plant> = match opts.integrator {
        Integrator::Fe => {
            let mut sim = Simulation::new(&fe.model).map_err(fe_err(0.0))?;
            if opts.profile {
                sim.enable_profile();
            }
            Box::new(sim)
        }
        Integrator::Reduced => Box::new(ReducedSimulation::new(&fe.model).map_err(fe_err(0.0))?),
    };
    let sim = plant.as_mut();
    // Every column holds n + 1 samples: reserved once, not grown by doubling.
    let column = || Vec::with_capacity(n as usize + 1);
    let mut tr = ClosedLoopTrace {
        time: column(),
        angle: column(),
        angular_velocity: column(),
        joint_moment: column(),
        damper_moment: column(),
        moment_demand: column(),
        flexor_activation: column(),
        extensor_activation: column(),
        flexor_excitation: column(),
        extensor_excitation: column(),
        muscle_force: (0..fe.muscle_elements.len()).map(|_| column()).collect(),
        rig_spring_force: fe.rig.as_ref().map(|_| column()),
        elbow: sim.fe().and_then(|s| ElbowRecorder::new(fe, s)),
        ..ClosedLoopTrace::default()
    };
    let mut out = link.outputs().map_err(ctl_err(0.0))?;
    record(&mut tr, sim, fe, 0.0, &out).map_err(fe_err(0.0))?;
    let out_err = |time| move |message| MasterError::Output { time, message };
    observe(sim).map_err(out_err(0.0))?;
    let mut clock = PhaseClock::default();
    for k in 0..n {
        clock.start_step(k);
        let t = k as f64 * h;
        let t_next = if k + 1 == n {
            opts.stop
        } else {
            (k + 1) as f64 * h
        };
        let inputs = LinkInputs {
            elbow_angle: sim.elbow().map_err(fe_err(t))?.angle,
            elbow_angle_reference: opts.reference,
        };
        let stepped = link
            .do_step(t, t_next - t, inputs)
            .map_err(|m| (t, m))
            .and_then(|()| link.outputs().map_err(|m| (t_next, m)));
        clock.lap(CONTROLLER);
        out = match stepped {
            Ok(o) => o,
            Err((at, message)) => {
                // The controller failed mid-run (a status other than fmi2OK, a call
                // over the time limit, an output that is not a number): the FE
                // state and the history up to t are sound, so keep them (the
                // caller writes them, marked incomplete) and say who failed, where.
                tr.stopped = Some(Stopped {
                    time: at,
                    message: MasterError::Controller {
                        link: link_name.clone(),
                        time: at,
                        message,
                    }
                    .to_string(),
                });
                tr.macro_steps = k;
                break;
            }
        };
        if let Some(message) = non_finite_output(&out, t_next) {
            // Set on the muscles, a NaN would surface steps later as a
            // non-finite body state; named here, it is the controller's.
            tr.stopped = Some(Stopped { time: t, message });
            tr.macro_steps = k;
            break;
        }
        sim.set_activations(out.flexor_activation, out.extensor_activation)
            .map_err(fe_err(t))?;
        let advanced = sim.advance(t_next);
        clock.lap(FE);
        if let Err(e) = advanced {
            // A numerical failure of the model, not of the coupling: keep what was
            // computed (the caller writes it, marked incomplete) and say why.
            tr.stopped = Some(Stopped {
                time: sim.time(),
                message: e.to_string(),
            });
            tr.macro_steps = k;
            break;
        }
        record(&mut tr, sim, fe, t_next, &out).map_err(fe_err(t_next))?;
        observe(sim).map_err(out_err(t_next))?;
        clock.lap(OUTPUT);
        if let Some(message) = fault_in_sample(&tr, opts) {
            // The sample at t_next is kept: it shows the fault.
            tr.stopped = Some(Stopped {
                time: t_next,
                message,
            });
            tr.macro_steps = k + 1;
            break;
        }
    }
    tr.fe_profile = sim.fe().and_then(|s| s.profile().cloned());
    if tr.stopped.is_none() {
        tr.macro_steps = n;
    }
    [tr.controller_time_s, tr.fe_time_s, tr.output_time_s] = clock.totals(tr.macro_steps);
    tr.fe_steps = sim.steps();
    tr.wall_time_s = started.elapsed().as_secs_f64();
    Ok(tr)
}

const CONTROLLER: usize = 0;
const FE: usize = 1;
const OUTPUT: usize = 2;
/// Every how many macro steps [`PhaseClock`] times the phases.
const SPLIT_EVERY: u64 = 8;

/// Where a run's macro steps spend their wall time (the controller, the arm's
/// advance, the record and the observer), timed on every [`SPLIT_EVERY`]-th
/// macro step and scaled to all of them. A clock reading costs about 30 ns on a
/// virtual machine: three per macro step were 7 % of a macro step of the arm in
/// reduced coordinates. The run's own wall time is read exactly.
#[derive(Default)]
struct PhaseClock {
    mark: Option<Instant>,
    laps: usize,
    sums: [f64; 3],
    timed: u64,
}

impl PhaseClock {
    fn start_step(&mut self, k: u64) {
        self.laps = 0;
        self.mark = (k % SPLIT_EVERY == 0).then(Instant::now);
    }

    /// Ends `phase` of a timed step (the phases come in order).
    fn lap(&mut self, phase: usize) {
        if let Some(mark) = self.mark {
            let now = Instant::now();
            self.sums[phase] += (now - mark).as_secs_f64();
            self.mark = Some(now);
            self.laps += 1;
            if phase == OUTPUT && self.laps == 3 {
                self.timed += 1;
            }
        }
    }

    /// The three phases' totals over `steps` macro steps [s].
    fn totals(&self, steps: u64) -> [f64; 3] {
        let scale = if self.timed > 0 {
            steps as f64 / self.timed as f64
        } else {
            0.0
        };
        self.sums.map(|s| s * scale)
    }
}

/// The first controller output that is not finite, named with its value.
fn non_finite_output(out: &LinkOutputs, t: f64) -> Option<String> {
    let outputs = [
        ("flexor_activation", out.flexor_activation),
        ("extensor_activation", out.extensor_activation),
        ("moment_demand", out.moment_demand),
        ("flexor_excitation", out.flexor_excitation),
        ("extensor_excitation", out.extensor_excitation),
    ];
    outputs
        .iter()
        .find(|(_, v)| !v.is_finite())
        .map(|(name, v)| {
            format!("t = {t:.6e} s: the controller's output {name} = {v} is not finite")
        })
}

/// What is wrong with the newest sample, if anything: a muscle force that is not
/// finite (the first, by name), or an elbow angle further from the reference
/// than `opts.max_deviation`.
fn fault_in_sample(tr: &ClosedLoopTrace, opts: &MasterOptions) -> Option<String> {
    let k = tr.time.len() - 1;
    let t = tr.time[k];
    for (m, forces) in tr.muscle_force.iter().enumerate() {
        if !forces[k].is_finite() {
            return Some(format!(
                "t = {t:.6e} s: muscle {m}'s force = {} N is not finite",
                forces[k]
            ));
        }
    }
    let theta = tr.angle[k];
    if let Some((max, cause)) = &opts.max_deviation {
        let off = theta - opts.reference;
        if !theta.is_finite() || off.abs() > *max {
            return Some(format!(
                "t = {t:.6e} s: the elbow angle diverged: {:.2}° is {:.2}° from the \
                 reference {:.2}° (more than the {:.1}° allowed); likely cause: {cause}",
                theta.to_degrees(),
                off.abs().to_degrees(),
                opts.reference.to_degrees(),
                max.to_degrees()
            ));
        }
    }
    None
}

fn record(
    tr: &mut ClosedLoopTrace,
    sim: &mut dyn Plant,
    fe: &FeArm,
    t: f64,
    out: &LinkOutputs,
) -> Result<(), SimError> {
    let joint = sim.elbow()?;
    tr.time.push(t);
    tr.angle.push(joint.angle);
    tr.angular_velocity.push(joint.angular_velocity);
    // The spring alone: the damper's part is its own column (ClosedLoopColumns).
    tr.joint_moment.push(-joint.spring_moment);
    tr.damper_moment.push(-joint.damping_moment);
    tr.moment_demand.push(out.moment_demand);
    tr.flexor_activation.push(out.flexor_activation);
    tr.extensor_activation.push(out.extensor_activation);
    tr.flexor_excitation.push(out.flexor_excitation);
    tr.extensor_excitation.push(out.extensor_excitation);
    sim.each_element_force(&fe.muscle_elements, &mut |i, f| tr.muscle_force[i].push(f))?;
    if let (Some(rig), Some(f)) = (&fe.rig, tr.rig_spring_force.as_mut()) {
        f.push(sim.element_force(rig.spring_element)?);
    }
    if let (Some(e), Some(sim)) = (tr.elbow.as_mut(), sim.fe()) {
        e.record(sim)?;
    }
    let energies = sim.energies();
    tr.energy_balance_error_max = tr.energy_balance_error_max.max(energies.balance_error);
    tr.energy_drift_max = tr.energy_drift_max.max(energies.drift);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::fe_model::{self, ElbowDrive, FeArmOptions};
    use crate::arm::ArmModel;

    /// A controller with constant outputs whose step number `fail_at` fails with
    /// `message`, as the FMU link reports an FMI status (here fmi2Pending, which no
    /// pythonfmu slave can return).
    struct Failing {
        steps: usize,
        fail_at: usize,
        message: &'static str,
    }

    impl ControllerLink for Failing {
        fn describe(&self) -> String {
            "fmu fake.fmu".into()
        }
        fn outputs(&mut self) -> Result<LinkOutputs, String> {
            Ok(LinkOutputs {
                flexor_activation: 0.03,
                extensor_activation: 0.05,
                moment_demand: 0.0,
                flexor_excitation: 0.03,
                extensor_excitation: 0.05,
            })
        }
        fn do_step(&mut self, _time: f64, _h: f64, _inputs: LinkInputs) -> Result<(), String> {
            self.steps += 1;
            if self.steps == self.fail_at + 1 {
                return Err(self.message.into());
            }
            Ok(())
        }
    }

    #[test]
    fn a_controller_failing_mid_run_ends_it_with_the_history_so_far() {
        let arm = ArmModel::bundled().unwrap();
        let fe = fe_model::build(
            &arm,
            &FeArmOptions {
                drive: ElbowDrive::Free {
                    initial_angle: arm.theta0(),
                },
                flexor_activation: 0.03,
                extensor_activation: 0.05,
                ..FeArmOptions::default()
            },
        )
        .unwrap();
        let message = "fmi2DoStep of instance \"armsim-controller\" returned fmi2Pending";
        let mut link = Failing {
            steps: 0,
            fail_at: 20,
            message,
        };
        let opts = MasterOptions {
            macro_step: 1e-3,
            stop: 0.05,
            reference: arm.theta0(),
            profile: false,
            integrator: Integrator::Fe,
            max_deviation: None,
        };
        let tr = run(&fe, &mut link, &opts).expect("a failure mid-run is not an error");
        // Steps 0..19 went through; step 20, from t = 20 ms, failed: the samples
        // are t = 0 and the ends of the 20 steps, the last at 20 ms.
        let stopped = tr.stopped.as_ref().expect("stopped");
        assert_eq!(tr.macro_steps, 20);
        assert_eq!(tr.time.len(), 21);
        assert!((tr.time[20] - 0.020).abs() < 1e-12 && (stopped.time - 0.020).abs() < 1e-12);
        assert_eq!(
            stopped.message,
            format!(
                "controller (fmu fake.fmu) at t = {} s: {message}",
                20.0 * 1e-3
            )
        );
        // Every column has one value per sample: the history is whole.
        assert!(tr.muscle_force.iter().all(|f| f.len() == 21));
        assert_eq!(tr.flexor_activation.len(), 21);
    }
}
