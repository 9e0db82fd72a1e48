//! `nullspace learn`: constraints per demonstration, then the policy, into one model bundle.

use crate::common::{fmt_num, spinner, timed};
use nullspace::constraint::{PhiSpec, TaskFeatures};
use nullspace::data::atomic::{check_distinct, check_output, check_output_dir};
use nullspace::pipeline::{learn, LearnOptions};
use nullspace::policy::Method;
use nullspace::recording::rosbag::tf::TaskSource;
use nullspace::recording::{
    read_demonstrations, BagOptions, ColumnSelection, RecordingOptions, StampSource, VelocityAt, VelocitySource,
    DIR_FORMAT,
};
use nullspace::robot::Robot;
use nullspace::{Error, Result};
use std::path::{Path, PathBuf};

/// The manual part of `learn --help`, after the options.
const LONG_HELP: &str = "\
DATA are Dataset files (.npz, or CSV with columns x0…, u0…), CSV files exported from a ROS
bag (a time stamp column in integer nanoseconds — %time, time, timestamp, … — then position,
joint or quaternion columns), or ROS 2 bags: a rosbag2 directory (metadata.yaml, MCAP or
SQLite 3 storage) or a single .mcap or .db3 file, whose sensor_msgs/msg/JointState messages on
--topic are matched to the joint order (--joints) by name. A bag is read as a ROS-bag CSV is,
its states the joint positions (then task-point coordinates with --task-frame or --task-topic). For a ROS-bag CSV the states are the recorded positions and the
actions their velocities, estimated by Savitzky–Golay fits in the real time stamps after
quaternion sign-flip glitches and isolated jumps are dropped (a warning counts them). Each
ROS-bag file is one demonstration and one constraint group; a Dataset file brings its own
groups. Groups are numbered 0, 1, … in file order.

For every group the constraint Λ̃ is the closed-form estimate (thesis §3.3.1); then the
policy π̃ is learnt on all groups with LWCP (using each sample's Ñ) or LWCC. Φ_A is, in this
order: the robot's Jacobian (--robot), RBF features (--state-dependent), Phi_A from the data,
or rbf:auto (per group the constant model, a constraint on the joint velocities themselves, or
an RBF model, chosen by cross-validated NPOE as learn-constraint does).

Velocities of recorded positions are the full executed actions u_full = A⁺b + Nπ. Without
--task-features they are taken as the null-space part u = Nπ, which holds only when the task
part b is zero (e.g. coordinates held still). With --task-features F the recorded velocities are
taken as u_full: Λ̃ is the forced-action estimate (docs/methods.md §3.1) with the task b(x) = W_b Φ_b(x)
linear in the features F, and the policy is learnt from u_n = Ñ(x_n) u_full,n, which is exactly
N π when Ñ = N, since N A⁺ = 0.

MODEL_DIR receives bundle.json, constraint.json (with the robot's DH table for --robot),
policy.json, report.json and report.txt; it is built next to the target and swapped into place,
so it appears complete or not at all. An existing MODEL_DIR is replaced only when it is empty or a
bundle holding nothing else (a note says so); otherwise it is refused and left alone. Formats:
docs/recordings.md; outputs and input limits: docs/robustness.md.

Example:
  nullspace learn demo1.csv demo2.csv demo3.csv --robot lwr3 --out model/
  nullspace learn bag1/ bag2/ --joints j1,j2,j3,j4,j5,j6,j7 --robot lwr3 --out model/
  nullspace learn wipe1.csv wipe2.csv --robot lwr3 --jacobian axes --task-features fk --out model/
  nullspace predict model/ states.csv --out pred.csv";

/// Learn constraints and policy from recorded demonstrations into one model bundle.
#[derive(clap::Args)]
#[command(after_long_help = LONG_HELP)]
pub struct Args {
    /// Demonstration files: .npz, Dataset CSV, ROS-bag CSV or ROS 2 bags (a rosbag2 directory,
    /// .mcap or .db3; one bag per demonstration).
    #[arg(required = true, value_name = "DATA")]
    pub data: Vec<PathBuf>,
    /// The model bundle directory to write. An existing bundle there is replaced (with a note);
    /// any other existing path, or a bundle holding files of its own, is refused.
    #[arg(long, value_name = "MODEL_DIR")]
    pub out: PathBuf,
    /// Robot whose Jacobian at the joint angles (the first Q state entries) gives Φ_A: a preset
    /// (lwr3, ur5) or a robot TOML file. Its joint count must equal the data's action count.
    #[arg(long, value_name = "PRESET|FILE.toml|FILE.urdf", conflicts_with = "state_dependent")]
    pub robot: Option<String>,
    #[command(flatten)]
    pub chain: crate::common::ChainArgs,
    /// With --robot: the geometric Jacobian (6×Q, end-effector coordinate constraints) or the
    /// frame-axes Jacobian (9×Q, position and tool axes, e.g. surface constraints).
    #[arg(long, value_enum, default_value_t = JacobianArg::Geometric, value_name = "geometric|axes", requires = "robot")]
    pub jacobian: JacobianArg,
    /// A state-dependent constraint with unknown Jacobian: Φ_A = φ(x) ⊗ I_Q with K normalised
    /// Gaussian RBFs on k-means centres of each group's states, written rbf:K; rbf:auto chooses
    /// per group between the constant model and RBF models of several sizes by cross-validated
    /// NPOE on contiguous blocks (docs/constraint.md).
    #[arg(long, value_name = "rbf:K|rbf:auto", value_parser = parse_rbf)]
    pub state_dependent: Option<PhiSpec>,
    /// The recorded actions are full actions with a task part linear in these task features Φ_b:
    /// `constant` (1), `state` ((x, 1)) or `fk` ((t, x_T, y_T, 1) of the end effector; needs
    /// --robot). Λ̃ is then the forced-action estimate and the policy is learnt from Ñ u_full.
    #[arg(long, value_name = "constant|state|fk")]
    pub task_features: Option<TaskFeatures>,
    /// Constraint dimension S of every group, or `auto` (the default: chosen from each group's spectrum).
    #[arg(long, default_value = "auto", value_name = "S|auto")]
    pub dim: crate::common::Dim,
    /// Policy objective: lwcp (constrained policy learning with the learnt Ñ, thesis eq. 3.11)
    /// or lwcc (constraint-consistent learning, eq. 2.14).
    #[arg(long, default_value = "lwcp", value_name = "lwcp|lwcc", value_parser = parse_method)]
    pub method: Method,
    /// The policy's model class, as `learn-policy --model`: `auto` (the default: every candidate
    /// of docs/policy.md's family scored by leave-one-group-out cross-validation, the task-space
    /// members when --robot and the data's task points allow them), `local`, `rbf:K`, `poly:D`,
    /// `additive:K` or a `task:…` member.
    #[arg(long, value_name = "auto|local|CLASS")]
    pub model: Option<String>,
    /// Receptive-field scale factor s of local models: var = σ(X)/s (thesis eq. 3.28); larger s,
    /// thinner fields and more local models. Giving it (without --model) fits local models.
    #[arg(long, value_name = "S")]
    pub scale: Option<f64>,
    /// Seed of the k-means placement of receptive fields and RBF centres.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub seed: u64,
    /// ROS-bag CSV: Savitzky–Golay window in samples (odd).
    #[arg(long, default_value_t = 9, value_name = "N")]
    pub window: usize,
    /// ROS-bag CSV: Savitzky–Golay polynomial order (≥ 1, below the window).
    #[arg(long, default_value_t = 3, value_name = "K")]
    pub order: usize,
    /// ROS-bag CSV: where each sample's velocity is taken: `sample` (at its time stamp, the
    /// velocity of the smooth path through the positions) or `interval` (over the interval after
    /// it, the action taken in that state: a controller log, or Euler-integrated simulation; the
    /// window is then the N+1 samples centred on the interval).
    #[arg(long, value_enum, default_value_t = VelocityArg::Sample, value_name = "sample|interval")]
    pub velocity_at: VelocityArg,
    /// ROS-bag CSV: a row is a jump when it lies more than this many local steps off the line
    /// through its neighbours and from both of them.
    #[arg(long, default_value_t = 8.0, value_name = "F")]
    pub jump_factor: f64,
    /// ROS-bag CSV: longest run of rows with a flipped quaternion sign taken as a glitch (longer
    /// runs are hemisphere switches, made continuous).
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub max_flip_rows: usize,
    /// ROS-bag CSV: the state columns, comma-separated, in order (default: every column that is
    /// neither the time stamp nor ROS header metadata).
    #[arg(long, value_delimiter = ',', value_name = "NAME,…")]
    pub columns: Option<Vec<String>>,
    /// ROS-bag CSV: the time stamp column (default: the first named %time, time, timestamp,
    /// stamp, time_ns, timestamp_ns, header.stamp or field.header.stamp).
    #[arg(long, value_name = "NAME")]
    pub time_column: Option<String>,
    /// Bags: the sensor_msgs/msg/JointState topic (default: the bag's only one).
    #[arg(long, value_name = "TOPIC")]
    pub topic: Option<String>,
    /// Bags: the joints, comma-separated, in state order; each message's joints are matched by
    /// name (any order, extra joints ignored). Default: the --robot's joint names, else the
    /// first message's names, in its order.
    #[arg(long, value_delimiter = ',', value_name = "NAME,…")]
    pub joints: Option<Vec<String>>,
    /// Bags: time stamps from each message's header, or the time the recorder received it.
    #[arg(long, value_enum, default_value_t = StampArg::Header, value_name = "header|receive")]
    pub stamp: StampArg,
    /// Bags: the actions are the Savitzky–Golay velocities of the positions (as for CSV), or
    /// the messages' own velocity field (`message`; it must be filled).
    #[arg(long, value_enum, default_value_t = VelocityFrom::Positions, value_name = "positions|message")]
    pub velocity: VelocityFrom,
    /// Bags: cut a bag into demonstrations (one constraint group each) wherever consecutive
    /// joint states are more than this many seconds apart.
    #[arg(long, value_name = "SECONDS")]
    pub split_on_gap: Option<f64>,
    /// Bags: a task point from /tf and /tf_static: the origin of frame TARGET in the fixed frame
    /// FRAME (default: the root of the TF tree), its AXES (default xyz) appended to the states
    /// and mapped to the base frame through FRAME's pose; e.g. target@surface:xy.
    #[arg(long, value_name = "TARGET[@FRAME][:AXES]", value_parser = parse_task_frame, conflicts_with = "task_topic")]
    pub task_frame: Option<TaskSource>,
    /// Bags: a task point from a geometry_msgs/msg/PoseStamped topic: its position's AXES
    /// (default xyz), in the pose's frame taken as the base frame.
    #[arg(long, value_name = "TOPIC[:AXES]", value_parser = parse_task_topic)]
    pub task_topic: Option<TaskSource>,
    /// Also write the report as JSON to this file (an existing file is replaced, with a note).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also write the demonstrations as read (states, velocity actions, labels and, from bags,
    /// the task-point map) as a Dataset file, .npz or CSV: what learn-policy or Python's load read.
    #[arg(long, value_name = "FILE")]
    pub data_out: Option<PathBuf>,
}

/// `--jacobian`: which of the robot's Jacobians gives `Φ_A`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum JacobianArg {
    /// The geometric Jacobian `J(q)`, 6×Q.
    Geometric,
    /// The frame-axes Jacobian `J_axes(q)`, 9×Q.
    Axes,
}

/// `--velocity-at`: where a ROS-bag sample's velocity is taken.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum VelocityArg {
    /// At the sample's time stamp.
    Sample,
    /// Over the interval after it.
    Interval,
}

/// `--stamp`: where a bag sample's time stamp comes from.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StampArg {
    /// The message's header.stamp.
    Header,
    /// The time the recorder received the message.
    Receive,
}

/// `--velocity`: where a bag sample's velocity comes from.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum VelocityFrom {
    /// Savitzky–Golay slopes of the positions.
    Positions,
    /// The message's velocity field.
    Message,
}

/// Parses `--task-frame`.
fn parse_task_frame(s: &str) -> Result<TaskSource> {
    TaskSource::frame(s).map_err(Error::Invalid)
}

/// Parses `--task-topic`.
fn parse_task_topic(s: &str) -> Result<TaskSource> {
    TaskSource::pose(s).map_err(Error::Invalid)
}

/// The bag options of the arguments; the joint order is --joints, else the robot's joint names.
fn bag_options(args: &Args, robot: Option<&Robot>) -> BagOptions {
    BagOptions {
        topic: args.topic.clone(),
        joints: args.joints.clone().or_else(|| robot.map(Robot::joint_names)),
        stamp: match args.stamp {
            StampArg::Header => StampSource::Header,
            StampArg::Receive => StampSource::Receive,
        },
        velocity: match args.velocity {
            VelocityFrom::Positions => VelocitySource::Positions,
            VelocityFrom::Message => VelocitySource::Message,
        },
        split_on_gap: args.split_on_gap,
        task: args.task_frame.clone().or_else(|| args.task_topic.clone()),
    }
}

/// Parses `--state-dependent rbf:K` or `rbf:auto`.
fn parse_rbf(s: &str) -> Result<PhiSpec> {
    match s.parse::<PhiSpec>() {
        Ok(phi @ PhiSpec::Rbf(_)) => Ok(phi),
        _ => Err(Error::Invalid("expected rbf:K with K a positive integer, e.g. rbf:10, or rbf:auto".into())),
    }
}

/// Parses `--method lwcp|lwcc`, the objectives a bundle's policy is learnt with.
fn parse_method(s: &str) -> Result<Method> {
    match s {
        "lwcp" => Ok(Method::Lwcp),
        "lwcc" => Ok(Method::Lwcc),
        _ => Err(Error::Invalid("expected lwcp or lwcc".into())),
    }
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<()> {
    // Every output is checked before any work: nothing is written when one of them cannot be.
    let inputs: Vec<&Path> =
        args.data.iter().map(PathBuf::as_path).chain(args.robot.as_deref().map(Path::new)).collect();
    if let Some(json) = &args.json {
        check_distinct(&[&args.out, json])?;
        check_output(json, &inputs)?;
    }
    if let Some(data) = &args.data_out {
        check_distinct(&[&args.out, data])?;
        if let Some(json) = &args.json {
            check_distinct(&[json, data])?;
        }
        check_output(data, &inputs)?;
    }
    check_output_dir(&args.out, &DIR_FORMAT, &inputs)?;
    let method = args.method;
    let robot = args.chain.load_opt(args.robot.as_deref())?;
    let phi = match (&robot, args.state_dependent) {
        (Some(_), _) => Some(match args.jacobian {
            JacobianArg::Geometric => PhiSpec::Jacobian,
            JacobianArg::Axes => PhiSpec::Axes,
        }),
        (None, Some(s)) => Some(s),
        (None, None) => None,
    };
    let velocity_at = match args.velocity_at {
        VelocityArg::Sample => VelocityAt::Sample,
        VelocityArg::Interval => VelocityAt::Interval,
    };
    let ropts = RecordingOptions::default()
        .savgol(args.window, args.order)
        .velocity_at(velocity_at)
        .jump_factor(args.jump_factor)
        .max_flip_rows(args.max_flip_rows)
        .columns(ColumnSelection { time: args.time_column.clone(), states: args.columns.clone() })
        .bag(bag_options(&args, robot.as_ref()));
    ropts.check()?;

    let (demos, read_secs) = timed(|| read_demonstrations(&args.data, &ropts));
    let demos = demos?;
    for f in &demos.files {
        if let Some(w) = f.warning() {
            eprintln!("warning: {w}");
        }
    }
    let task_features = args.task_features;
    let model = args.model.as_deref().map(str::parse).transpose()?;
    let opts = LearnOptions {
        phi,
        robot,
        dim: args.dim.given(),
        method,
        model,
        scale: args.scale,
        seed: args.seed,
        task_features,
    };
    let bar = spinner("learn");
    bar.set_message("constraints, then policy");
    let (bundle, learn_secs) = timed(|| learn(&demos, &opts));
    bar.finish_and_clear();
    let bundle = bundle?;
    let report = bundle.report.clone().ok_or_else(|| Error::Invalid("no report".into()))?;
    let ((), write_secs) = {
        let (r, s) = timed(|| bundle.save(&args.out));
        (r?, s)
    };
    if let Some(j) = &args.json {
        crate::common::write_json(j, &report)?;
    }
    if let Some(f) = &args.data_out {
        nullspace::data::write_dataset(&demos.dataset, f)?;
    }

    let d = &demos.dataset;
    println!(
        "learnt from {} samples in {} groups ({} files): P = {}, Q = {}, Phi_A: {}",
        d.len(),
        report.groups.len(),
        demos.files.len(),
        d.p,
        d.q,
        bundle.meta.phi.describe()
    );
    if let Some(f) = report.task_features {
        println!(
            "  recorded velocities taken as full actions u_full: Λ̃ by the forced action with task features {f};\n  \
             the policy is learnt from u = Ñ u_full (exact when Ñ = N, as N A⁺ = 0); 'task part' = share of u_full outside Ñ"
        );
    }
    println!(
        "  {:>5}  {:>7}  {:>3}  {:>10}  {:>10}  file",
        "group",
        "samples",
        "S",
        if report.task_features.is_some() { "task part" } else { "NPOE" },
        "λ_S/λ_max"
    );
    for g in &report.groups {
        let top = g.spectrum.last().copied().unwrap_or(0.0);
        let at_s = g.spectrum.get(g.dim.saturating_sub(1)).copied().unwrap_or(0.0);
        let ratio = if top > 0.0 { at_s / top } else { 0.0 };
        println!(
            "  {:>5}  {:>7}  {:>3}{}  {:>10}  {:>10}  {}",
            g.label,
            g.samples,
            g.dim,
            if g.dim_auto { "*" } else { " " },
            fmt_num(g.npoe),
            fmt_num(ratio),
            g.file
        );
    }
    let p = &report.policy;
    println!(
        "  policy {}: {} ({}), training error {} (‖u − Ñπ̃‖²), NCCE {}; errors / σ²_{}",
        p.method,
        p.model,
        p.choice,
        fmt_num(p.training_constrained_error),
        fmt_num(p.training_ncce),
        report.normalised_by
    );
    println!(
        "  read in {read_secs:.2} s, learnt in {learn_secs:.2} s (constraints {:.2} s, policy {:.2} s), wrote {} in {write_secs:.2} s",
        report.seconds[0],
        report.seconds[1],
        args.out.display()
    );
    println!("  (* S chosen from the spectrum; full report in {})", args.out.join("report.txt").display());
    Ok(())
}
