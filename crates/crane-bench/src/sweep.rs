//! Sweeps: every planner on a grid of scenario variants.
//!
//! `--sweep FIELD=V1,V2,...` names a scenario field ([`crane_core::overrides`]) and its
//! values (TOML values, bare words, or ranges `START:STOP:STEP` with STOP included);
//! several `--sweep`s make a grid, the first varying slowest. Each cell is the scenario
//! with the cell's values set and validated like any scenario file, so a value out of
//! range is refused with the field's own message before any episode. The targets are
//! drawn from the same seeds in every cell, so where the target region is not swept
//! every cell runs the same targets.
//!
//! A sweep writes `sweep.csv` (one row per cell and planner, a PPO model's training
//! seeds pooled: the swept values, the placement and reach rates with 95 % Wilson
//! intervals, the median time over the lower bound, the median time and largest swing)
//! and, per swept field, the success, time and swing against the field's values, one
//! line per planner with its interval or interquartile band (cells that share the
//! field's value pooled).

use std::path::Path;
use std::sync::Arc;

use crane_core::{FieldSet, Scenario, overrides::show_value};

use crate::error::BenchError;
use crate::metrics::{Criterion, EpisodeRecord, Summary};
use crate::output::{PendingFiles, csv};
use crate::plots;

/// The most cells a sweep may have.
pub const MAX_CELLS: usize = 10_000;

/// A sweep specification that does not parse, or a grid that is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// Not `FIELD=...`.
    #[error("`{0}`: expected FIELD=V1,V2,... or FIELD=START:STOP:STEP")]
    Syntax(String),
    /// A value list with an empty item.
    #[error("`{0}`: an empty value")]
    EmptyValue(String),
    /// A value list without values.
    #[error("`{0}`: no values")]
    NoValues(String),
    /// Too many values for one axis.
    #[error("`{0}`: more than {MAX_CELLS} values")]
    TooManyValues(String),
    /// A range that is not three numbers, or not increasing by a positive step.
    #[error(
        "`{0}`: a range is START:STOP:STEP, three numbers with START <= STOP and a positive STEP"
    )]
    Range(String),
    /// The field path or a value is refused as a setting.
    #[error(transparent)]
    Field(#[from] crane_core::OverrideError),
    /// A field swept by two axes.
    #[error("field `{0}` is swept twice")]
    SweptTwice(String),
    /// More cells than [`MAX_CELLS`].
    #[error("the sweep has {0} cells, more than {MAX_CELLS}")]
    TooManyCells(usize),
}

/// One swept field and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The field's path in the scenario file.
    pub path: String,
    /// Its values, in order.
    pub values: Vec<toml::Value>,
}

impl Axis {
    /// Parses `FIELD=V1,V2,...` (commas inside `[...]` belong to the value) or
    /// `FIELD=START:STOP:STEP`.
    pub fn parse(spec: &str) -> Result<Axis, SweepError> {
        let (path, list) = spec
            .split_once('=')
            .ok_or_else(|| SweepError::Syntax(spec.to_string()))?;
        let path = path.trim().to_string();
        // The path is checked the way a single setting's is.
        FieldSet::parse(&format!("{path}=0"))?;
        let mut values = Vec::new();
        for item in split_top(list) {
            let item = item.trim();
            if item.is_empty() {
                return Err(SweepError::EmptyValue(spec.to_string()));
            }
            match parse_range(item)? {
                Some(r) => values.extend(r),
                None => values.push(FieldSet::parse(&format!("{path}={item}"))?.value),
            }
            if values.len() > MAX_CELLS {
                return Err(SweepError::TooManyValues(spec.to_string()));
            }
        }
        if values.is_empty() {
            return Err(SweepError::NoValues(spec.to_string()));
        }
        Ok(Axis { path, values })
    }
}

/// Splits at the commas outside brackets.
fn split_top(s: &str) -> Vec<&str> {
    let (mut out, mut depth, mut start) = (Vec::new(), 0i32, 0);
    for (i, c) in s.char_indices() {
        match c {
            '[' | '{' => depth += 1,
            ']' | '}' => depth -= 1,
            ',' if depth == 0 => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&s[start..]);
    out
}

fn decimals(s: &str) -> usize {
    s.split_once('.').map_or(0, |(_, f)| f.len())
}

/// `START:STOP:STEP` (STOP included when the steps land on it): integers when all
/// three are, else floats rounded to the inputs' decimals. `None`: not a range.
fn parse_range(item: &str) -> Result<Option<Vec<toml::Value>>, SweepError> {
    let parts: Vec<&str> = item.split(':').map(str::trim).collect();
    if parts.len() != 3 {
        return Ok(None);
    }
    let nums: Vec<f64> = parts
        .iter()
        .map(|p| p.parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| SweepError::Range(item.to_string()))?;
    let (a, b, step) = (nums[0], nums[1], nums[2]);
    if !(step > 0.0) || !step.is_finite() || !a.is_finite() || !b.is_finite() || b < a {
        return Err(SweepError::Range(item.to_string()));
    }
    let n = ((b - a) / step + 1e-9).floor() as usize + 1;
    if n > MAX_CELLS {
        return Err(SweepError::TooManyValues(item.to_string()));
    }
    let ints = parts.iter().all(|p| p.parse::<i64>().is_ok());
    let d = parts.iter().map(|p| decimals(p)).max().unwrap_or(0);
    Ok(Some(
        (0..n)
            .map(|k| {
                let x = a + k as f64 * step;
                if ints {
                    toml::Value::Integer(x.round() as i64)
                } else {
                    toml::Value::Float(format!("{x:.d$}").parse().unwrap_or(x))
                }
            })
            .collect(),
    ))
}

/// The grid of a sweep: the cartesian product of its axes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Grid {
    /// The axes, the first varying slowest.
    pub axes: Vec<Axis>,
}

impl Grid {
    /// The grid of `axes`, refused when a field is swept twice or it has more than
    /// [`MAX_CELLS`] cells.
    pub fn new(axes: Vec<Axis>) -> Result<Grid, SweepError> {
        for (i, a) in axes.iter().enumerate() {
            if axes[..i].iter().any(|b| b.path == a.path) {
                return Err(SweepError::SweptTwice(a.path.clone()));
            }
        }
        let mut cells = 1usize;
        for a in &axes {
            cells = cells.saturating_mul(a.values.len());
        }
        if cells > MAX_CELLS {
            return Err(SweepError::TooManyCells(cells));
        }
        Ok(Grid { axes })
    }

    /// Whether there is nothing to sweep.
    pub fn is_empty(&self) -> bool {
        self.axes.is_empty()
    }

    /// The cells' settings, the first axis varying slowest (one empty cell for an
    /// empty grid).
    pub fn cells(&self) -> Vec<Vec<FieldSet>> {
        let mut cells: Vec<Vec<FieldSet>> = vec![Vec::new()];
        for a in &self.axes {
            cells = cells
                .into_iter()
                .flat_map(|c| {
                    a.values.iter().map(move |v| {
                        let mut c = c.clone();
                        c.push(FieldSet::new(a.path.clone(), v.clone()));
                        c
                    })
                })
                .collect();
        }
        cells
    }

    /// The `--sweep` arguments that give this grid.
    pub fn specs(&self) -> Vec<String> {
        self.axes
            .iter()
            .map(|a| {
                let vals: Vec<String> = a.values.iter().map(show_value).collect();
                format!("{}={}", a.path, vals.join(","))
            })
            .collect()
    }
}

/// The scenario name of a sweep cell: the scenario's name and the cell's values,
/// `unloading_fence[rope.length_m=2.5]`.
pub fn cell_name(base: &str, sets: &[FieldSet]) -> String {
    let v: Vec<String> = sets.iter().map(ToString::to_string).collect();
    format!("{base}[{}]", v.join(" "))
}

/// One scenario of a sweep: the scenario as run (named by [`cell_name`]), the name of
/// the scenario it varies and the cell's values.
#[derive(Debug, Clone)]
pub struct Cell {
    /// The scenario of the cell.
    pub scenario: Arc<Scenario>,
    /// The swept scenario's own name.
    pub base: String,
    /// The cell's values, one per axis.
    pub sets: Vec<FieldSet>,
}

/// Every cell of `grid` for each of `bases` (scenario specs), validated: the cells of
/// the first base, then of the next. `sets` are applied first.
pub fn cells(bases: &[&str], sets: &[FieldSet], grid: &Grid) -> Result<Vec<Cell>, BenchError> {
    let mut out = Vec::new();
    for b in bases {
        for cell in grid.cells() {
            let all: Vec<FieldSet> = sets.iter().cloned().chain(cell.iter().cloned()).collect();
            let mut s = Scenario::resolve_with(b, &all)?;
            let base = s.name.clone();
            s.name = cell_name(&base, &cell);
            out.push(Cell {
                scenario: Arc::new(s),
                base,
                sets: cell,
            });
        }
    }
    Ok(out)
}

/// The columns of `summary.csv` that `sweep.csv` repeats per cell and planner, after
/// the swept fields' columns; written as `summary.csv` writes them (one format per
/// column), then `success_criterion`.
pub const SWEEP_COLUMNS: [&str; 17] = [
    "planner",
    "episodes",
    "set_down_rate",
    "set_down_ci_low",
    "set_down_ci_high",
    "set_down_time_ratio_median",
    "placement_rate",
    "placement_ci_low",
    "placement_ci_high",
    "reach_rate",
    "reach_ci_low",
    "reach_ci_high",
    "time_ratio_median",
    "place_time_ratio_median",
    "time_s_median",
    "max_swing_deg_median",
    "residual_swing_deg_median",
];

/// The bytes of `sweep.csv`: per cell (in grid order) and planner (PPO seeds pooled
/// under their model's name), `scenario`, one column per swept field, then
/// [`SWEEP_COLUMNS`] and `success_criterion`. `records` hold the cells' episodes under
/// the cells' names.
pub fn sweep_csv(
    grid: &Grid,
    cells: &[Cell],
    pooled: &[EpisodeRecord],
    criterion: Criterion,
) -> std::io::Result<Vec<u8>> {
    let header: Vec<String> = std::iter::once("scenario".to_string())
        .chain(grid.axes.iter().map(|a| a.path.clone()))
        .chain(SWEEP_COLUMNS.iter().map(|c| c.to_string()))
        .chain(["success_criterion".to_string()])
        .collect();
    let summaries = Summary::all(pooled);
    let mut rows = Vec::new();
    for c in cells {
        for s in summaries.iter().filter(|s| s.scenario == c.scenario.name) {
            let mut row = vec![c.base.clone()];
            row.extend(c.sets.iter().map(|f| show_value(&f.value)));
            let summary = crate::table::cells(s).map_err(std::io::Error::other)?;
            for col in SWEEP_COLUMNS {
                let (_, cell) = summary
                    .iter()
                    .find(|(name, _)| name == col)
                    .expect("every sweep column is a summary column");
                row.push(cell.clone());
            }
            row.push(criterion.name().to_string());
            rows.push(Ok(row));
        }
    }
    crate::table::write_rows(&header, rows.into_iter()).map_err(std::io::Error::other)
}

/// Queues the sweep's figures: per swept field, `sweep_<field>_success`, `_time` and
/// `_swing` (PNG and SVG) against the field's values.
pub fn add_sweep_plots(
    files: &mut PendingFiles,
    out: &Path,
    grid: &Grid,
    cells: &[Cell],
    pooled: &[EpisodeRecord],
    criterion: Criterion,
) -> Result<(), BenchError> {
    let planners = {
        let mut v: Vec<&str> = Vec::new();
        for r in pooled {
            if !v.contains(&r.planner.as_str()) {
                v.push(&r.planner);
            }
        }
        v
    };
    let bases = {
        let mut v: Vec<&str> = Vec::new();
        for c in cells {
            if !v.contains(&c.base.as_str()) {
                v.push(&c.base);
            }
        }
        v
    };
    for (ai, axis) in grid.axes.iter().enumerate() {
        let numeric: Option<Vec<f64>> = axis
            .values
            .iter()
            .map(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
            .collect();
        let xs: Vec<f64> = numeric
            .clone()
            .unwrap_or_else(|| (0..axis.values.len()).map(|i| i as f64).collect());
        let labels: Vec<String> = axis.values.iter().map(show_value).collect();
        let mut success = Vec::new();
        let mut time = Vec::new();
        let mut swing = Vec::new();
        for base in &bases {
            for p in &planners {
                let label = if bases.len() > 1 {
                    format!("{p} ({base})")
                } else {
                    p.to_string()
                };
                let (mut ok, mut t, mut sw) = (Vec::new(), Vec::new(), Vec::new());
                for (vi, x) in xs.iter().enumerate() {
                    let names: Vec<&str> = cells
                        .iter()
                        .filter(|c| c.base == *base && c.sets[ai].value == axis.values[vi])
                        .map(|c| c.scenario.name.as_str())
                        .collect();
                    let mine: Vec<&EpisodeRecord> = pooled
                        .iter()
                        .filter(|r| r.planner == *p && names.contains(&r.scenario.as_str()))
                        .collect();
                    if mine.is_empty() {
                        continue;
                    }
                    let s = Summary::of(&mine);
                    ok.push((*x, s.success_rate, s.success_ci_low, s.success_ci_high));
                    t.push((*x, s.time_s[0], s.time_s[1], s.time_s[2]));
                    sw.push((
                        *x,
                        s.max_swing_deg[0],
                        s.max_swing_deg[1],
                        s.max_swing_deg[2],
                    ));
                }
                let band = |points| plots::Band {
                    label: label.clone(),
                    points,
                };
                success.push(band(ok));
                time.push(band(t));
                swing.push(band(sw));
            }
        }
        let what = match criterion {
            Criterion::Place => "placed",
            Criterion::Reach => "reached",
            Criterion::SetDown => "set down",
        };
        let figures = [
            (
                "success",
                success,
                format!(
                    "Success ({what}) against {}: rate, 95 % Wilson interval",
                    axis.path
                ),
                "success rate",
            ),
            (
                "time",
                time,
                format!(
                    "Time to target against {}: median, interquartile band",
                    axis.path
                ),
                "time (s)",
            ),
            (
                "swing",
                swing,
                format!(
                    "Largest swing against {}: median, interquartile band",
                    axis.path
                ),
                "max swing (deg)",
            ),
        ];
        let x_labels = if numeric.is_some() {
            None
        } else {
            Some(labels.as_slice())
        };
        for (suffix, bands, title, y_desc) in figures {
            let stem = format!("sweep_{}_{suffix}", file_safe(&axis.path));
            for (p, b) in plots::render(
                out,
                &stem,
                (1100, 650),
                &|a| plots::sweep_lines(a, &bands, &title, &axis.path, y_desc, x_labels),
                &|a| plots::sweep_lines(a, &bands, &title, &axis.path, y_desc, x_labels),
            )? {
                files.add(p, b);
            }
        }
    }
    Ok(())
}

/// A field path as part of a file name (`obstacles.fence.size.2` as
/// `obstacles_fence_size_2`).
fn file_safe(path: &str) -> String {
    path.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// Queues `sweep.csv` and the sweep's figures.
pub(crate) fn add_sweep_outputs(
    files: &mut PendingFiles,
    out: &Path,
    grid: &Grid,
    cells: &[Cell],
    pooled: &[EpisodeRecord],
    (criterion, plots): (Criterion, bool),
) -> Result<(), BenchError> {
    files.add(
        out.join("sweep.csv"),
        csv("sweep.csv", sweep_csv(grid, cells, pooled, criterion))?,
    );
    if plots {
        add_sweep_plots(files, out, grid, cells, pooled, criterion)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shown(a: &Axis) -> Vec<String> {
        a.values.iter().map(show_value).collect()
    }

    #[test]
    fn values_lists_and_ranges() {
        let a = Axis::parse("rope.length_m=2:3:0.25").unwrap();
        assert_eq!(shown(&a), ["2.0", "2.25", "2.5", "2.75", "3.0"]);
        let a = Axis::parse("payload.mass_kg=100,150, 250").unwrap();
        assert_eq!(shown(&a), ["100", "150", "250"]);
        let a = Axis::parse("limits.max_steps=300:500:100").unwrap();
        assert_eq!(a.values, [300, 400, 500].map(toml::Value::Integer));
        let a = Axis::parse("target.center=[-3.5, 7.5, 0.4],[-3.5, 6.5, 0.4]").unwrap();
        assert_eq!(a.values.len(), 2);
        let a = Axis::parse("lidar.sees=obstacles,everything").unwrap();
        assert_eq!(shown(&a), ["obstacles", "everything"]);
        // 0.1 steps land on 0.3 without floating-point residue.
        let a = Axis::parse("x.y=0.1:0.3:0.1").unwrap();
        assert_eq!(shown(&a), ["0.1", "0.2", "0.3"]);
        for bad in [
            "rope.length_m",
            "rope.length_m=",
            "rope.length_m=1,,2",
            "rope.length_m=3:2:0.5",
            "rope.length_m=2:3:0",
            "rope.length_m=2:3:x",
            "rope..length_m=1",
            "rope.length_m=0:1:0.00001",
        ] {
            assert!(Axis::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_grid_is_the_product_first_axis_slowest_and_bounded() {
        let g = Grid::new(vec![
            Axis::parse("a.b=1,2").unwrap(),
            Axis::parse("c.d=x,y,z").unwrap(),
        ])
        .unwrap();
        let cells: Vec<String> = g.cells().iter().map(|c| cell_name("s", c)).collect();
        assert_eq!(
            cells,
            [
                "s[a.b=1 c.d=x]",
                "s[a.b=1 c.d=y]",
                "s[a.b=1 c.d=z]",
                "s[a.b=2 c.d=x]",
                "s[a.b=2 c.d=y]",
                "s[a.b=2 c.d=z]"
            ]
        );
        assert_eq!(g.specs(), ["a.b=1,2", "c.d=x,y,z"]);
        let big = |path: &str, n: usize| Axis::parse(&format!("{path}=1:{n}:1")).unwrap();
        assert!(Grid::new(vec![big("a.b", 100), big("c.d", 100)]).is_ok());
        let err = Grid::new(vec![big("a.b", 100), big("c.d", 101)]).unwrap_err();
        assert_eq!(err, SweepError::TooManyCells(10100));
        assert!(err.to_string().contains("10100 cells"), "{err}");
        let same = Grid::new(vec![big("a.b", 2), big("a.b", 3)]);
        assert_eq!(same.unwrap_err(), SweepError::SweptTwice("a.b".into()));
    }
}
