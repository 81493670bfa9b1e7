//! MovingAI benchmark files: `.map` grids and version-1 `.scen` scenario lists.
//!
//! Format: <https://movingai.com/benchmarks/formats.html>. Tolerated as the real files need:
//! CRLF line endings, trailing blank lines, header lines in any order. A file's row y becomes grid
//! row y (so the picture appears mirrored in the world frame; coordinates match the `.scen` files).

use std::path::Path;

use magnav_core::Cell;
use thiserror::Error;

use crate::grid::{Connectivity, GridError, OccupancyGrid};

/// A MovingAI I/O error; parse errors carry the file and 1-based line.
#[derive(Debug, Error)]
pub enum MovingAiError {
    /// The file could not be read.
    #[error("{file}: {source}")]
    Io {
        /// Path of the file.
        file: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is malformed.
    #[error("{file}:{line}: {message}")]
    Parse {
        /// Path (or name) of the file.
        file: String,
        /// 1-based line number (the last line + 1 for a missing line at the end).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The map's size cannot make a grid.
    #[error("{file}: {source}")]
    Grid {
        /// Path of the file.
        file: String,
        /// The underlying error.
        source: GridError,
    },
}

/// A parsed `.map`: passability only (`.`, `G`, `S` pass; `@`, `O`, `T`, `W` block).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MovingAiMap {
    /// Width in cells.
    pub width: u32,
    /// Height in cells.
    pub height: u32,
    /// Row-major passability, `passable[y * width + x]`.
    pub passable: Vec<bool>,
}

impl MovingAiMap {
    /// The map as an occupancy grid (unit cells, origin 0).
    ///
    /// # Errors
    /// [`GridError`] when the size is not representable.
    pub fn to_grid(&self, connectivity: Connectivity) -> Result<OccupancyGrid, GridError> {
        OccupancyGrid::from_passable(self.width, self.height, &self.passable, connectivity)
    }
}

/// One row of a `.scen` file.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// 1-based line in the scenario file.
    pub line: usize,
    /// Bucket (floor(optimal / 4) in the published files).
    pub bucket: u32,
    /// Map path as written in the file.
    pub map: String,
    /// Map width the scenario expects.
    pub map_width: u32,
    /// Map height the scenario expects.
    pub map_height: u32,
    /// Start cell.
    pub start: Cell,
    /// Goal cell.
    pub goal: Cell,
    /// Optimal 8-connected, no-corner-cutting length in cell units.
    pub optimal: f64,
}

fn parse_err(file: &str, line: usize, message: impl Into<String>) -> MovingAiError {
    MovingAiError::Parse {
        file: file.to_owned(),
        line,
        message: message.into(),
    }
}

fn read(path: &Path) -> Result<String, MovingAiError> {
    std::fs::read_to_string(path).map_err(|source| MovingAiError::Io {
        file: path.display().to_string(),
        source,
    })
}

/// Reads and parses a `.map` file.
///
/// # Errors
/// [`MovingAiError::Io`] or [`MovingAiError::Parse`].
pub fn load_map(path: &Path) -> Result<MovingAiMap, MovingAiError> {
    parse_map(&read(path)?, &path.display().to_string())
}

/// Reads and parses a `.scen` file.
///
/// # Errors
/// [`MovingAiError::Io`] or [`MovingAiError::Parse`].
pub fn load_scenarios(path: &Path) -> Result<Vec<Scenario>, MovingAiError> {
    parse_scenarios(&read(path)?, &path.display().to_string())
}

/// Parses `.map` text; `file` names it in errors.
///
/// # Errors
/// [`MovingAiError::Parse`] with the offending line.
pub fn parse_map(text: &str, file: &str) -> Result<MovingAiMap, MovingAiError> {
    let mut lines = text.split('\n').map(|l| l.strip_suffix('\r').unwrap_or(l));
    let mut line_no = 0usize;
    let (mut width, mut height, mut typed) = (None, None, false);
    loop {
        let Some(line) = lines.next() else {
            return Err(parse_err(file, line_no + 1, "missing `map` line"));
        };
        line_no += 1;
        let mut words = line.split_whitespace();
        match (words.next(), words.next(), words.next()) {
            (None, ..) => {}
            (Some("map"), None, _) => break,
            (Some("type"), Some(_), None) => typed = true,
            (Some(key @ ("height" | "width")), Some(v), None) => {
                let n: u32 = v
                    .parse()
                    .ok()
                    .filter(|&n| n > 0)
                    .ok_or_else(|| parse_err(file, line_no, format!("bad {key} `{v}`")))?;
                if key == "height" {
                    height = Some(n);
                } else {
                    width = Some(n);
                }
            }
            _ => {
                return Err(parse_err(
                    file,
                    line_no,
                    format!("unexpected header line `{line}`"),
                ));
            }
        }
    }
    if !typed {
        return Err(parse_err(file, line_no, "header has no `type` line"));
    }
    let (Some(width), Some(height)) = (width, height) else {
        return Err(parse_err(file, line_no, "header lacks `height` or `width`"));
    };
    let cells = u64::from(width) * u64::from(height);
    if cells > crate::grid::MAX_CELLS {
        return Err(parse_err(
            file,
            line_no,
            format!("map {width}x{height} is too large"),
        ));
    }
    let mut passable = Vec::with_capacity(cells as usize);
    for row in 0..height {
        let Some(line) = lines.next() else {
            return Err(parse_err(
                file,
                line_no + 1,
                format!("expected {height} map rows, found {row}"),
            ));
        };
        line_no += 1;
        if line.len() != width as usize {
            return Err(parse_err(
                file,
                line_no,
                format!(
                    "row has {} characters, expected {width}",
                    line.chars().count()
                ),
            ));
        }
        for (col, ch) in line.chars().enumerate() {
            passable.push(match ch {
                '.' | 'G' | 'S' => true,
                '@' | 'O' | 'T' | 'W' => false,
                other => {
                    return Err(parse_err(
                        file,
                        line_no,
                        format!("unknown cell character `{other}` in column {}", col + 1),
                    ));
                }
            });
        }
    }
    for line in lines {
        line_no += 1;
        if !line.trim().is_empty() {
            return Err(parse_err(file, line_no, "text after the last map row"));
        }
    }
    Ok(MovingAiMap {
        width,
        height,
        passable,
    })
}

/// Parses `.scen` (version 1) text; `file` names it in errors.
///
/// # Errors
/// [`MovingAiError::Parse`] with the offending line.
pub fn parse_scenarios(text: &str, file: &str) -> Result<Vec<Scenario>, MovingAiError> {
    let mut out = Vec::new();
    let mut seen_version = false;
    for (k, raw) in text.split('\n').enumerate() {
        let line_no = k + 1;
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        if line.trim().is_empty() {
            continue;
        }
        if !seen_version {
            let mut w = line.split_whitespace();
            match (w.next(), w.next(), w.next()) {
                (Some("version"), Some("1" | "1.0"), None) => {
                    seen_version = true;
                    continue;
                }
                _ => {
                    return Err(parse_err(
                        file,
                        line_no,
                        "expected `version 1` as the first line",
                    ));
                }
            }
        }
        let mut fields: Vec<&str> = line.split('\t').collect();
        if fields.len() != 9 {
            // Some tools rewrite tabs as spaces; map names never contain whitespace in the sets.
            fields = line.split_whitespace().collect();
        }
        if fields.len() != 9 {
            return Err(parse_err(
                file,
                line_no,
                format!("expected 9 tab-separated fields, found {}", fields.len()),
            ));
        }
        let int = |i: usize, name: &str| -> Result<u32, MovingAiError> {
            fields[i]
                .trim()
                .parse()
                .map_err(|_| parse_err(file, line_no, format!("bad {name} `{}`", fields[i])))
        };
        let optimal: f64 = fields[8]
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| {
                parse_err(file, line_no, format!("bad optimal length `{}`", fields[8]))
            })?;
        let s = Scenario {
            line: line_no,
            bucket: int(0, "bucket")?,
            map: fields[1].trim().to_owned(),
            map_width: int(2, "map width")?,
            map_height: int(3, "map height")?,
            start: Cell::new(int(4, "start x")?, int(5, "start y")?),
            goal: Cell::new(int(6, "goal x")?, int(7, "goal y")?),
            optimal,
        };
        for (what, c) in [("start", s.start), ("goal", s.goal)] {
            if c.x >= s.map_width || c.y >= s.map_height {
                return Err(parse_err(
                    file,
                    line_no,
                    format!(
                        "{what} {c:?} outside the {}x{} map",
                        s.map_width, s.map_height
                    ),
                ));
            }
        }
        out.push(s);
    }
    if !seen_version {
        return Err(parse_err(
            file,
            1,
            "empty scenario file (no `version 1` line)",
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn line_of(e: MovingAiError) -> usize {
        match e {
            MovingAiError::Parse { line, .. } => line,
            other => panic!("not a parse error: {other}"),
        }
    }

    #[test]
    fn parses_crlf_map_without_final_newline() {
        let m = parse_map(
            "type octile\r\nheight 2\r\nwidth 3\r\nmap\r\n.@T\r\nG.S",
            "m",
        )
        .unwrap();
        assert_eq!((m.width, m.height), (3, 2));
        assert_eq!(m.passable, vec![true, false, false, true, true, true]);
    }

    #[test]
    fn map_errors_name_the_line() {
        let bad_char = "type octile\nheight 2\nwidth 2\nmap\n..\n.x\n";
        assert_eq!(line_of(parse_map(bad_char, "m").unwrap_err()), 6);
        let short_row = "type octile\nheight 2\nwidth 2\nmap\n..\n.\n";
        assert_eq!(line_of(parse_map(short_row, "m").unwrap_err()), 6);
        let missing_row = "type octile\nheight 2\nwidth 2\nmap\n..\n";
        assert_eq!(line_of(parse_map(missing_row, "m").unwrap_err()), 6);
        let bad_header = "type octile\nheight two\nwidth 2\nmap\n..\n..\n";
        assert_eq!(line_of(parse_map(bad_header, "m").unwrap_err()), 2);
        let extra = "type octile\nheight 1\nwidth 2\nmap\n..\n..\n";
        assert_eq!(line_of(parse_map(extra, "m").unwrap_err()), 6);
        let e = parse_map(bad_char, "dir/x.map").unwrap_err().to_string();
        assert!(e.starts_with("dir/x.map:6:"), "{e}");
    }

    #[test]
    fn parses_scenarios_and_skips_blank_lines() {
        let text = "version 1\n0\tmaps/a.map\t4\t3\t1\t2\t3\t0\t3.41421\n\n";
        let s = parse_scenarios(text, "s").unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].start, Cell::new(1, 2));
        assert_eq!(s[0].goal, Cell::new(3, 0));
        assert_eq!((s[0].map_width, s[0].map_height), (4, 3));
        assert_eq!(s[0].line, 2);
        assert!((s[0].optimal - 3.41421).abs() < 1e-12);
    }

    #[test]
    fn scenario_errors_name_the_line() {
        assert_eq!(line_of(parse_scenarios("version 2\n", "s").unwrap_err()), 1);
        let few = "version 1\n0\ta\t4\t3\t1\t2\t3\t0\t1\n0\ta\t4\t3\t1\t2\t3\n";
        assert_eq!(line_of(parse_scenarios(few, "s").unwrap_err()), 3);
        let nan = "version 1\n0\ta\t4\t3\t1\t2\t3\t0\tx\n";
        assert_eq!(line_of(parse_scenarios(nan, "s").unwrap_err()), 2);
        let outside = "version 1\n\n0\ta\t4\t3\t4\t2\t3\t0\t1\n";
        assert_eq!(line_of(parse_scenarios(outside, "s").unwrap_err()), 3);
        assert_eq!(line_of(parse_scenarios("", "s").unwrap_err()), 1);
    }
}
