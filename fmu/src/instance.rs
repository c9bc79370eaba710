//! One FMU instance: the variables of the model description mapped onto the
//! `controller` crate, and the FMI 2.0 co-simulation state machine driven by the entry
//! points in `ffi.rs`; where the simulation stands is the instance's [`SlaveState`].
//! Everything here is safe Rust; errors are messages that the FFI layer logs and turns
//! into fmi2Error.

use controller::{Controller, Inputs, Outputs, Parameter, Params, PARAMETERS};

use crate::logger::Logger;
use crate::model_description::{Causality, Var, Variability, VariableInfo, VARIABLES};
use crate::states::State;

/// The state of the co-simulation slave: everything that defines where a simulation
/// stands, and so exactly what an FMU state (fmi2GetFMUstate, a serialized state)
/// captures. The rest of an [`Instance`], logger, instance name and master's
/// environment, belongs to the instance and is deliberately not part of it, as in the
/// Reference-FMUs.
#[derive(Clone, Debug)]
pub struct SlaveState {
    /// Position in the FMI state machine.
    pub state: State,
    /// Parameter values (set, or start values); validated at exitInitializationMode.
    pub params: Params,
    /// Last values set for the two inputs (start values until the master sets them).
    pub elbow_angle: f64,
    pub elbow_angle_reference: f64,
    /// From fmi2SetupExperiment (default 0 / none).
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// The FMU's communication time: start time, then currentCommunicationPoint + h of
    /// the last step. Kept apart from the controller's own clock so that the master's
    /// arithmetic of communication points, not a sum of steps, defines it.
    pub time: f64,
    /// Exists from exitInitializationMode on.
    pub controller: Option<Controller>,
}

/// Relative tolerance on the communication point (times max(1, |t|)): loose enough for
/// masters that accumulate t += h, tight enough to catch a skipped or repeated step.
pub const TIME_TOLERANCE: f64 = 1e-9;

fn start_value(var: Var) -> f64 {
    // build.rs guarantees inputs and parameters have a start (the XML requires it for
    // them); 0.0 only for calculated outputs, which never read it.
    var.info().start.unwrap_or(0.0)
}

/// Parameters with the start values of the model description.
pub fn start_params() -> Params {
    let mut p = Params::default();
    for info in VARIABLES.iter() {
        if let Some(parameter) = parameter_of(info) {
            parameter.set(&mut p, start_value(info.var));
        }
    }
    p
}

/// The entry of `controller::PARAMETERS` behind a parameter variable; `None` for inputs
/// and outputs. Looked up by name because the table carries the XML's names;
/// `tests::parameter_variables_and_table_entries_correspond` proves that each parameter
/// variable finds exactly one.
fn parameter_of(info: &VariableInfo) -> Option<&'static Parameter> {
    if info.causality != Causality::Parameter {
        return None;
    }
    PARAMETERS.iter().find(|p| p.name == info.name)
}

fn output_value(o: &Outputs, var: Var) -> Option<f64> {
    Some(match var {
        Var::FlexorActivation => o.flexor_activation,
        Var::ExtensorActivation => o.extensor_activation,
        Var::MomentDemand => o.moment_demand,
        Var::FlexorExcitation => o.flexor_excitation,
        Var::ExtensorExcitation => o.extensor_excitation,
        Var::DelayedElbowAngle => o.delayed_elbow_angle,
        _ => return None,
    })
}

impl Default for SlaveState {
    fn default() -> Self {
        SlaveState::new()
    }
}

impl SlaveState {
    /// The state right after fmi2Instantiate (and fmi2Reset): start values everywhere.
    pub fn new() -> SlaveState {
        SlaveState {
            state: State::Instantiated,
            params: start_params(),
            elbow_angle: start_value(Var::ElbowAngle),
            elbow_angle_reference: start_value(Var::ElbowAngleReference),
            start_time: 0.0,
            stop_time: None,
            time: 0.0,
            controller: None,
        }
    }

    fn inputs(&self) -> Inputs {
        Inputs {
            elbow_angle: self.elbow_angle,
            elbow_angle_reference: self.elbow_angle_reference,
        }
    }

    /// Outputs: those of the running controller, or, during initialization (before the
    /// controller exists), those a controller started now from the current values has.
    fn outputs(&self) -> Result<Outputs, String> {
        match &self.controller {
            Some(c) => Ok(c.outputs()),
            None => {
                self.params
                    .validate()
                    .map_err(|e| format!("invalid parameter: {e}"))?;
                Controller::new(self.params.clone(), self.start_time, self.inputs())
                    .map(|c| c.outputs())
                    .map_err(|e| format!("cannot compute the initial outputs: {e}"))
            }
        }
    }

    /// fmi2GetReal for a batch; all or nothing.
    pub fn get_reals(&self, vrs: &[u32], values: &mut [f64]) -> Result<(), String> {
        let mut outputs: Option<Outputs> = None;
        for (vr, slot) in vrs.iter().zip(values.iter_mut()) {
            let var = Var::from_vr(*vr).ok_or_else(|| format!("unknown value reference {vr}"))?;
            *slot = if let Some(parameter) = parameter_of(var.info()) {
                parameter.get(&self.params)
            } else {
                match var {
                    Var::ElbowAngle => self.elbow_angle,
                    Var::ElbowAngleReference => self.elbow_angle_reference,
                    _ => {
                        if outputs.is_none() {
                            outputs = Some(self.outputs()?);
                        }
                        let o = outputs.as_ref().ok_or("outputs unavailable")?;
                        output_value(o, var)
                            .ok_or_else(|| format!("{} has no value", var.info().name))?
                    }
                }
            };
        }
        Ok(())
    }

    /// fmi2SetReal for a batch; all or nothing (checked on a copy, committed at the end).
    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        // Copied at the first parameter only: a master sets its two inputs every
        // communication step, and a copy of the parameters costs more than that.
        let mut next_params: Option<Params> = None;
        let mut next_angle = self.elbow_angle;
        let mut next_reference = self.elbow_angle_reference;
        let mut gains_changed = false;
        for (vr, &value) in vrs.iter().zip(values.iter()) {
            let var = Var::from_vr(*vr).ok_or_else(|| format!("unknown value reference {vr}"))?;
            let info = var.info();
            if !value.is_finite() {
                return Err(format!("{} = {value}: not a finite number", info.name));
            }
            match info.causality {
                Causality::Input => match var {
                    Var::ElbowAngle => next_angle = value,
                    Var::ElbowAngleReference => next_reference = value,
                    _ => return Err(format!("{} is an input without a mapping", info.name)),
                },
                Causality::Parameter => {
                    let before_init =
                        matches!(self.state, State::Instantiated | State::InitializationMode);
                    if !before_init && info.variability != Variability::Tunable {
                        return Err(format!(
                            "{} is a fixed parameter: it can be set only before fmi2ExitInitializationMode",
                            info.name
                        ));
                    }
                    let parameter = parameter_of(info).ok_or_else(|| {
                        format!("{} has no entry in controller::PARAMETERS", info.name)
                    })?;
                    parameter.set(
                        next_params.get_or_insert_with(|| self.params.clone()),
                        value,
                    );
                    gains_changed |= info.variability == Variability::Tunable;
                }
                Causality::Output | Causality::Local => {
                    return Err(format!("{} is an output: it cannot be set", info.name));
                }
            }
        }
        if let Some(p) = next_params.as_ref().filter(|_| gains_changed) {
            if let Some(c) = self.controller.as_mut() {
                c.set_gains(p.kp, p.ki, p.kd)
                    .map_err(|e| format!("invalid parameter: {e}"))?;
            }
        }
        if let Some(p) = next_params {
            self.params = p;
        }
        self.elbow_angle = next_angle;
        self.elbow_angle_reference = next_reference;
        Ok(())
    }

    pub fn setup_experiment(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), String> {
        if !start_time.is_finite() {
            return Err(format!("startTime = {start_time}: not a finite number"));
        }
        if let Some(stop) = stop_time {
            if !stop.is_finite() || stop < start_time {
                return Err(format!(
                    "stopTime = {stop}: must be finite and >= startTime = {start_time}"
                ));
            }
        }
        self.start_time = start_time;
        self.stop_time = stop_time;
        self.time = start_time;
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) {
        self.time = self.start_time;
        self.state = State::InitializationMode;
    }

    /// Validates the parameters and starts the controller at rest at the reference.
    pub fn exit_initialization_mode(&mut self) -> Result<(), String> {
        self.params
            .validate()
            .map_err(|e| format!("invalid parameter: {e}"))?;
        let c = Controller::new(self.params.clone(), self.start_time, self.inputs())
            .map_err(|e| format!("cannot start the controller: {e}"))?;
        self.controller = Some(c);
        self.time = self.start_time;
        self.state = State::StepComplete;
        Ok(())
    }

    /// fmi2DoStep: checks the communication point, the step size and the stop time,
    /// then advances the controller by `h` with the inputs last set.
    pub fn do_step(&mut self, communication_point: f64, h: f64) -> Result<(), String> {
        if !(h.is_finite() && h > 0.0) {
            return Err(format!(
                "communicationStepSize = {h}: must be finite and > 0"
            ));
        }
        let tolerance = TIME_TOLERANCE * self.time.abs().max(1.0);
        if !communication_point.is_finite() || (communication_point - self.time).abs() > tolerance {
            return Err(format!(
                "currentCommunicationPoint = {communication_point} does not match the FMU's time {}",
                self.time
            ));
        }
        // The controller's clock is the sum of its steps; checking the communication
        // point against it too keeps the two clocks within one tolerance of each other
        // (otherwise a master off by the tolerance at every step could drive them
        // apart without bound), an invariant a restored state is checked against.
        if let Some(c) = &self.controller {
            if (communication_point - c.time()).abs() > tolerance {
                return Err(format!(
                    "currentCommunicationPoint = {communication_point} does not match the controller's time {}",
                    c.time()
                ));
            }
        }
        let next_time = communication_point + h;
        if let Some(stop) = self.stop_time {
            if next_time > stop + TIME_TOLERANCE * stop.abs().max(1.0) {
                return Err(format!(
                    "step to t = {next_time} goes past stopTime = {stop}"
                ));
            }
        }
        let inputs = self.inputs();
        let c = self
            .controller
            .as_mut()
            .ok_or("no controller: the FMU is not initialized")?;
        c.do_step(inputs, h)
            .map_err(|e| format!("controller step from t = {communication_point} failed: {e}"))?;
        self.time = next_time;
        Ok(())
    }
}

/// The object behind an `fmi2Component` (reached through `handles`, never through the
/// master's pointer value itself).
pub struct Instance {
    pub logger: Logger,
    pub slave_state: SlaveState,
}

impl Instance {
    pub fn new(logger: Logger) -> Instance {
        Instance {
            logger,
            slave_state: SlaveState::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const VR_ANGLE: u32 = Var::ElbowAngle.info().value_reference;
    const VR_KP: u32 = Var::Kp.info().value_reference;
    const VR_TDE: u32 = Var::TDe.info().value_reference;
    const VR_FLEX: u32 = Var::FlexorActivation.info().value_reference;

    fn running() -> SlaveState {
        let mut c = SlaveState::new();
        c.setup_experiment(0.0, None).expect("setup");
        c.enter_initialization_mode();
        c.exit_initialization_mode().expect("init");
        c
    }

    /// The XML's start values are the controller crate's defaults: the FMU and the crate
    /// agree on the model out of the box.
    #[test]
    fn start_values_are_the_controller_defaults() {
        assert_eq!(start_params(), Params::default());
        let deg88 = 88.0_f64.to_radians();
        assert!((start_value(Var::ElbowAngle) - deg88).abs() < 1e-15);
        assert!((start_value(Var::ElbowAngleReference) - deg88).abs() < 1e-15);
    }

    /// Every variable of the XML can be read once the FMU runs, and the value read is
    /// the start value for inputs and parameters.
    #[test]
    fn every_variable_is_mapped() {
        let c = running();
        for info in VARIABLES.iter() {
            let mut v = [f64::NAN];
            c.get_reals(&[info.value_reference], &mut v)
                .expect(info.name);
            assert!(v[0].is_finite(), "{}", info.name);
            if let Some(s) = info.start {
                assert_eq!(v[0], s, "{}", info.name);
            }
        }
    }

    /// Every input and parameter of the XML can be set before initialization, and reads
    /// back the value set (start + 1, so not the value it had).
    #[test]
    fn every_input_and_parameter_can_be_set() {
        let mut c = SlaveState::new();
        for info in VARIABLES.iter() {
            if matches!(info.causality, Causality::Input | Causality::Parameter) {
                let value = start_value(info.var) + 1.0;
                c.set_reals(&[info.value_reference], &[value])
                    .expect(info.name);
                let mut v = [f64::NAN];
                c.get_reals(&[info.value_reference], &mut v)
                    .expect(info.name);
                assert_eq!(v[0], value, "{}", info.name);
            }
        }
    }

    /// The parameter variables of the XML, found by a plain text scan (not build.rs's
    /// parser), and the names in the parameter table are the same, each once; and the
    /// lookup the instance uses gives each parameter variable the entry of its name.
    #[test]
    fn parameter_variables_and_table_entries_correspond() {
        let xml = include_str!("../../modelDescription/modelDescription.xml");
        let mut in_xml: Vec<&str> = xml
            .split("<ScalarVariable")
            .skip(1)
            .filter(|block| block.contains(" causality=\"parameter\""))
            .map(|block| {
                block
                    .split(" name=\"")
                    .nth(1)
                    .and_then(|s| s.split('"').next())
                    .expect("a ScalarVariable has a name")
            })
            .collect();
        let mut in_table: Vec<&str> = PARAMETERS.iter().map(|p| p.name).collect();
        in_xml.sort_unstable();
        in_table.sort_unstable();
        assert_eq!(in_table, in_xml);
        in_table.dedup();
        assert_eq!(
            in_table.len(),
            PARAMETERS.len(),
            "a name twice in the table"
        );

        let mut reached = Vec::new();
        for info in VARIABLES.iter() {
            match parameter_of(info) {
                Some(parameter) => {
                    assert_eq!(parameter.name, info.name);
                    reached.push(parameter.name);
                }
                None => assert_ne!(info.causality, Causality::Parameter, "{}", info.name),
            }
        }
        reached.sort_unstable();
        assert_eq!(reached, in_xml);
    }

    #[test]
    fn set_rules() {
        let mut c = SlaveState::new();
        // Before init: any parameter, but no output and nothing non-finite.
        c.set_reals(&[VR_TDE], &[0.02]).expect("fixed before init");
        assert!(c
            .set_reals(&[VR_FLEX], &[0.5])
            .unwrap_err()
            .contains("output"));
        assert!(c
            .set_reals(&[VR_ANGLE], &[f64::NAN])
            .unwrap_err()
            .contains("finite"));
        assert!(c
            .set_reals(&[424_242], &[1.0])
            .unwrap_err()
            .contains("424242"));
        // All or nothing: the valid first value is not applied when the second fails.
        assert!(c.set_reals(&[VR_ANGLE, VR_FLEX], &[1.0, 0.5]).is_err());
        assert_eq!(c.elbow_angle, start_value(Var::ElbowAngle));

        let mut c = running();
        assert!(c
            .set_reals(&[VR_TDE], &[0.02])
            .unwrap_err()
            .contains("fixed"));
        c.set_reals(&[VR_KP], &[15.0]).expect("tunable");
        assert_eq!(c.controller.as_ref().map(|k| k.params().kp), Some(15.0));
        let err = c.set_reals(&[VR_KP], &[-1.0]).unwrap_err();
        assert!(err.contains("kp"), "{err}");
        assert_eq!(c.params.kp, 15.0, "rejected gain not stored");
    }

    #[test]
    fn invalid_parameter_fails_initialization_by_name() {
        let mut c = SlaveState::new();
        c.set_reals(&[Var::MF.info().value_reference], &[0.0])
            .expect("stored");
        c.enter_initialization_mode();
        let err = c.exit_initialization_mode().unwrap_err();
        assert!(err.contains("m_f"), "{err}");
        assert!(c.controller.is_none());
    }

    #[test]
    fn do_step_checks() {
        let mut c = running();
        assert!(c.do_step(0.0, 0.0).unwrap_err().contains("> 0"));
        assert!(c.do_step(0.0, -1e-3).is_err());
        assert!(c.do_step(0.0, f64::NAN).is_err());
        assert!(c
            .do_step(0.001, 0.001)
            .unwrap_err()
            .contains("does not match"));
        c.do_step(0.0, 0.001).expect("step");
        assert_eq!(c.time, 0.001);
        // A master that accumulates t += h is within the tolerance.
        c.do_step(0.001 + 1e-15, 0.001)
            .expect("rounding-level mismatch is accepted");
        // A master ahead by 0.9 tolerance at every step: accepted once, but the second
        // time the point is 1.8 tolerances from the controller's clock (the sum of the
        // steps), so the two clocks cannot drift apart.
        let mut c = running();
        let ahead = 0.9 * TIME_TOLERANCE;
        c.do_step(c.time + ahead, 1e-3)
            .expect("within the tolerance");
        let err = c.do_step(c.time + ahead, 1e-3).unwrap_err();
        assert!(err.contains("controller's time"), "{err}");
        let mut c = SlaveState::new();
        c.setup_experiment(0.0, Some(0.002)).expect("setup");
        c.enter_initialization_mode();
        c.exit_initialization_mode().expect("init");
        c.do_step(0.0, 0.002).expect("up to stop time");
        assert!(c.do_step(0.002, 0.001).unwrap_err().contains("stopTime"));
    }
}
