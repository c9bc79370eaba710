//! The recorder of `armsim simulate`: every output variable in modelDescription
//! order (FMPy's default output set, without its grouping by type), read from the
//! FMU with one get call per type and written as one CSV row per sample.

use std::io::{self, Write};

use crate::cosim::fmi::{FmiError, Instance, ModelDescription, ValueReference, VariableType};
use crate::io::csv::{CsvWriter, Field};

/// The recorded outputs, grouped by type for the get calls.
pub(super) struct Recorder {
    /// The CSV columns after `time`.
    pub(super) names: Vec<String>,
    /// Per output: (type, index into its type's value array).
    layout: Vec<(VariableType, usize)>,
    real: (Vec<ValueReference>, Vec<f64>),
    int: (Vec<ValueReference>, Vec<i32>),
    boolean: (Vec<ValueReference>, Vec<bool>),
    string: (Vec<ValueReference>, Vec<String>),
}

impl Recorder {
    /// Records every output of `md` (but one named `time`).
    pub(super) fn new(md: &ModelDescription) -> Recorder {
        let mut r = Recorder {
            names: Vec::new(),
            layout: Vec::new(),
            real: (Vec::new(), Vec::new()),
            int: (Vec::new(), Vec::new()),
            boolean: (Vec::new(), Vec::new()),
            string: (Vec::new(), Vec::new()),
        };
        for v in md.outputs() {
            // FMPy reserves the name "time" for the time column.
            if v.name == "time" {
                continue;
            }
            r.names.push(v.name.clone());
            let (ty, index) = match v.ty {
                VariableType::Real => {
                    r.real.0.push(v.value_reference);
                    (VariableType::Real, r.real.0.len() - 1)
                }
                VariableType::Integer | VariableType::Enumeration => {
                    r.int.0.push(v.value_reference);
                    (VariableType::Integer, r.int.0.len() - 1)
                }
                VariableType::Boolean => {
                    r.boolean.0.push(v.value_reference);
                    (VariableType::Boolean, r.boolean.0.len() - 1)
                }
                VariableType::String => {
                    r.string.0.push(v.value_reference);
                    (VariableType::String, r.string.0.len() - 1)
                }
            };
            r.layout.push((ty, index));
        }
        r.real.1 = vec![0.0; r.real.0.len()];
        r.int.1 = vec![0; r.int.0.len()];
        r.boolean.1 = vec![false; r.boolean.0.len()];
        r
    }

    /// The CSV header: `time`, then the outputs.
    pub(super) fn header(&self) -> Vec<&str> {
        std::iter::once("time")
            .chain(self.names.iter().map(String::as_str))
            .collect()
    }

    /// Reads every recorded output from the FMU.
    pub(super) fn sample(&mut self, inst: &mut Instance) -> Result<(), FmiError> {
        if !self.real.0.is_empty() {
            inst.get_real(&self.real.0, &mut self.real.1)?;
        }
        if !self.int.0.is_empty() {
            inst.get_integer(&self.int.0, &mut self.int.1)?;
        }
        if !self.boolean.0.is_empty() {
            inst.get_boolean(&self.boolean.0, &mut self.boolean.1)?;
        }
        if !self.string.0.is_empty() {
            self.string.1 = inst.get_string(&self.string.0)?;
        }
        Ok(())
    }

    /// The first Real output of the last sample that is not a finite number.
    pub(super) fn non_finite(&self) -> Option<(&str, f64)> {
        self.layout
            .iter()
            .zip(&self.names)
            .find_map(|(&(ty, i), name)| match ty {
                VariableType::Real if !self.real.1[i].is_finite() => {
                    Some((name.as_str(), self.real.1[i]))
                }
                _ => None,
            })
    }

    /// Writes the last sample as one row at `time` (Booleans as 1 and 0).
    pub(super) fn write_row<W: Write>(&self, csv: &mut CsvWriter<W>, time: f64) -> io::Result<()> {
        let outputs = self.layout.iter().map(|&(ty, i)| match ty {
            VariableType::Real => Field::Real(self.real.1[i]),
            VariableType::Integer | VariableType::Enumeration => {
                Field::Integer(self.int.1[i].into())
            }
            VariableType::Boolean => Field::Integer(self.boolean.1[i].into()),
            VariableType::String => Field::Text(&self.string.1[i]),
        });
        csv.write_fields(std::iter::once(Field::Real(time)).chain(outputs))
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_model::model;
    use super::*;

    fn recorder() -> Recorder {
        Recorder::new(&model())
    }

    #[test]
    fn every_output_but_time_in_document_order_one_get_call_per_type() {
        let r = recorder();
        assert_eq!(r.names, ["x", "count", "flag", "note", "mode", "v"]);
        assert_eq!(
            r.header(),
            ["time", "x", "count", "flag", "note", "mode", "v"]
        );
        // Enumerations are read with the Integers.
        assert_eq!(r.real.0, [11, 17]);
        assert_eq!(r.int.0, [13, 16]);
        assert_eq!(r.boolean.0, [14]);
        assert_eq!(r.string.0, [15]);
    }

    #[test]
    fn a_row_holds_time_then_each_output_as_its_type_is_written() {
        let mut r = recorder();
        r.real.1 = vec![0.1 + 0.2, -0.0];
        r.int.1 = vec![-3, 2];
        r.boolean.1 = vec![true];
        r.string.1 = vec!["a,b".into()];
        let mut out = Vec::new();
        let mut csv = CsvWriter::new(&mut out, &r.header()).unwrap();
        r.write_row(&mut csv, 1e-3).unwrap();
        csv.finish().unwrap();
        // By hand: time 1e-3 → 0.001; x → 0.30000000000000004; count → -3; flag → 1;
        // note → "a,b" (quoted); mode → 2; v → -0.
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "time,x,count,flag,note,mode,v\n0.001,0.30000000000000004,-3,1,\"a,b\",2,-0\n"
        );
    }
}
