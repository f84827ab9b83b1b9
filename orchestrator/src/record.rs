//! The recorded trajectory and its CSV form: `time`, every FMU output under its FMU name, then
//! each command field as `cmd.<field>[i]`. Numbers are written in shortest round-trip form.

use anyhow::{Context, Result};
use std::path::Path;
use vsj_protocol::{CommandValues, StepReply, COMMAND_FIELDS};

/// A reply's recorded command: every per-joint field of `vsj_protocol::COMMAND_FIELDS`, in
/// order, joint by joint; Booleans as 0/1.
pub fn command_of(r: &StepReply) -> Vec<f64> {
    let mut c = vec![];
    for field in &COMMAND_FIELDS {
        match (field.values)(r) {
            CommandValues::Real(values) => c.extend_from_slice(values),
            CommandValues::Boolean(values) => {
                c.extend(values.iter().map(|&b| if b { 1.0 } else { 0.0 }))
            }
        }
    }
    c
}

/// One communication point: the FMU's outputs at its time, and the command the controller sent
/// from it.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// the communication point's time, s
    pub time: f64,
    /// every recorded output, in [`Trajectory::outputs`] order (integers as numbers, Booleans as
    /// 0/1)
    pub outputs: Vec<f64>,
    /// per COMMAND_FIELDS x joint, None where no command was sent (the last point)
    pub command: Option<Vec<f64>>,
}

/// A run's recorded points, one [`Row`] per communication point, the stop time included.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// the FMU output names, in model order: the columns after `time`
    pub outputs: Vec<String>,
    /// joints of the command columns; None when no controller ran
    pub joints: Option<usize>,
    /// the points, in time order
    pub rows: Vec<Row>,
}

impl Trajectory {
    /// An empty trajectory with these output columns and, when a controller runs, the command
    /// columns of `joints` joints.
    pub fn new(outputs: Vec<String>, joints: Option<usize>) -> Self {
        Self {
            outputs,
            joints,
            rows: vec![],
        }
    }

    /// Appends the point at `time` (s): the output values, and the reply sent from it, if any.
    pub fn push(&mut self, time: f64, outputs: &[f64], reply: Option<&StepReply>) {
        self.rows.push(Row {
            time,
            outputs: outputs.to_vec(),
            command: reply.map(command_of),
        });
    }

    /// The command columns' names, `cmd.<field>[i]` by field and then by joint (i from 1); none
    /// when no controller ran.
    pub fn command_columns(&self) -> Vec<String> {
        let Some(n) = self.joints else { return vec![] };
        COMMAND_FIELDS
            .iter()
            .flat_map(|f| (1..=n).map(move |i| format!("cmd.{}[{i}]", f.wire)))
            .collect()
    }

    /// The CSV header: `time`, the outputs, then the command columns.
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["time".to_string()];
        h.extend(self.outputs.iter().cloned());
        h.extend(self.command_columns());
        h
    }

    /// A column by its CSV name (NaN where a command is absent).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        if name == "time" {
            return Some(self.rows.iter().map(|r| r.time).collect());
        }
        if let Some(i) = self.outputs.iter().position(|o| o == name) {
            return Some(self.rows.iter().map(|r| r.outputs[i]).collect());
        }
        let i = self.command_columns().iter().position(|c| c == name)?;
        Some(
            self.rows
                .iter()
                .map(|r| r.command.as_ref().map_or(f64::NAN, |c| c[i]))
                .collect(),
        )
    }

    /// Writes the trajectory as CSV at `path`, creating its directory; a point with no command
    /// leaves its command cells empty.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut w =
            csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
        w.write_record(self.header())?;
        let width = self.command_columns().len();
        for row in &self.rows {
            let mut record: Vec<String> = Vec::with_capacity(1 + row.outputs.len() + width);
            record.push(row.time.to_string());
            record.extend(row.outputs.iter().map(|v| v.to_string()));
            match &row.command {
                Some(c) => record.extend(c.iter().map(|v| v.to_string())),
                None => record.extend(std::iter::repeat_n(String::new(), width)),
            }
            w.write_record(&record)?;
        }
        w.flush()?;
        Ok(())
    }

    /// Reads a CSV written by `write_csv` (numbers only; empty cells become NaN).
    pub fn read_csv_columns(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
        let mut r =
            csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
        let header: Vec<String> = r.headers()?.iter().map(String::from).collect();
        let mut rows = vec![];
        for record in r.records() {
            let record = record?;
            rows.push(
                record
                    .iter()
                    .map(|c| {
                        if c.is_empty() {
                            f64::NAN
                        } else {
                            c.parse().unwrap_or(f64::NAN)
                        }
                    })
                    .collect(),
            );
        }
        Ok((header, rows))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trips_bit_for_bit() {
        let mut t = Trajectory::new(vec!["a".into(), "b".into()], Some(1));
        let reply = StepReply {
            version: 1,
            seq: 0,
            tau_d: vec![0.1],
            brake: vec![true],
            tau_r: vec![1e-300],
            k_cmd: vec![3000.0],
            k_desired: vec![2999.999999999],
            theta_r_desired: vec![std::f64::consts::PI],
            stats: None,
        };
        t.push(0.0, &[1.0 / 3.0, -2.5e-17], Some(&reply));
        t.push(0.01, &[0.1 + 0.2, 1e22], None);
        let dir = std::env::temp_dir().join(format!("vsj-csv-{}", std::process::id()));
        let path = dir.join("t.csv");
        t.write_csv(&path).unwrap();
        let (header, rows) = Trajectory::read_csv_columns(&path).unwrap();
        assert_eq!(header, t.header());
        assert_eq!(rows[0][1], 1.0 / 3.0);
        assert_eq!(rows[0][2], -2.5e-17);
        assert_eq!(rows[1][1], 0.1 + 0.2);
        assert_eq!(rows[0][5], 1e-300);
        assert_eq!(rows[0][6], 3000.0);
        assert_eq!(rows[0][8], std::f64::consts::PI);
        assert!(rows[1][3].is_nan());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
