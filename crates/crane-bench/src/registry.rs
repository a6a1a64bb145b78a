//! The planner registry: one line per planner, a name, a description and a constructor
//! of (optional path planner, controller) from the scenario (which carries the
//! `[planners.<name>]` tables).

use crane_core::{Budget, Controller, PathPlanner, Scenario};

/// What a registry constructor builds for one scenario.
pub struct PlannerPair {
    /// The offline path planner, if the entry plans a path first.
    pub planner: Option<Box<dyn PathPlanner>>,
    /// The budget for the path planner.
    pub budget: Budget,
    /// The feedback controller run every control step.
    pub controller: Box<dyn Controller>,
    /// The resolved configuration, for `meta.json`.
    pub config: String,
}

/// A constructor: builds the planner for a scenario, or says why it cannot.
pub type Constructor = fn(&Scenario) -> Result<PlannerPair, String>;

/// One registered planner.
#[derive(Clone, Copy)]
pub struct PlannerEntry {
    /// Name used on the command line and in the CSV.
    pub name: &'static str,
    /// One-line description for `--list`.
    pub description: &'static str,
    /// The constructor.
    pub build: Constructor,
    /// Whether it can run here (e.g. its model file exists); `Err` says why not.
    pub available: fn() -> Result<(), String>,
}

impl std::fmt::Debug for PlannerEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlannerEntry")
            .field("name", &self.name)
            .finish()
    }
}

fn always() -> Result<(), String> {
    Ok(())
}

/// The planners.
#[derive(Debug, Clone, Default)]
pub struct Registry {
    /// Entries in display order.
    pub entries: Vec<PlannerEntry>,
}

impl Registry {
    /// The built-in planners of this workspace.
    pub fn builtin() -> Registry {
        let _ = always;
        Registry { entries: vec![] }
    }

    /// The entry called `name`.
    pub fn get(&self, name: &str) -> Option<&PlannerEntry> {
        self.entries.iter().find(|e| e.name == name)
    }

    /// The entries that can run here.
    pub fn available(&self) -> Vec<&PlannerEntry> {
        self.entries
            .iter()
            .filter(|e| (e.available)().is_ok())
            .collect()
    }
}
