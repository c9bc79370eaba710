//! The parameters a fit can identify, by name, and how each one reaches the closed
//! loop: the scenario's own fields (the gains, the extensor co-contraction, the elbow
//! damper) are set on a copy of the [`ClosedLoopScenario`]; the controller's time
//! constants and delay are set on the [`controller::Params`] that
//! [`closed_loop::run_with`](crate::scenario::closed_loop::run_with) passes through
//! its `adjust` hook. Either way the run is the one `armsim run` makes.
//!
//! The scenario's fields go through the scenario rather than the controller's
//! parameters because the arm derives more from them: c_e also sets the balanced
//! flexor share c_f (`closed_loop::controller_params`), and the damper is a joint of
//! the FE arm, not a controller parameter.

use crate::scenario::ClosedLoopScenario;

/// Where a parameter lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Target {
    Kp,
    Ki,
    Kd,
    ExtensorCocontraction,
    ElbowDamping,
    /// A field of `controller::Params`, by its name in `controller::PARAMETERS`.
    Controller(&'static str),
}

/// One parameter a fit can identify.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitParameter {
    /// Its name on the command line and in `fit.json`.
    pub name: &'static str,
    /// Unit, for messages and the docs.
    pub unit: &'static str,
    /// The bounds used when `--bounds` does not name it.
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
) -> FitParameter {
    FitParameter {
        name,
        unit,
        default_bounds,
        min,
        lower_open,
        max,
        target,
    }
}

/// Every parameter a fit can identify. The default bounds span the values of
/// Table 3 (kp up to 34, ki up to 97, kd up to 5.3) and Table 2 (time constants
/// 4.4–35 ms, delay 34 ms) with room on either side.
pub const FIT_PARAMETERS: [FitParameter; 10] = [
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
    FIT_PARAMETERS
        .iter()
        .map(|p| p.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The parameter called `name`; the error names it and lists the known ones.
pub fn lookup(name: &str) -> Result<FitParameter, String> {
    FIT_PARAMETERS
        .iter()
        .find(|p| p.name == name)
        .copied()
        .ok_or_else(|| {
            format!(
                "unknown parameter {name:?}: a fit can identify {}",
                known_names()
            )
        })
}

impl FitParameter {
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

    /// This parameter's value in the scenario and controller parameters a run would
    /// use (the start of a fit, when not given).
    pub fn get(&self, s: &ClosedLoopScenario, c: &controller::Params) -> f64 {
        match self.target {
            Target::Kp => s.gains.kp,
            Target::Ki => s.gains.ki,
            Target::Kd => s.gains.kd,
            Target::ExtensorCocontraction => s.extensor_cocontraction,
            Target::ElbowDamping => s.elbow_damping_nms_per_rad,
            Target::Controller(field) => controller_field(field).get(c),
        }
    }

    /// Sets the parameter on the scenario (scenario fields).
    pub(crate) fn set_on_scenario(&self, s: &mut ClosedLoopScenario, value: f64) {
        match self.target {
            Target::Kp => s.gains.kp = value,
            Target::Ki => s.gains.ki = value,
            Target::Kd => s.gains.kd = value,
            Target::ExtensorCocontraction => s.extensor_cocontraction = value,
            Target::ElbowDamping => s.elbow_damping_nms_per_rad = value,
            Target::Controller(_) => {}
        }
    }

    /// Sets the parameter on the controller's parameters (controller fields).
    pub(crate) fn set_on_controller(&self, c: &mut controller::Params, value: f64) {
        if let Target::Controller(field) = self.target {
            controller_field(field).set(c, value);
        }
    }
}

fn controller_field(name: &str) -> controller::Parameter {
    *controller::PARAMETERS
        .iter()
        .find(|p| p.name == name)
        .expect("FIT_PARAMETERS names fields of controller::PARAMETERS")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_controller_target_is_a_controller_parameter() {
        // A typo in FIT_PARAMETERS would only panic when that parameter is fitted.
        for fp in FIT_PARAMETERS {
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
        let ce = lookup("extensor_cocontraction").unwrap();
        assert!(ce.check_bounds(0.0, 2.0).unwrap_err().contains("<= 1"));
    }

    #[test]
    fn setting_a_parameter_reaches_the_run_and_reads_back() {
        let mut s = ClosedLoopScenario::table3(32).unwrap();
        let mut c = controller::Params::default();
        for (i, fp) in FIT_PARAMETERS.iter().enumerate() {
            let v = 0.001 * (i + 1) as f64;
            fp.set_on_scenario(&mut s, v);
            fp.set_on_controller(&mut c, v);
            assert_eq!(fp.get(&s, &c), v, "{}", fp.name);
        }
    }
}
