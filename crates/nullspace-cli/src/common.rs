#![allow(dead_code)]
//! Helpers shared by the subcommands: progress bars, timing, JSON output.

use indicatif::{ProgressBar, ProgressStyle};
use nullspace::{Error, Result};
use std::path::Path;
use std::time::Instant;

/// A progress bar on stderr for `len` units of work (hidden when stderr is not a terminal).
pub fn progress(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} {msg} ({elapsed}, eta {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// A spinner on stderr for work of unknown length.
pub fn spinner(what: &str) -> ProgressBar {
    let pb = ProgressBar::new_spinner();
    pb.set_style(ProgressStyle::with_template("{prefix:>12} {spinner} {msg} ({elapsed})").expect("valid template"));
    pb.set_prefix(what.to_string());
    pb.enable_steady_tick(std::time::Duration::from_millis(120));
    pb
}

/// Runs `f` and returns its value with the wall-clock seconds it took.
pub fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let v = f();
    (v, t.elapsed().as_secs_f64())
}

/// Where a JSON output came from: the library's version and the command line (argv). Flatten it
/// into a file's top level (`#[serde(flatten)] provenance: Provenance`) so that every output
/// records both, as `reproduce`'s do; labelled thesis values come from
/// `nullspace::experiments::tables::thesis_values`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Provenance {
    /// `nullspace::experiments::registry::VERSION`.
    pub version: &'static str,
    /// The command line, as the process received it.
    pub command: Vec<String>,
}

impl Provenance {
    /// This process's version and command line.
    pub fn here() -> Self {
        Provenance { version: nullspace::experiments::registry::VERSION, command: std::env::args().collect() }
    }
}

/// Serialises `value` as pretty JSON to `path`, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let s = serde_json::to_string_pretty(value).map_err(|e| Error::io(path, e))?;
    nullspace::data::atomic::write_string_atomic(path, &(s + "\n"))
}

/// Fails early, before minutes of computation, when the output file cannot be written there:
/// a missing directory, an existing path that is not a regular file, or an output that is, or
/// is inside, one of the command's `inputs` (the library's one output check).
pub fn check_output(path: &Path, inputs: &[&Path]) -> Result<()> {
    nullspace::data::atomic::check_output(path, inputs)
}

/// Prints a `note:` line on stderr for every existing output the command replaced.
pub fn note_replaced() {
    for p in nullspace::data::atomic::take_replaced() {
        eprintln!("note: replaced the existing '{}'", p.display());
    }
}

/// The command-line name of a clap value enum's variant (`closed-form`).
pub fn value_name<T: clap::ValueEnum>(v: &T) -> String {
    v.to_possible_value().map(|p| p.get_name().to_string()).unwrap_or_default()
}

pub use nullspace::format::fmt_num;

/// The value parser of an option that takes one of a closed set of names: `--help` lists them
/// (`[possible values: …]`, shell completion too), and a value becomes the library type through
/// its `FromStr`, whose error (naming the valid names) is clap's message.
#[derive(Clone)]
pub struct OneOf<T> {
    names: &'static [&'static str],
    _type: std::marker::PhantomData<fn() -> T>,
}

/// [`OneOf`] for `names`.
pub fn one_of<T>(names: &'static [&'static str]) -> OneOf<T> {
    OneOf { names, _type: std::marker::PhantomData }
}

impl<T> clap::builder::TypedValueParser for OneOf<T>
where
    T: std::str::FromStr + Clone + Send + Sync + 'static,
    T::Err: std::fmt::Display,
{
    type Value = T;

    fn parse_ref(
        &self,
        _cmd: &clap::Command,
        _arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> std::result::Result<T, clap::Error> {
        let text = value
            .to_str()
            .ok_or_else(|| clap::Error::raw(clap::error::ErrorKind::InvalidUtf8, "the value is not valid UTF-8\n"))?;
        text.parse::<T>().map_err(|e| clap::Error::raw(clap::error::ErrorKind::InvalidValue, format!("{e}\n")))
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        Some(Box::new(self.names.iter().map(|n| clap::builder::PossibleValue::new(*n))))
    }
}

/// `--dim S|auto` of every command that learns constraints: the constraint dimension `S ≥ 1`
/// given to the estimator for every group, or `auto`, chosen from each group's spectrum
/// (docs/constraint.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Dim {
    /// Chosen from the spectrum.
    #[default]
    Auto,
    /// Given.
    Given(usize),
}

impl Dim {
    /// The given `S` (`None`: auto), as the library's options take it.
    pub fn given(self) -> Option<usize> {
        match self {
            Dim::Auto => None,
            Dim::Given(s) => Some(s),
        }
    }
}

impl std::str::FromStr for Dim {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim() {
            "auto" => Ok(Dim::Auto),
            t => match t.parse::<usize>() {
                Ok(d) if d >= 1 => Ok(Dim::Given(d)),
                _ => Err(Error::Invalid(format!("expected 'auto' or a constraint dimension S ≥ 1, got '{s}'"))),
            },
        }
    }
}

impl std::fmt::Display for Dim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Dim::Auto => f.write_str("auto"),
            Dim::Given(s) => write!(f, "{s}"),
        }
    }
}

/// `--noise PERCENT --noise-kind policy|observation`, shared by every command that simulates.
#[derive(clap::Args, Clone, Debug)]
pub struct NoiseArgs {
    /// Noise level in per cent of the policy's norm (e.g. 2 for 2 %); default none.
    #[arg(long, default_value_t = 0.0, value_name = "PERCENT", allow_negative_numbers = true)]
    pub noise: f64,
    /// Where the noise enters: `policy` (before projection: u = N(π + ε), the thesis' setting) or
    /// `observation` (sensor noise on the observed action: u = Nπ + ε).
    #[arg(long, default_value = "policy", value_parser = one_of::<nullspace::sim::NoiseKind>(&nullspace::sim::NoiseKind::NAMES))]
    pub noise_kind: nullspace::sim::NoiseKind,
}

impl NoiseArgs {
    /// The simulator's noise (level as a fraction), or an error for a bad level or kind.
    pub fn noise(&self) -> Result<nullspace::sim::Noise> {
        let kind = self.noise_kind;
        if !self.noise.is_finite() || self.noise < 0.0 {
            return Err(Error::Invalid(format!("--noise must be a non-negative percentage, got {}", self.noise)));
        }
        Ok(nullspace::sim::Noise::new(self.noise / 100.0, kind))
    }
}

/// `--robot`, `--tip`, `--base` and `--scene`: the arm a wiping run drives and its scene (flatten
/// into the Args of a command that simulates wiping on an arm it is given).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ArmArgs {
    /// The arm: a preset (lwr3, ur5, panda), a DH table (FILE.toml) or a URDF (FILE.urdf, with
    /// --tip/--base) of six or more joints (docs/robots.md). Default: the LWR-III of the thesis.
    #[arg(long, value_name = "PRESET|FILE.toml|FILE.urdf")]
    pub robot: Option<String>,
    #[command(flatten)]
    pub chain: ChainArgs,
    /// The wiping scene (TOML, docs/robots.md): ready pose, surface origin, draws, radius.
    /// Default: the arm's (the LWR-III's and the Panda's presets, else derived from the arm).
    #[arg(long, value_name = "SCENE.toml")]
    pub scene: Option<std::path::PathBuf>,
}

impl ArmArgs {
    /// The arm and its scene.
    pub fn load(&self) -> Result<(nullspace::robot::Robot, nullspace::sim::Scene)> {
        let robot = self.chain.load_opt(self.robot.as_deref())?.unwrap_or_else(nullspace::robot::Robot::lwr3);
        let scene = match &self.scene {
            Some(p) => nullspace::sim::Scene::from_toml_file(p, &robot)?,
            None => nullspace::sim::Scene::for_robot(&robot)?,
        };
        Ok((robot, scene))
    }
}

/// `--tip LINK` and `--base LINK`: the chain of a URDF `--robot` (flatten into a command's Args
/// beside its `--robot`).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ChainArgs {
    /// With a URDF --robot: the tool link the chain ends at. Default: the end of the only (or the
    /// longest) chain.
    #[arg(long, value_name = "LINK")]
    pub tip: Option<String>,
    /// With a URDF --robot: the link the chain starts from (the base frame). Default: the root.
    #[arg(long, value_name = "LINK")]
    pub base: Option<String>,
}

impl ChainArgs {
    /// The robot `--robot` names (a preset, a DH table `.toml` or a URDF `.urdf`) with this chain.
    pub fn load(&self, robot: &str) -> Result<nullspace::robot::Robot> {
        nullspace::robot::Robot::load(robot, &self.ends())
    }

    /// [`ChainArgs::load`] of an optional `--robot`; `--tip`/`--base` without it are an error.
    pub fn load_opt(&self, robot: Option<&str>) -> Result<Option<nullspace::robot::Robot>> {
        match robot {
            Some(r) => self.load(r).map(Some),
            None if self.tip.is_some() || self.base.is_some() => Err(Error::Invalid(
                "--tip and --base choose the chain of a URDF --robot; give --robot FILE.urdf".into(),
            )),
            None => Ok(None),
        }
    }

    /// The chain's ends.
    pub fn ends(&self) -> nullspace::robot::ChainEnds {
        nullspace::robot::ChainEnds { base: self.base.clone(), tip: self.tip.clone() }
    }
}
