//! Requested time histories: a table of named columns sampled at given times,
//! written as CSV with the plain std writer (no dependency needed for this).

use std::io::Write;
use std::path::Path;

use crate::fe::error::SimError;

/// A time-history table: `columns[0]` is `time`; one row per sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct History {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl History {
    /// Index of a column by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// All samples of one column.
    pub fn series(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.column(name)?;
        Some(self.rows.iter().map(|r| r[c]).collect())
    }

    /// Writes the table as CSV (header line, then one line per row; floats in
    /// Rust's shortest round-trip form).
    pub fn write_csv<W: Write>(&self, mut w: W) -> std::io::Result<()> {
        writeln!(w, "{}", self.columns.join(","))?;
        for row in &self.rows {
            let line: Vec<String> = row.iter().map(|v| v.to_string()).collect();
            writeln!(w, "{}", line.join(","))?;
        }
        Ok(())
    }

    /// Writes the table to a CSV file.
    pub fn save_csv(&self, path: impl AsRef<Path>) -> Result<(), SimError> {
        let path = path.as_ref();
        let err = |source| SimError::Output {
            file: path.display().to_string(),
            source,
        };
        let file = std::fs::File::create(path).map_err(err)?;
        let mut buf = std::io::BufWriter::new(file);
        self.write_csv(&mut buf).map_err(err)?;
        buf.flush().map_err(err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_layout() {
        let h = History {
            columns: vec!["time".into(), "a".into()],
            rows: vec![vec![0.0, 1.5], vec![0.1, -2.0]],
        };
        let mut out = Vec::new();
        h.write_csv(&mut out).unwrap();
        assert_eq!(String::from_utf8(out).unwrap(), "time,a\n0,1.5\n0.1,-2\n");
        assert_eq!(h.series("a").unwrap(), vec![1.5, -2.0]);
        assert!(h.series("b").is_none());
    }
}
