//! The closed-loop parameters by name, shared by `armsim fit` (the ones it
//! identifies, docs/fit.md) and `armsim sweep` (the ones it varies, docs/sweeps.md),
//! so the two commands mean the same thing by `kp` or `t_de`, and how each one
//! reaches the closed loop: the scenario's own fields (the gains, the extensor
//! co-contraction, the elbow damper, the rig's pulse) are set on a copy of the
//! [`ClosedLoopScenario`]; the controller's time constants and delay are set on the
//! [`controller::Params`] that
//! [`closed_loop::run_with`](crate::scenario::closed_loop::run_with) passes through
//! its `adjust` hook. Either way the run is the one `armsim run` makes.
//!
//! The muscles' σ_max (`sigma_max`, both groups) is the arm's data
//! (`solver/data/arm.json`), from which the arm also derives the capacities M_f and
//! M_e the controller scales by: it is set on a copy of the arm ([`arm_with`]), so
//! the muscles and the capacities change together. The other material constants are
//! not here: `armsim --arm FILE` runs a whole study or fit on another arm.
//!
//! The scenario's fields go through the scenario rather than the controller's
//! parameters because the arm derives more from them: c_e also sets the balanced
//! flexor share c_f (`closed_loop::controller_params`), and the damper is a joint of
//! the FE arm, not a controller parameter.

use crate::arm::ArmModel;
use crate::scenario::ClosedLoopScenario;

/// Where a parameter lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Target {
    Kp,
    Ki,
    Kd,
    ExtensorCocontraction,
    ElbowDamping,
    PulsePeak,
    PulseDuration,
    /// σ_max of both muscle groups' material, on a copy of the arm.
    SigmaMax,
    /// A field of `controller::Params`, by its name in `controller::PARAMETERS`.
    Controller(&'static str),
}

/// One closed-loop parameter, by name.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Parameter {
    /// Its name on the command line, in `fit.json`, in a study file and as a
    /// column of `sweep.csv`.
    pub name: &'static str,
    /// Unit, for messages and the docs.
    pub unit: &'static str,
    /// The bounds a fit uses when `--bounds` does not name it.
    pub default_bounds: (f64, f64),
    /// The smallest value the model accepts (inclusive unless `lower_open`): a bound
    /// below it is refused by name.
    pub min: f64,
    /// The model needs the value strictly above `min` (time constants).
    pub lower_open: bool,
    /// The largest value the model accepts, if any (a share is at most 1).
    pub max: Option<f64>,
    target: Target,
}

const fn p(
    name: &'static str,
    unit: &'static str,
    default_bounds: (f64, f64),
    min: f64,
    lower_open: bool,
    max: Option<f64>,
    target: Target,
) -> Parameter {
    Parameter {
        name,
        unit,
        default_bounds,
        min,
        lower_open,
        max,
        target,
    }
}

/// Every parameter. The default bounds span the values of Table 3 (kp up to 34, ki
/// up to 97, kd up to 5.3), Table 2 (time constants 4.4–35 ms, delay 34 ms) and the
/// rig (a 15 N, 80 ms pulse, docs/model.md §6) with room on either side.
pub const PARAMETERS: [Parameter; 13] = [
    p("kp", "N m/rad", (0.0, 100.0), 0.0, false, None, Target::Kp),
    p(
        "ki",
        "N m/(rad s)",
        (0.0, 200.0),
        0.0,
        false,
        None,
        Target::Ki,
    ),
    p("kd", "N m s/rad", (0.0, 20.0), 0.0, false, None, Target::Kd),
    p(
        "extensor_cocontraction",
        "-",
        (0.0, 0.5),
        0.0,
        false,
        Some(1.0),
        Target::ExtensorCocontraction,
    ),
    p(
        "elbow_damping",
        "N m s/rad",
        (0.0, 10.0),
        0.0,
        false,
        None,
        Target::ElbowDamping,
    ),
    // The rig's pulse (pulse loads only): a negative peak pushes the other way.
    p(
        "pulse_peak_n",
        "N",
        (0.0, 50.0),
        f64::NEG_INFINITY,
        false,
        None,
        Target::PulsePeak,
    ),
    p(
        "pulse_duration_s",
        "s",
        (0.01, 0.5),
        0.0,
        true,
        None,
        Target::PulseDuration,
    ),
    // The arm's 0.5 MPa (docs/arm-model.md) within a factor of five either way.
    p(
        "sigma_max",
        "Pa",
        (0.1e6, 2.5e6),
        0.0,
        true,
        None,
        Target::SigmaMax,
    ),
    p(
        "t_de",
        "s",
        (0.0, 0.1),
        0.0,
        false,
        None,
        Target::Controller("t_de"),
    ),
    p(
        "t_f",
        "s",
        (1e-4, 0.05),
        0.0,
        true,
        None,
        Target::Controller("t_f"),
    ),
    p(
        "t_ne",
        "s",
        (1e-3, 0.2),
        0.0,
        true,
        None,
        Target::Controller("t_ne"),
    ),
    p(
        "t_naa",
        "s",
        (1e-3, 0.1),
        0.0,
        true,
        None,
        Target::Controller("t_naa"),
    ),
    p(
        "t_nad",
        "s",
        (1e-3, 0.2),
        0.0,
        true,
        None,
        Target::Controller("t_nad"),
    ),
];

/// The names, for messages: "kp, ki, kd, ...".
pub fn known_names() -> String {
    PARAMETERS
        .iter()
        .map(|p| p.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The parameter called `name`; the error names it and lists the known ones.
pub fn lookup(name: &str) -> Result<Parameter, String> {
    PARAMETERS
        .iter()
        .find(|p| p.name == name)
        .copied()
        .ok_or_else(|| {
            format!(
                "unknown parameter {name:?}: the closed-loop parameters are {}",
                known_names()
            )
        })
}

impl Parameter {
    /// Checks bounds `lo:hi` against the model's domain; the message names the
    /// parameter.
    pub fn check_bounds(&self, lo: f64, hi: f64) -> Result<(), String> {
        let name = self.name;
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(format!("{name}={lo}:{hi}: bounds must be finite"));
        }
        if lo >= hi {
            return Err(format!(
                "{name}={lo}:{hi}: the lower bound must be below the upper one"
            ));
        }
        if lo < self.min || (self.lower_open && lo <= self.min) {
            let rel = if self.lower_open { ">" } else { ">=" };
            return Err(format!(
                "{name}={lo}:{hi}: {name} must be {rel} {} ({})",
                self.min, self.unit
            ));
        }
        if let Some(max) = self.max {
            if hi > max {
                return Err(format!("{name}={lo}:{hi}: {name} must be <= {max}"));
            }
        }
        Ok(())
    }

    /// Checks one value against the model's domain (a sweep's values); the message
    /// names the parameter.
    pub fn check_value(&self, v: f64) -> Result<(), String> {
        let name = self.name;
        if !v.is_finite() {
            return Err(format!("{name} = {v}: must be finite"));
        }
        if v < self.min || (self.lower_open && v <= self.min) {
            let rel = if self.lower_open { ">" } else { ">=" };
            return Err(format!(
                "{name} = {v}: {name} must be {rel} {} ({})",
                self.min, self.unit
            ));
        }
        if let Some(max) = self.max {
            if v > max {
                return Err(format!("{name} = {v}: {name} must be <= {max}"));
            }
        }
        Ok(())
    }

    /// Whether the parameter means anything for this scenario: the pulse's only
    /// with the rig's pulse (under gravity it would be silently ignored).
    pub fn check_applies(&self, s: &ClosedLoopScenario) -> Result<(), String> {
        let pulse = matches!(self.target, Target::PulsePeak | Target::PulseDuration);
        if pulse && s.load != crate::scenario::ClosedLoopLoad::Pulse {
            return Err(format!(
                "{}: the scenario's load is gravity, which has no pulse",
                self.name
            ));
        }
        Ok(())
    }

    /// This parameter's value in the arm, scenario and controller parameters a run
    /// would use (the start of a fit, when not given).
    pub fn get(&self, arm: &ArmModel, s: &ClosedLoopScenario, c: &controller::Params) -> f64 {
        match self.target {
            Target::SigmaMax => arm.data().muscle_material.flexor.sigma_max,
            Target::Kp => s.gains.kp,
            Target::Ki => s.gains.ki,
            Target::Kd => s.gains.kd,
            Target::ExtensorCocontraction => s.extensor_cocontraction,
            Target::ElbowDamping => s.elbow_damping_nms_per_rad,
            Target::PulsePeak => s.pulse_peak_n,
            Target::PulseDuration => s.pulse_duration_s,
            Target::Controller(field) => controller_field(field).get(c),
        }
    }

    /// Sets the parameter on the scenario (scenario fields).
    pub fn set_on_scenario(&self, s: &mut ClosedLoopScenario, value: f64) {
        match self.target {
            Target::Kp => s.gains.kp = value,
            Target::Ki => s.gains.ki = value,
            Target::Kd => s.gains.kd = value,
            Target::ExtensorCocontraction => s.extensor_cocontraction = value,
            Target::ElbowDamping => s.elbow_damping_nms_per_rad = value,
            Target::PulsePeak => s.pulse_peak_n = value,
            Target::PulseDuration => s.pulse_duration_s = value,
            Target::SigmaMax | Target::Controller(_) => {}
        }
    }

    /// Sets the parameter on the controller's parameters (controller fields).
    pub fn set_on_controller(&self, c: &mut controller::Params, value: f64) {
        if let Target::Controller(field) = self.target {
            controller_field(field).set(c, value);
        }
    }
}

/// The arm a run with these values needs: a copy of `arm` with σ_max set on both
/// muscle groups when `sigma_max` is among them (validated like any arm, so a bad
/// value is an error naming it), else None (the run uses `arm` itself).
pub fn arm_with<'a>(
    arm: &ArmModel,
    values: impl IntoIterator<Item = (&'a Parameter, f64)>,
) -> Result<Option<ArmModel>, String> {
    let mut data = None;
    for (p, v) in values {
        if p.target == Target::SigmaMax {
            let d = data.get_or_insert_with(|| arm.data().clone());
            d.muscle_material.flexor.sigma_max = v;
            d.muscle_material.extensor.sigma_max = v;
        }
    }
    data.map(|d| {
        let sigma = d.muscle_material.flexor.sigma_max;
        ArmModel::from_data(d, &format!("the arm with sigma_max = {sigma} Pa"))
            .map_err(|e| e.to_string())
    })
    .transpose()
}

fn controller_field(name: &str) -> controller::Parameter {
    *controller::PARAMETERS
        .iter()
        .find(|p| p.name == name)
        .expect("PARAMETERS names fields of controller::PARAMETERS")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_controller_target_is_a_controller_parameter() {
        // A typo in PARAMETERS would only panic when that parameter is fitted.
        for fp in PARAMETERS {
            if let Target::Controller(field) = fp.target {
                assert!(controller::PARAMETERS.iter().any(|p| p.name == field));
            }
            let (lo, hi) = fp.default_bounds;
            fp.check_bounds(lo, hi).unwrap();
        }
    }

    #[test]
    fn bad_names_and_bounds_are_refused_by_name() {
        let e = lookup("kq").unwrap_err();
        assert!(e.contains("\"kq\"") && e.contains("kp, ki, kd"), "{e}");
        let kp = lookup("kp").unwrap();
        assert!(kp.check_bounds(-1.0, 10.0).unwrap_err().contains(">= 0"));
        assert!(kp.check_bounds(5.0, 5.0).unwrap_err().contains("below"));
        let tf = lookup("t_f").unwrap();
        assert!(tf.check_bounds(0.0, 0.01).unwrap_err().contains("> 0"));
        assert!(tf.check_value(0.0).unwrap_err().contains("> 0"));
        tf.check_value(0.01).unwrap();
        assert!(kp.check_value(-0.5).unwrap_err().contains(">= 0"));
        assert!(kp.check_value(f64::NAN).unwrap_err().contains("finite"));
        let ce = lookup("extensor_cocontraction").unwrap();
        assert!(ce.check_bounds(0.0, 2.0).unwrap_err().contains("<= 1"));
        assert!(ce.check_value(1.5).unwrap_err().contains("<= 1"));
        // Simulation 27 is the gravity load: no pulse to size.
        let gravity = ClosedLoopScenario::table3(27).unwrap();
        let peak = lookup("pulse_peak_n").unwrap();
        assert!(peak
            .check_applies(&gravity)
            .unwrap_err()
            .contains("gravity"));
        peak.check_applies(&ClosedLoopScenario::table3(32).unwrap())
            .unwrap();
    }

    #[test]
    fn setting_a_parameter_reaches_the_run_and_reads_back() {
        let mut s = ClosedLoopScenario::table3(32).unwrap();
        let mut c = controller::Params::default();
        let bundled = ArmModel::bundled().unwrap();
        for (i, fp) in PARAMETERS.iter().enumerate() {
            let v = 0.001 * (i + 1) as f64;
            fp.set_on_scenario(&mut s, v);
            fp.set_on_controller(&mut c, v);
            let arm = arm_with(&bundled, [(fp, v)]).unwrap();
            // Only σ_max needs an arm of its own.
            assert_eq!(arm.is_some(), fp.name == "sigma_max", "{}", fp.name);
            let arm = arm.unwrap_or_else(|| bundled.clone());
            assert_eq!(fp.get(&arm, &s, &c), v, "{}", fp.name);
        }
    }

    #[test]
    fn sigma_max_scales_both_groups_and_the_capacities_with_them() {
        // Every active moment is a σ_max · PCSA · f_l · r sum (docs/model.md): twice
        // σ_max gives twice M_f and M_e; the extensor's material changes too.
        let arm = ArmModel::bundled().unwrap();
        let s0 = arm.data().muscle_material.flexor.sigma_max;
        let p = lookup("sigma_max").unwrap();
        let twice = arm_with(&arm, [(&p, 2.0 * s0)]).unwrap().unwrap();
        assert_eq!(twice.data().muscle_material.extensor.sigma_max, 2.0 * s0);
        let (a, b) = (arm.capacities(0.05), twice.capacities(0.05));
        assert!((b.m_f / a.m_f - 2.0).abs() < 1e-12, "{a:?} {b:?}");
        assert!((b.m_e / a.m_e - 2.0).abs() < 1e-12, "{a:?} {b:?}");
    }
}
