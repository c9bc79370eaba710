//! The controller as an FMU: [`super::master::ControllerLink`] over the FMI importer.
//!
//! Any FMI 2.0 co-simulation FMU with the controller's variables
//! (`modelDescription/modelDescription.xml`) will do: they are looked up by name and
//! checked for causality and type when it is loaded, so a foreign or broken FMU fails
//! before the run with a message that names the variable.

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::fmi::{Causality, Fmu, Instance, InstanceOptions, ValueReference, VariableType};
use super::master::{ControllerLink, LinkInputs, LinkOutputs};

/// Inputs, in the order [`LinkInputs`] has them.
const INPUTS: [&str; 2] = ["elbow_angle", "elbow_angle_reference"];
/// Outputs, in the order [`LinkOutputs`] has them.
const OUTPUTS: [&str; 5] = [
    "flexor_activation",
    "extensor_activation",
    "moment_demand",
    "flexor_excitation",
    "extensor_excitation",
];

/// An initialized controller FMU instance.
pub struct FmuController {
    path: PathBuf,
    // Declared before `_fmu` so the instance is freed before the library goes.
    instance: Instance,
    _fmu: Fmu,
    inputs: [ValueReference; 2],
    outputs: [ValueReference; 5],
}

impl FmuController {
    /// Loads the FMU, checks its variables, instantiates it, sets every parameter of
    /// `params`, and initializes it at `start` (stop time `stop`) with `inputs`.
    pub fn new(
        path: &Path,
        params: &controller::Params,
        start: f64,
        stop: f64,
        inputs: LinkInputs,
    ) -> Result<FmuController, String> {
        FmuController::with_timeout(path, params, start, stop, inputs, None)
    }

    /// [`FmuController::new`], every FMI call awaited at most `call_timeout`
    /// (`InstanceOptions::call_timeout`: on a worker thread, abandoned if it hangs).
    pub fn with_timeout(
        path: &Path,
        params: &controller::Params,
        start: f64,
        stop: f64,
        inputs: LinkInputs,
        call_timeout: Option<Duration>,
    ) -> Result<FmuController, String> {
        let fmu = Fmu::load(path).map_err(|e| e.to_string())?;
        let vr = |name: &str, causality: Causality| {
            fmu.value_reference(name, &[causality], VariableType::Real)
                .map_err(|e| e.to_string())
        };
        let input_vrs = [
            vr(INPUTS[0], Causality::Input)?,
            vr(INPUTS[1], Causality::Input)?,
        ];
        let mut output_vrs = [0; 5];
        for (slot, name) in output_vrs.iter_mut().zip(OUTPUTS) {
            *slot = vr(name, Causality::Output)?;
        }
        // Every parameter is set before initialization, by its FMU variable name.
        let mut param_vrs = Vec::with_capacity(controller::PARAMETERS.len());
        let mut param_values = Vec::with_capacity(controller::PARAMETERS.len());
        for parameter in &controller::PARAMETERS {
            param_vrs.push(vr(parameter.name, Causality::Parameter)?);
            param_values.push(parameter.get(params));
        }
        let mut instance = fmu
            .instantiate(
                "armsim-controller",
                &InstanceOptions {
                    call_timeout,
                    ..InstanceOptions::default()
                },
            )
            .map_err(|e| e.to_string())?;
        let fail = |e: super::fmi::FmiError| e.to_string();
        instance
            .setup_experiment(start, Some(stop), None)
            .map_err(fail)?;
        instance.set_real(&param_vrs, &param_values).map_err(fail)?;
        instance.enter_initialization_mode().map_err(fail)?;
        instance
            .set_real(
                &input_vrs,
                &[inputs.elbow_angle, inputs.elbow_angle_reference],
            )
            .map_err(fail)?;
        instance.exit_initialization_mode().map_err(fail)?;
        Ok(FmuController {
            path: path.to_path_buf(),
            instance,
            _fmu: fmu,
            inputs: input_vrs,
            outputs: output_vrs,
        })
    }
}

impl ControllerLink for FmuController {
    fn describe(&self) -> String {
        format!("fmu {}", self.path.display())
    }

    fn outputs(&mut self) -> Result<LinkOutputs, String> {
        let mut v = [0.0; 5];
        self.instance
            .get_real(&self.outputs, &mut v)
            .map_err(|e| e.to_string())?;
        // An output that is not a number would go into the FE muscles and fail
        // there, far from its cause: name the variable here.
        if let Some((name, value)) = OUTPUTS.iter().zip(v).find(|(_, x)| !x.is_finite()) {
            return Err(format!(
                "fmi2GetReal gave output {name} = {value}; the controller's outputs must be finite numbers"
            ));
        }
        Ok(LinkOutputs {
            flexor_activation: v[0],
            extensor_activation: v[1],
            moment_demand: v[2],
            flexor_excitation: v[3],
            extensor_excitation: v[4],
        })
    }

    fn do_step(&mut self, time: f64, h: f64, inputs: LinkInputs) -> Result<(), String> {
        self.instance
            .set_real(
                &self.inputs,
                &[inputs.elbow_angle, inputs.elbow_angle_reference],
            )
            .map_err(|e| e.to_string())?;
        // The master never rolls back, so no state before `time` is needed.
        self.instance
            .do_step(time, h, true)
            .map_err(|e| e.to_string())
    }
}
