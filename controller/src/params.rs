//! Controller parameters (docs/model.md §4) and their validation.

/// All parameters of the law of docs/model.md §4, in SI units.
///
/// `Default` is the paper's Table 2 (time constants, capacities, minimum
/// activation), the gains of Table 3 simulation 27, and the co-contraction of
/// the paper's text (5 % extensor, flexor share balancing it, docs/model.md §4.3).
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// Proportional gain k_p [N m/rad]. Default 34 (Table 3, sim. 27).
    pub kp: f64,
    /// Integral gain k_i [N m/(rad s)]. Default 97 (Table 3, sim. 27).
    pub ki: f64,
    /// Derivative gain k_d [N m s/rad]. Default 1.5 (Table 3, sim. 27).
    pub kd: f64,
    /// Time constant of the D-term low-pass T_f \[s\]. Default 0.0044 (Table 2).
    pub t_f: f64,
    /// Neural delay T_de \[s\]; 0 means no delay. Default 0.034 (Table 2).
    pub t_de: f64,
    /// Neural excitation time constant T_ne \[s\]. Default 0.035 (Table 2).
    pub t_ne: f64,
    /// Activation time constant T_naa \[s\]. Default 0.005 (Table 2).
    pub t_naa: f64,
    /// Deactivation time constant T_nad \[s\]. Default 0.030 (Table 2).
    pub t_nad: f64,
    /// Flexor capacity M_f, the summed maximum isometric flexion moment [N m].
    /// Default 68.8 (calibration target, paper text / docs/model.md §7).
    pub m_f: f64,
    /// Extensor capacity M_e [N m]. Default 38.6 (calibration target).
    pub m_e: f64,
    /// Flexor co-contraction share c_f [-]. Default
    /// `balanced_flexor_cocontraction(0.05, 68.8, 38.6)` ≈ 0.0281 (docs/model.md §4.3).
    pub c_f: f64,
    /// Extensor co-contraction share c_e [-]. Default 0.05 (paper text).
    pub c_e: f64,
    /// Minimum activation a_min [-]. Default 0.005 (Table 2).
    pub a_min: f64,
    /// Upper bound on the first level of pieces into which a segment is cut
    /// around an event (an activation switching between T_naa and T_nad, or N_e
    /// meeting or leaving a bound) \[s\]; two more levels divide by 10 each.
    /// Elsewhere the step is integrated exactly and this bound plays no part.
    /// Default 1e-4: a fiftieth of the fastest time constant (T_f = 4.4 ms,
    /// T_naa = 5 ms); see the crate README for the measured effect.
    pub max_internal_step: f64,
}

/// One parameter of [`Params`]: the name of its FMU variable and access to its field.
///
/// The FMU's variables (`fmu/`), its serialized states and the co-simulation master
/// (`solver/`) reach the parameters through [`PARAMETERS`] instead of each listing
/// the fields, so that a parameter is named and ordered in one place.
#[derive(Clone, Copy)]
pub struct Parameter {
    /// The variable name in `modelDescription/modelDescription.xml`. It is the field
    /// name except for the capacities, `M_f` and `M_e` (the paper's symbols).
    pub name: &'static str,
    field: fn(&mut Params) -> &mut f64,
    value: fn(&Params) -> f64,
}

impl Parameter {
    /// This parameter's value in `p`.
    pub fn get(&self, p: &Params) -> f64 {
        (self.value)(p)
    }

    /// Stores `value` in this parameter's field of `p`, unchecked (see
    /// [`Params::validate`]).
    pub fn set(&self, p: &mut Params, value: f64) {
        *(self.field)(p) = value;
    }
}

/// The table entry for the field `$field` under the FMU variable name `$name`.
macro_rules! parameter {
    ($name:literal, $field:ident) => {
        Parameter {
            name: $name,
            field: |p| &mut p.$field,
            value: |p| p.$field,
        }
    };
}

/// Every field of [`Params`], once, in declaration order.
///
/// The order is also that of the parameter words of a serialized FMU state
/// (`fmu/src/snapshot.rs`, format version 1): reordering or extending the table
/// changes that format.
pub const PARAMETERS: [Parameter; 14] = [
    parameter!("kp", kp),
    parameter!("ki", ki),
    parameter!("kd", kd),
    parameter!("t_f", t_f),
    parameter!("t_de", t_de),
    parameter!("t_ne", t_ne),
    parameter!("t_naa", t_naa),
    parameter!("t_nad", t_nad),
    parameter!("M_f", m_f),
    parameter!("M_e", m_e),
    parameter!("c_f", c_f),
    parameter!("c_e", c_e),
    parameter!("a_min", a_min),
    parameter!("max_internal_step", max_internal_step),
];

/// Flexor capacity used for the default [`Params::m_f`] [N m].
pub const DEFAULT_FLEXOR_CAPACITY: f64 = 68.8;
/// Extensor capacity used for the default [`Params::m_e`] [N m].
pub const DEFAULT_EXTENSOR_CAPACITY: f64 = 38.6;
/// Default extensor co-contraction share (paper text: 5.0 %).
pub const DEFAULT_EXTENSOR_COCONTRACTION: f64 = 0.05;

impl Default for Params {
    fn default() -> Self {
        Params {
            kp: 34.0,
            ki: 97.0,
            kd: 1.5,
            t_f: 0.0044,
            t_de: 0.034,
            t_ne: 0.035,
            t_naa: 0.005,
            t_nad: 0.030,
            m_f: DEFAULT_FLEXOR_CAPACITY,
            m_e: DEFAULT_EXTENSOR_CAPACITY,
            c_f: balanced_flexor_cocontraction(
                DEFAULT_EXTENSOR_COCONTRACTION,
                DEFAULT_FLEXOR_CAPACITY,
                DEFAULT_EXTENSOR_CAPACITY,
            ),
            c_e: DEFAULT_EXTENSOR_COCONTRACTION,
            a_min: 0.005,
            max_internal_step: 1e-4,
        }
    }
}

/// docs/model.md §4.3: the flexor co-contraction share whose moment cancels the
/// extensor co-contraction moment at the initial angle θ0:
/// `c_f·M_f(θ0) = c_e·M_e(θ0)`, so `c_f = c_e·M_e(θ0)/M_f(θ0)`.
///
/// With the calibration peaks 68.8 / 38.6 N m this gives ≈ 0.0281; the paper
/// computed 0.029 from its own capacities at 88°. A caller that knows the
/// capacities at θ0 (the FE arm) should pass those. No validation here: a
/// non-positive capacity yields a non-finite or negative share, which
/// [`Params::validate`] then rejects by name (`c_f`).
pub fn balanced_flexor_cocontraction(
    extensor_share: f64,
    flexor_capacity_at_theta0: f64,
    extensor_capacity_at_theta0: f64,
) -> f64 {
    extensor_share * extensor_capacity_at_theta0 / flexor_capacity_at_theta0
}

/// A parameter outside its valid range, naming the parameter and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// NaN or infinite.
    #[error("{name} = {value}{unit}: must be finite", unit = unit_suffix(name))]
    NotFinite { name: &'static str, value: f64 },
    /// Must be strictly positive (time constants, capacities, internal step).
    #[error("{name} = {value}{unit}: must be > 0", unit = unit_suffix(name))]
    NotPositive { name: &'static str, value: f64 },
    /// Must be ≥ 0 (gains, delay).
    #[error("{name} = {value}{unit}: must be >= 0", unit = unit_suffix(name))]
    Negative { name: &'static str, value: f64 },
    /// Outside `[min, max]`; for `a_min` the upper bound is exclusive.
    #[error("{name} = {value}: must be in [{min}, {max}{close}", close = if *name == "a_min" { ")" } else { "]" })]
    OutOfRange {
        name: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
}

/// Unit of a parameter for messages (" s", " N m", ...); "" when dimensionless.
fn unit_suffix(name: &str) -> &'static str {
    match name {
        "kp" => " N m/rad",
        "ki" => " N m/(rad s)",
        "kd" => " N m s/rad",
        "t_f" | "t_de" | "t_ne" | "t_naa" | "t_nad" | "max_internal_step" => " s",
        "m_f" | "m_e" => " N m",
        _ => "",
    }
}

fn finite(name: &'static str, value: f64) -> Result<f64, ParamError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ParamError::NotFinite { name, value })
    }
}

fn positive(name: &'static str, value: f64) -> Result<(), ParamError> {
    if finite(name, value)? > 0.0 {
        Ok(())
    } else {
        Err(ParamError::NotPositive { name, value })
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<(), ParamError> {
    if finite(name, value)? >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::Negative { name, value })
    }
}

fn in_range(
    name: &'static str,
    value: f64,
    min: f64,
    max: f64,
    max_inclusive: bool,
) -> Result<(), ParamError> {
    let v = finite(name, value)?;
    let below_max = if max_inclusive { v <= max } else { v < max };
    if v >= min && below_max {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            name,
            value,
            min,
            max,
        })
    }
}

/// Gains of docs/model.md §4.2: finite and ≥ 0 (a negative gain would be positive
/// feedback, which no setting of the paper uses).
pub(crate) fn validate_gains(kp: f64, ki: f64, kd: f64) -> Result<(), ParamError> {
    non_negative("kp", kp)?;
    non_negative("ki", ki)?;
    non_negative("kd", kd)
}

/// The smallest muscle-group capacity M_f, M_e accepted [N m]: a millinewton-metre,
/// four orders below any elbow's (the paper's 68.8 and 38.6 N m), and far enough
/// from zero that the split u/M stays finite for any moment demand a finite loop
/// makes of a physical angle error.
pub const MIN_CAPACITY: f64 = 1e-3;

impl Params {
    /// Checks every parameter; the first violation is returned, naming it.
    ///
    /// Rules: gains ≥ 0; T_f, T_ne, T_naa, T_nad > 0 (they divide); T_de ≥ 0
    /// (0 = no delay); M_f, M_e ≥ [`MIN_CAPACITY`] (they divide: a capacity of
    /// 5e-324 N m passes `> 0` but makes u/M overflow to ∞); c_f, c_e ∈ [0, 1];
    /// a_min ∈ [0, 1) (a_min = 1 would pin both muscles fully on);
    /// max_internal_step > 0; everything finite.
    pub fn validate(&self) -> Result<(), ParamError> {
        validate_gains(self.kp, self.ki, self.kd)?;
        positive("t_f", self.t_f)?;
        non_negative("t_de", self.t_de)?;
        positive("t_ne", self.t_ne)?;
        positive("t_naa", self.t_naa)?;
        positive("t_nad", self.t_nad)?;
        for (name, m) in [("m_f", self.m_f), ("m_e", self.m_e)] {
            positive(name, m)?;
            in_range(name, m, MIN_CAPACITY, f64::INFINITY, false)?;
        }
        in_range("c_f", self.c_f, 0.0, 1.0, true)?;
        in_range("c_e", self.c_e, 0.0, 1.0, true)?;
        in_range("a_min", self.a_min, 0.0, 1.0, false)?;
        positive("max_internal_step", self.max_internal_step)
    }

    /// Sets the three PID gains after validating them; unchanged on error.
    pub fn set_gains(&mut self, kp: f64, ki: f64, kd: f64) -> Result<(), ParamError> {
        validate_gains(kp, ki, kd)?;
        self.kp = kp;
        self.ki = ki;
        self.kd = kd;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capacity_too_small_to_divide_by_is_refused_by_name() {
        // 5e-324 N m (the smallest subnormal) is > 0, yet 1 N m / 5e-324 is ∞: the
        // split's excitation would leave the controller infinite. The floor is
        // accepted, and just below it is refused naming the parameter.
        for (name, set) in [
            (
                "m_f",
                (|p: &mut Params, v| p.m_f = v) as fn(&mut Params, f64),
            ),
            ("m_e", |p: &mut Params, v| p.m_e = v),
        ] {
            let mut p = Params::default();
            set(&mut p, 5e-324);
            assert!((1.0 / 5e-324f64).is_infinite());
            match p.validate() {
                Err(ParamError::OutOfRange { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{name}: {other:?}"),
            }
            set(&mut p, MIN_CAPACITY);
            p.validate().unwrap();
            set(&mut p, MIN_CAPACITY * 0.999);
            assert!(p.validate().is_err());
        }
    }

    #[test]
    fn defaults_are_the_paper_values_and_valid() {
        let p = Params::default();
        // Table 3 sim. 27 gains, Table 2 time constants (paper_tables.json "controller").
        assert_eq!((p.kp, p.ki, p.kd), (34.0, 97.0, 1.5));
        assert_eq!(
            (p.t_f, p.t_de, p.t_ne, p.t_naa, p.t_nad),
            (0.0044, 0.034, 0.035, 0.005, 0.030)
        );
        assert_eq!((p.a_min, p.c_e), (0.005, 0.05));
        p.validate().expect("defaults must be valid");
    }

    /// 0.05 · 38.6 / 68.8 = 0.028052325581395... (hand computation); the paper's
    /// 0.029 came from its capacities at 88°, so only the formula is checked exactly.
    #[test]
    fn balanced_cocontraction_cancels_the_moments() {
        let c_f = balanced_flexor_cocontraction(0.05, 68.8, 38.6);
        assert!((c_f - 0.028_052_325_581_395_35).abs() < 1e-15, "{c_f}");
        assert!((c_f * 68.8 - 0.05 * 38.6).abs() < 1e-14);
        assert_eq!(Params::default().c_f, c_f);
    }

    fn with(f: impl FnOnce(&mut Params)) -> Result<(), ParamError> {
        let mut p = Params::default();
        f(&mut p);
        p.validate()
    }

    #[test]
    fn every_invalid_parameter_is_named() {
        use ParamError::*;
        let nan = f64::NAN;
        let cases: Vec<(Result<(), ParamError>, &str)> = vec![
            (with(|p| p.kp = -1.0), "kp"),
            (with(|p| p.ki = -1e-9), "ki"),
            (with(|p| p.kd = f64::INFINITY), "kd"),
            (with(|p| p.t_f = 0.0), "t_f"),
            (with(|p| p.t_de = -0.001), "t_de"),
            (with(|p| p.t_ne = -0.01), "t_ne"),
            (with(|p| p.t_naa = 0.0), "t_naa"),
            (with(|p| p.t_nad = nan), "t_nad"),
            (with(|p| p.m_f = 0.0), "m_f"),
            (with(|p| p.m_e = -38.6), "m_e"),
            (with(|p| p.c_f = 1.5), "c_f"),
            (with(|p| p.c_e = -0.05), "c_e"),
            (with(|p| p.a_min = 1.0), "a_min"),
            (with(|p| p.a_min = -0.1), "a_min"),
            (with(|p| p.max_internal_step = 0.0), "max_internal_step"),
        ];
        for (result, expected_name) in cases {
            let err = result.expect_err(expected_name);
            let name = match &err {
                NotFinite { name, .. }
                | NotPositive { name, .. }
                | Negative { name, .. }
                | OutOfRange { name, .. } => *name,
            };
            assert_eq!(name, expected_name, "{err}");
            assert!(err.to_string().starts_with(expected_name), "{err}");
        }
    }

    #[test]
    fn error_kinds_and_messages() {
        assert_eq!(
            with(|p| p.t_ne = -0.01),
            Err(ParamError::NotPositive {
                name: "t_ne",
                value: -0.01
            })
        );
        assert_eq!(
            with(|p| p.t_ne = -0.01).unwrap_err().to_string(),
            "t_ne = -0.01 s: must be > 0"
        );
        assert_eq!(
            with(|p| p.kp = -2.0).unwrap_err().to_string(),
            "kp = -2 N m/rad: must be >= 0"
        );
        assert_eq!(
            with(|p| p.a_min = 1.0).unwrap_err(),
            ParamError::OutOfRange {
                name: "a_min",
                value: 1.0,
                min: 0.0,
                max: 1.0
            }
        );
        assert_eq!(
            with(|p| p.a_min = 1.0).unwrap_err().to_string(),
            "a_min = 1: must be in [0, 1)"
        );
        assert_eq!(
            with(|p| p.c_f = 2.0).unwrap_err().to_string(),
            "c_f = 2: must be in [0, 1]"
        );
        assert!(matches!(
            with(|p| p.m_f = f64::NAN),
            Err(ParamError::NotFinite { name: "m_f", .. })
        ));
        // Boundary values that are allowed.
        with(|p| {
            p.t_de = 0.0;
            p.kp = 0.0;
            p.ki = 0.0;
            p.kd = 0.0;
            p.c_f = 0.0;
            p.c_e = 1.0;
            p.a_min = 0.0;
        })
        .expect("boundary values are valid");
    }

    /// Setting entry i to i + 1 through the table gives the struct written out field by
    /// field below: every entry reaches its own field, in declaration order, and no
    /// field is left at its default. The literal names every field (the compiler
    /// insists), so a field added to `Params` without a table entry fails here.
    #[test]
    fn table_reaches_every_field_once_in_declaration_order() {
        let mut p = Params::default();
        for (i, parameter) in PARAMETERS.iter().enumerate() {
            parameter.set(&mut p, (i + 1) as f64);
        }
        let expected = Params {
            kp: 1.0,
            ki: 2.0,
            kd: 3.0,
            t_f: 4.0,
            t_de: 5.0,
            t_ne: 6.0,
            t_naa: 7.0,
            t_nad: 8.0,
            m_f: 9.0,
            m_e: 10.0,
            c_f: 11.0,
            c_e: 12.0,
            a_min: 13.0,
            max_internal_step: 14.0,
        };
        assert_eq!(p, expected);
        for (i, parameter) in PARAMETERS.iter().enumerate() {
            assert_eq!(parameter.get(&p), (i + 1) as f64, "{}", parameter.name);
        }
    }

    /// The names in table order are the parameter variables of docs/fmu.md's variable
    /// table in value-reference order (100 to 113, which follows the field order). With
    /// the test above this ties each name to its field: two names swapped in the table
    /// fail here even where the defaults are equal (t_naa = a_min = 0.005).
    #[test]
    fn names_are_the_fmu_variables_in_field_order() {
        let names: Vec<&str> = PARAMETERS.iter().map(|p| p.name).collect();
        assert_eq!(
            names,
            [
                "kp",
                "ki",
                "kd",
                "t_f",
                "t_de",
                "t_ne",
                "t_naa",
                "t_nad",
                "M_f",
                "M_e",
                "c_f",
                "c_e",
                "a_min",
                "max_internal_step",
            ]
        );
    }

    #[test]
    fn set_gains_validates_and_leaves_params_on_error() {
        let mut p = Params::default();
        p.set_gains(15.0, 0.0, 1.5).expect("valid gains");
        assert_eq!((p.kp, p.ki, p.kd), (15.0, 0.0, 1.5));
        let before = p.clone();
        assert_eq!(
            p.set_gains(1.0, -1.0, 1.0),
            Err(ParamError::Negative {
                name: "ki",
                value: -1.0
            })
        );
        assert_eq!(p, before);
    }
}
