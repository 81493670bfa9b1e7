//! `sim-runner field`: B and its gradient of circular loops at user-given points, from CSV to CSV.
//!
//! The input has the columns of the reference files (`loop_radius_m, loop_center_x_m,
//! loop_center_y_m, loop_center_z_m, turns, current_a, px, py, pz`, optionally `axis_x, axis_y,
//! axis_z`, default +z). The output repeats every input column and appends `bx, by, bz` (T) and
//! the nine `dbi_dxj` (T/m), row-major, in the shortest form that reads back exactly. The whole
//! input is evaluated before anything is written, so an error leaves no partial output.

use std::io::{Read, Write};

use magfield::CircularLoop;
use magnav_core::Vec3;
use thiserror::Error;

use crate::numfmt::shortest;

/// Columns every input row must have.
pub const REQUIRED_COLUMNS: [&str; 9] = [
    "loop_radius_m",
    "loop_center_x_m",
    "loop_center_y_m",
    "loop_center_z_m",
    "turns",
    "current_a",
    "px",
    "py",
    "pz",
];

/// The optional axis columns: all three or none.
pub const AXIS_COLUMNS: [&str; 3] = ["axis_x", "axis_y", "axis_z"];

/// Columns appended to the output.
pub const OUTPUT_COLUMNS: [&str; 12] = [
    "bx", "by", "bz", "dbx_dx", "dbx_dy", "dbx_dz", "dby_dx", "dby_dy", "dby_dz", "dbz_dx",
    "dbz_dy", "dbz_dz",
];

/// What went wrong with a field request. Rows count data rows from 1 (the header is line 1).
#[derive(Debug, Error)]
pub enum FieldToolError {
    /// The CSV could not be read at all.
    #[error("cannot read CSV: {0}")]
    Csv(#[from] csv::Error),
    /// Writing the output failed.
    #[error("cannot write output: {0}")]
    Io(#[from] std::io::Error),
    /// A required column is absent.
    #[error("missing column `{column}` (required: {})", REQUIRED_COLUMNS.join(", "))]
    MissingColumn {
        /// The column.
        column: String,
    },
    /// Only some of the axis columns are present.
    #[error("axis columns must be all of axis_x, axis_y, axis_z or none; `{column}` is missing")]
    PartialAxis {
        /// The missing axis column.
        column: String,
    },
    /// A value is not a finite number.
    #[error("row {row} (line {line}), column `{column}`: {why} (value {value:?})")]
    BadValue {
        /// Data row, from 1.
        row: u64,
        /// Line in the file.
        line: u64,
        /// Column name.
        column: String,
        /// The text found.
        value: String,
        /// Why it is rejected.
        why: &'static str,
    },
    /// The loop or point is invalid physically (on the wire, zero radius, zero axis).
    #[error("row {row} (line {line}): {source}")]
    Field {
        /// Data row, from 1.
        row: u64,
        /// Line in the file.
        line: u64,
        /// The field model's error.
        source: magnav_core::FieldError,
    },
    /// The field at the row's point, times its current, is beyond f64 (turns and current of
    /// 1e300 each): written, it would be `inf`.
    #[error("row {row} (line {line}): the field times the current overflows (not finite)")]
    Overflow {
        /// Data row, from 1.
        row: u64,
        /// Line in the file.
        line: u64,
    },
    /// The input has a header and no rows.
    #[error("the input has no data rows")]
    Empty,
}

/// Reads loops and points from `input`, writes them with B and gradient appended to `output`.
///
/// Returns the number of rows written.
///
/// # Errors
/// Any [`FieldToolError`]; nothing is written to `output` then.
pub fn run(input: impl Read, mut output: impl Write) -> Result<usize, FieldToolError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(input);
    let headers = reader.headers()?.clone();
    let index_of = |name: &str| headers.iter().position(|h| h == name);
    let mut required = [0usize; 9];
    for (slot, name) in required.iter_mut().zip(REQUIRED_COLUMNS) {
        *slot = index_of(name).ok_or_else(|| FieldToolError::MissingColumn {
            column: name.to_owned(),
        })?;
    }
    let axis_found: Vec<Option<usize>> = AXIS_COLUMNS.iter().map(|c| index_of(c)).collect();
    let axis = if axis_found.iter().all(Option::is_none) {
        None
    } else if let Some(missing) = axis_found.iter().position(Option::is_none) {
        return Err(FieldToolError::PartialAxis {
            column: AXIS_COLUMNS[missing].to_owned(),
        });
    } else {
        Some(axis_found.iter().flatten().copied().collect::<Vec<_>>())
    };

    let mut rows = Vec::new();
    for (k, record) in reader.records().enumerate() {
        let record = record?;
        let row = k as u64 + 1;
        let line = record.position().map_or(row + 1, csv::Position::line);
        let number = |col: usize| -> Result<f64, FieldToolError> {
            let text = record.get(col).unwrap_or("");
            let bad = |why| FieldToolError::BadValue {
                row,
                line,
                column: headers.get(col).unwrap_or("?").to_owned(),
                value: text.to_owned(),
                why,
            };
            let v: f64 = text.parse().map_err(|_| bad("not a number"))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(bad("not finite"))
            }
        };
        let mut v = [0.0; 9];
        for (slot, &col) in v.iter_mut().zip(&required) {
            *slot = number(col)?;
        }
        let axis_world = match &axis {
            None => Vec3::Z,
            Some(cols) => Vec3::new(number(cols[0])?, number(cols[1])?, number(cols[2])?),
        };
        let [radius, cx, cy, cz, turns, current, px, py, pz] = v;
        let field_err = |source| FieldToolError::Field { row, line, source };
        let coil = CircularLoop::new(Vec3::new(cx, cy, cz), axis_world, radius, turns)
            .map_err(field_err)?;
        let sample = coil
            .field_per_ampere(Vec3::new(px, py, pz))
            .map_err(field_err)?
            .scaled(current);
        if !(sample.b.is_finite() && sample.grad.is_finite()) {
            return Err(FieldToolError::Overflow { row, line });
        }
        let mut out: Vec<String> = record.iter().map(str::to_owned).collect();
        out.extend(sample.b.to_array().iter().map(|x| shortest(*x)));
        for i in 0..3 {
            for j in 0..3 {
                out.push(shortest(sample.dbi_dxj(i, j)));
            }
        }
        rows.push(out);
    }
    if rows.is_empty() {
        return Err(FieldToolError::Empty);
    }

    let mut writer = csv::Writer::from_writer(Vec::new());
    let mut header_out: Vec<&str> = headers.iter().collect();
    header_out.extend(OUTPUT_COLUMNS);
    writer.write_record(&header_out)?;
    for r in &rows {
        writer.write_record(r)?;
    }
    let bytes = writer
        .into_inner()
        .map_err(|e| FieldToolError::Io(e.into_error()))?;
    output.write_all(&bytes)?;
    Ok(rows.len())
}
