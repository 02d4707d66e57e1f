//! `spin-sa inspect`: a robot's structure and, optionally, its state at one configuration.

use crate::{emit, load_robot, parse_vector, tcp_link};
use nalgebra::{DMatrix, Matrix6xX, Vector3};
use serde_json::{json, Value};
use spin_model::spatial::{rpy_from_rotation, Se3};
use spin_model::{JointKind, Robot, RobotData};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// URDF file (default: the bundled Panda, robots/panda.urdf).
    robot: Option<PathBuf>,
    /// A configuration to evaluate: TCP pose, Jacobian, mass matrix and bias forces there.
    #[arg(long, value_name = "Q1,Q2,...", allow_hyphen_values = true)]
    q: Option<String>,
    /// Joint velocities for the bias forces at --q (default zero: bias = gravity).
    #[arg(
        long,
        value_name = "QD1,QD2,...",
        allow_hyphen_values = true,
        requires = "q"
    )]
    qd: Option<String>,
    /// The home configuration (default: the middle of each joint's limits, 0 if continuous).
    #[arg(long, value_name = "Q1,Q2,...", allow_hyphen_values = true)]
    home: Option<String>,
    /// Tool link (default: the first link named *tcp, else the last leaf link).
    #[arg(long, value_name = "LINK")]
    tcp: Option<String>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

fn kind_name(robot: &Robot, i: usize) -> &'static str {
    let j = &robot.joints()[i];
    match j.kind {
        JointKind::Revolute { .. } if j.limits.lower.is_infinite() => "continuous",
        JointKind::Revolute { .. } => "revolute",
        JointKind::Prismatic { .. } => "prismatic",
    }
}

fn outside_limits(robot: &Robot, q: &[f64]) -> Vec<String> {
    robot
        .joints()
        .iter()
        .zip(q)
        .filter(|(j, &v)| v < j.limits.lower || v > j.limits.upper)
        .map(|(j, _)| j.name.clone())
        .collect()
}

fn pose_json(x: &Se3) -> Value {
    json!({ "xyz": x.trans.as_slice(), "rpy": rpy_from_rotation(&x.rot) })
}

fn matrix_json(m: &DMatrix<f64>) -> Value {
    Value::from(
        (0..m.nrows())
            .map(|i| m.row(i).iter().copied().collect::<Vec<f64>>())
            .collect::<Vec<_>>(),
    )
}

fn fmt_limit(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        "inf".into()
    }
}

fn fmt_pose(x: &Se3) -> String {
    let rpy = rpy_from_rotation(&x.rot);
    format!(
        "xyz ({:+.4}, {:+.4}, {:+.4}) m  rpy ({:+.4}, {:+.4}, {:+.4}) rad",
        x.trans.x, x.trans.y, x.trans.z, rpy[0], rpy[1], rpy[2]
    )
}

fn fmt_matrix(out: &mut String, m: &DMatrix<f64>) {
    for i in 0..m.nrows() {
        let row: Vec<String> = m.row(i).iter().map(|v| format!("{v:+.5}")).collect();
        let _ = writeln!(out, "    [{}]", row.join(" "));
    }
}

fn tcp_pose(robot: &Robot, data: &mut RobotData, q: &[f64], tcp: usize) -> Se3 {
    spin_model::forward_kinematics(robot, data, q);
    spin_model::link_pose(robot, data, tcp)
}

/// Link tree as indented lines, the joint that leads to each link named.
fn tree(robot: &Robot) -> Vec<(usize, usize)> {
    // (depth, link) in depth-first order: links are stored depth-first already.
    let mut depth = vec![0usize; robot.links().len()];
    let mut out = Vec::new();
    for (i, l) in robot.links().iter().enumerate() {
        if let Some((p, _)) = &l.parent {
            depth[i] = depth[*p] + 1;
        }
        out.push((depth[i], i));
    }
    out
}

/// The robot's state at `--q` (and `--qd`): TCP pose, its Jacobian, the mass matrix and the
/// bias forces.
struct State {
    q: Vec<f64>,
    qd: Vec<f64>,
    pose: Se3,
    jac: DMatrix<f64>,
    m: DMatrix<f64>,
    h: nalgebra::DVector<f64>,
}

/// What `inspect` reports: the robot, its tool, the TCP at zero and at home, and the state
/// at `--q` if given.
struct Inspection {
    robot: Robot,
    path: String,
    tcp: usize,
    zero: Vec<f64>,
    home_q: Vec<f64>,
    at_zero: Se3,
    at_home: Se3,
    state: Option<State>,
}

pub fn run(args: Args) -> Result<(), String> {
    let (robot, path) = load_robot(args.robot.as_deref())?;
    let n = robot.dof();
    let tcp = tcp_link(&robot, args.tcp.as_deref())?;
    let home_q = match &args.home {
        Some(t) => parse_vector("--home", t, n)?,
        None => robot.middle_configuration(),
    };
    let zero = vec![0.0; n];
    let mut data = RobotData::new(&robot);
    let at_zero = tcp_pose(&robot, &mut data, &zero, tcp);
    let at_home = tcp_pose(&robot, &mut data, &home_q, tcp);
    let state = state_at(&args, &robot, &mut data, tcp)?;
    let report = Inspection {
        robot,
        path,
        tcp,
        zero,
        home_q,
        at_zero,
        at_home,
        state,
    };
    if args.json {
        return emit(&format!("{}\n", json_form(&report)?));
    }
    emit(&text_form(&report))
}

/// The state at `--q` (`--qd`, default zero), or `None` without `--q`.
fn state_at(
    args: &Args,
    robot: &Robot,
    data: &mut RobotData,
    tcp: usize,
) -> Result<Option<State>, String> {
    let n = robot.dof();
    let Some(t) = &args.q else {
        return Ok(None);
    };
    let q = parse_vector("--q", t, n)?;
    let qd = match &args.qd {
        Some(t) => parse_vector("--qd", t, n)?,
        None => vec![0.0; n],
    };
    let pose = tcp_pose(robot, data, &q, tcp);
    let mut jac = Matrix6xX::zeros(n);
    spin_model::point_jacobian(robot, data, tcp, &Vector3::zeros(), &mut jac);
    let jac = DMatrix::from_iterator(6, n, jac.iter().copied());
    let m = spin_model::crba(robot, data, &q).clone();
    let h = spin_model::bias_forces(robot, data, &q, &qd).clone();
    Ok(Some(State {
        q,
        qd,
        pose,
        jac,
        m,
        h,
    }))
}

/// The JSON form (pretty-printed): the robot, its joints and links, the TCP at zero and at
/// home, and the state at `--q`.
fn json_form(r: &Inspection) -> Result<String, String> {
    let robot = &r.robot;
    let mut out = json!({
        "robot": robot.name(), "file": r.path, "dof": robot.dof(),
        "total_mass": robot.total_mass(), "joints": joints_json(robot), "links": links_json(robot),
        "tcp": robot.links()[r.tcp].name,
        "zero": {"q": r.zero, "tcp": pose_json(&r.at_zero), "outside_limits": outside_limits(robot, &r.zero)},
        "home": {"q": r.home_q, "tcp": pose_json(&r.at_home), "outside_limits": outside_limits(robot, &r.home_q)},
    });
    if let Some(State {
        q,
        qd,
        pose,
        jac,
        m,
        h,
    }) = &r.state
    {
        out["state"] = json!({
            "q": q, "qd": qd, "tcp": pose_json(pose), "jacobian": matrix_json(jac),
            "mass_matrix": matrix_json(m), "bias_forces": h.as_slice(),
        });
    }
    serde_json::to_string_pretty(&out).map_err(|e| e.to_string())
}

/// The joints as JSON objects, in dof order.
fn joints_json(robot: &Robot) -> Vec<Value> {
    robot
        .joints()
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let lim = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
            json!({
                "name": j.name, "type": kind_name(robot, i), "axis": robot.joints()[i].axis().as_slice(),
                "parent": j.parent.map(|p| robot.joints()[p].name.clone()),
                "child_link": robot.links()[j.child_link].name,
                "lower": lim(j.limits.lower), "upper": lim(j.limits.upper),
                "velocity": lim(j.limits.velocity), "effort": lim(j.limits.effort),
                "damping": j.damping, "friction": j.friction,
                "mimic": j.mimic.map(|m| json!({"joint": robot.joints()[m.leader].name, "multiplier": m.multiplier, "offset": m.offset})),
            })
        })
        .collect()
}

/// The links as JSON objects, in depth-first order.
fn links_json(robot: &Robot) -> Vec<Value> {
    robot
        .links()
        .iter()
        .map(|l| {
            json!({
                "name": l.name, "mass": l.mass,
                "parent": l.parent.as_ref().map(|(p, _)| robot.links()[*p].name.clone()),
                "joint": l.parent.as_ref().map(|(_, j)| j.clone()),
                "collisions": l.collisions.len(),
            })
        })
        .collect()
}

/// The text form: the summary line, the joint table, the link tree, the TCP, and the state.
fn text_form(r: &Inspection) -> String {
    let robot = &r.robot;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "robot '{}' ({}): {} dof, {} links, total mass {:.3} kg",
        robot.name(),
        r.path,
        robot.dof(),
        robot.links().len(),
        robot.total_mass()
    );
    joint_table(&mut s, robot);
    link_tree(&mut s, robot);
    tcp_section(&mut s, r);
    if let Some(state) = &r.state {
        state_section(&mut s, robot, state);
    }
    s
}

/// The joint table: one row per joint in dof order, with its limits and mimic.
fn joint_table(s: &mut String, robot: &Robot) {
    let _ = writeln!(
        s,
        "\njoints (dof order; limits in rad or m, rad/s or m/s, N·m or N):"
    );
    let _ = writeln!(
        s,
        "  {:>2}  {:<22} {:<10} {:<22} {:>9} {:>9} {:>7} {:>7}  mimic",
        "#", "name", "type", "axis", "lower", "upper", "vel", "effort"
    );
    for (i, j) in robot.joints().iter().enumerate() {
        let a = robot.joints()[i].axis();
        let mimic = j
            .mimic
            .map(|m| {
                format!(
                    "{} × {} + {}",
                    robot.joints()[m.leader].name,
                    m.multiplier,
                    m.offset
                )
            })
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "  {i:>2}  {:<22} {:<10} {:<22} {:>9} {:>9} {:>7} {:>7}  {mimic}",
            j.name,
            kind_name(robot, i),
            format!("({:+.3}, {:+.3}, {:+.3})", a.x, a.y, a.z),
            fmt_limit(j.limits.lower),
            fmt_limit(j.limits.upper),
            fmt_limit(j.limits.velocity),
            fmt_limit(j.limits.effort)
        );
    }
}

/// The link tree, indented by depth, each link's mass and the joint leading to it.
fn link_tree(s: &mut String, robot: &Robot) {
    let _ = writeln!(s, "\nlink tree (mass in kg):");
    for (depth, li) in tree(robot) {
        let l = &robot.links()[li];
        let via = match &l.parent {
            Some((_, j)) => format!("── {j} → "),
            None => String::new(),
        };
        let _ = writeln!(
            s,
            "  {}{via}{} ({:.3})",
            "   ".repeat(depth),
            l.name,
            l.mass
        );
    }
}

/// The note after a configuration outside the joint limits (empty inside them).
fn limits_note(robot: &Robot, q: &[f64]) -> String {
    let out = outside_limits(robot, q);
    if out.is_empty() {
        String::new()
    } else {
        format!("  [outside limits: {}]", out.join(", "))
    }
}

/// The TCP's pose at zero and at home, and the home configuration.
fn tcp_section(s: &mut String, r: &Inspection) {
    let robot = &r.robot;
    let tcp_name = &robot.links()[r.tcp].name;
    let _ = writeln!(s, "\nTCP '{tcp_name}':");
    let _ = writeln!(
        s,
        "  zero q:          {}{}",
        fmt_pose(&r.at_zero),
        limits_note(robot, &r.zero)
    );
    let _ = writeln!(
        s,
        "  home q:          {}{}",
        fmt_pose(&r.at_home),
        limits_note(robot, &r.home_q)
    );
    let _ = writeln!(
        s,
        "  home = {:?}",
        r.home_q
            .iter()
            .map(|v| (v * 1e4).round() / 1e4)
            .collect::<Vec<_>>()
    );
}

/// The state at `--q`: TCP pose, Jacobian, mass matrix and bias forces.
fn state_section(s: &mut String, robot: &Robot, state: &State) {
    let n = robot.dof();
    let State {
        q, pose, jac, m, h, ..
    } = state;
    let _ = writeln!(s, "\nat q = {q:?}{}:", limits_note(robot, q));
    let _ = writeln!(s, "  TCP pose:  {}", fmt_pose(pose));
    let _ = writeln!(
        s,
        "  TCP Jacobian (6×{n}, rows vx vy vz wx wy wz, base frame):"
    );
    fmt_matrix(s, jac);
    let _ = writeln!(s, "  mass matrix M(q) ({n}×{n}):");
    fmt_matrix(s, m);
    let hs: Vec<String> = h.iter().map(|v| format!("{v:+.5}")).collect();
    let _ = writeln!(s, "  bias forces h(q, q̇) = [{}]", hs.join(" "));
}
