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

fn axis(robot: &Robot, i: usize) -> Vector3<f64> {
    match robot.joints()[i].kind {
        JointKind::Revolute { axis } | JointKind::Prismatic { axis } => axis,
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
    let state = match &args.q {
        Some(t) => {
            let q = parse_vector("--q", t, n)?;
            let qd = match &args.qd {
                Some(t) => parse_vector("--qd", t, n)?,
                None => vec![0.0; n],
            };
            let pose = tcp_pose(&robot, &mut data, &q, tcp);
            let mut jac = Matrix6xX::zeros(n);
            spin_model::point_jacobian(&robot, &data, tcp, &Vector3::zeros(), &mut jac);
            let jac = DMatrix::from_iterator(6, n, jac.iter().copied());
            let m = spin_model::crba(&robot, &mut data, &q).clone();
            let h = spin_model::bias_forces(&robot, &mut data, &q, &qd).clone();
            Some((q, qd, pose, jac, m, h))
        }
        None => None,
    };

    if args.json {
        let joints: Vec<Value> = robot
            .joints()
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let lim = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
                json!({
                    "name": j.name, "type": kind_name(&robot, i), "axis": axis(&robot, i).as_slice(),
                    "parent": j.parent.map(|p| robot.joints()[p].name.clone()),
                    "child_link": robot.links()[j.child_link].name,
                    "lower": lim(j.limits.lower), "upper": lim(j.limits.upper),
                    "velocity": lim(j.limits.velocity), "effort": lim(j.limits.effort),
                    "damping": j.damping, "friction": j.friction,
                    "mimic": j.mimic.map(|m| json!({"joint": robot.joints()[m.leader].name, "multiplier": m.multiplier, "offset": m.offset})),
                })
            })
            .collect();
        let links: Vec<Value> = robot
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
            .collect();
        let mut out = json!({
            "robot": robot.name(), "file": path, "dof": n,
            "total_mass": robot.total_mass(), "joints": joints, "links": links,
            "tcp": robot.links()[tcp].name,
            "zero": {"q": zero, "tcp": pose_json(&at_zero), "outside_limits": outside_limits(&robot, &zero)},
            "home": {"q": home_q, "tcp": pose_json(&at_home), "outside_limits": outside_limits(&robot, &home_q)},
        });
        if let Some((q, qd, pose, jac, m, h)) = &state {
            out["state"] = json!({
                "q": q, "qd": qd, "tcp": pose_json(pose), "jacobian": matrix_json(jac),
                "mass_matrix": matrix_json(m), "bias_forces": h.as_slice(),
            });
        }
        return emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
        ));
    }

    let mut s = String::new();
    let _ = writeln!(
        s,
        "robot '{}' ({}): {n} dof, {} links, total mass {:.3} kg",
        robot.name(),
        path,
        robot.links().len(),
        robot.total_mass()
    );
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
        let a = axis(&robot, i);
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
            kind_name(&robot, i),
            format!("({:+.3}, {:+.3}, {:+.3})", a.x, a.y, a.z),
            fmt_limit(j.limits.lower),
            fmt_limit(j.limits.upper),
            fmt_limit(j.limits.velocity),
            fmt_limit(j.limits.effort)
        );
    }
    let _ = writeln!(s, "\nlink tree (mass in kg):");
    for (depth, li) in tree(&robot) {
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
    let tcp_name = &robot.links()[tcp].name;
    let note = |q: &[f64]| {
        let out = outside_limits(&robot, q);
        if out.is_empty() {
            String::new()
        } else {
            format!("  [outside limits: {}]", out.join(", "))
        }
    };
    let _ = writeln!(s, "\nTCP '{tcp_name}':");
    let _ = writeln!(
        s,
        "  zero q:          {}{}",
        fmt_pose(&at_zero),
        note(&zero)
    );
    let _ = writeln!(
        s,
        "  home q:          {}{}",
        fmt_pose(&at_home),
        note(&home_q)
    );
    let _ = writeln!(
        s,
        "  home = {:?}",
        home_q
            .iter()
            .map(|v| (v * 1e4).round() / 1e4)
            .collect::<Vec<_>>()
    );
    if let Some((q, _, pose, jac, m, h)) = &state {
        let _ = writeln!(s, "\nat q = {q:?}{}:", note(q));
        let _ = writeln!(s, "  TCP pose:  {}", fmt_pose(pose));
        let _ = writeln!(
            s,
            "  TCP Jacobian (6×{n}, rows vx vy vz wx wy wz, base frame):"
        );
        fmt_matrix(&mut s, jac);
        let _ = writeln!(s, "  mass matrix M(q) ({n}×{n}):");
        fmt_matrix(&mut s, m);
        let hs: Vec<String> = h.iter().map(|v| format!("{v:+.5}")).collect();
        let _ = writeln!(s, "  bias forces h(q, q̇) = [{}]", hs.join(" "));
    }
    emit(&s)
}
