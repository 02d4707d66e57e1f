//! `spin-sa robot`: write a robot file for a bare URDF (`init`) and report how its collision
//! spheres fit its meshes (`spheres`).

use crate::emit;
use spin_scene::RobotModel;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Subcommand)]
pub enum Command {
    /// Draft a robot file for a bare URDF: the TCP (and a `tcp_offset` making its z the
    /// approach axis), a tool-down home posture well inside the limits, the gripper links and
    /// the hand's finger joints, the self-collision pairs that never touch, and the arm's
    /// `length_scale` (its reach over the bundled Panda's: the parameter file's lengths, tuned
    /// on the Panda, and the synthetic operators' are scaled by it); prints each guess and
    /// why, then loads the file as a check.
    ///
    /// Example: spin-sa robot init my_arm.urdf --out robots/my_arm.toml
    Init {
        /// The URDF.
        urdf: PathBuf,
        /// The tool link (default: a link named as a tool frame, else the end of the
        /// longest chain or the hand where the fingers branch).
        #[arg(long)]
        tcp: Option<String>,
        /// Where to write the robot file (default: beside the URDF, `NAME.toml`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// A MoveIt SRDF: its `disable_collisions` pairs (but the adjacent ones) become
        /// `allowed_self_collisions`.
        #[arg(long)]
        srdf: Option<PathBuf>,
        /// A folder holding ROS packages that the URDF's `package://` mesh names refer to
        /// (repeatable); searched before ROS_PACKAGE_PATH and written into the robot file as
        /// `package_dirs`, relative to it.
        #[arg(long = "package-dir", value_name = "DIR")]
        package_dirs: Vec<PathBuf>,
        /// Overwrite an existing file.
        #[arg(long)]
        force: bool,
    },
    /// Report a robot's collision spheres: per link, how many and from what, and for every
    /// collision mesh how the fitted spheres cover it (coverage of its surface samples,
    /// measured overshoot against the proved bound, union volume over the mesh's).
    ///
    /// Example: spin-sa robot spheres robots/ur5e.toml --rerun out/ur5e-spheres.rrd
    Spheres {
        /// The robot file (`.toml`) or a bare `.urdf`.
        robot: PathBuf,
        /// Also write a Rerun recording (.rrd) of the robot at home, the spheres over its
        /// meshes (build with --features rerun); open it with `rerun FILE`.
        #[arg(long, value_name = "FILE")]
        rerun: Option<PathBuf>,
    },
}

pub fn run(command: Command) -> Result<(), String> {
    match command {
        Command::Spheres { robot, rerun } => spheres(&robot, rerun.as_deref()),
        Command::Init {
            urdf,
            tcp,
            out,
            srdf,
            package_dirs,
            force,
        } => {
            let options = spin_scene::init::DraftOptions {
                tcp: tcp.as_deref(),
                srdf: srdf.as_deref(),
                package_dirs: &package_dirs,
                reference_reach: Some(panda_reach()?),
            };
            init(&urdf, out, &options, force)
        }
    }
}

/// The reach of the robot of the templates `scene init` scales (the bundled Panda, the arm
/// the parameter file was tuned on): a drafted robot's `length_scale` is its reach over
/// this, the same ratio `scene init` scales the template by.
fn panda_reach() -> Result<f64, String> {
    let template = spin_scene::Scene::load(&crate::scene::template_path("shelf"))
        .map_err(|e| e.to_string())?;
    Ok(spin_scene::init::reach(
        &template.robot.robot,
        template.robot.tcp,
    ))
}

fn init(
    urdf: &std::path::Path,
    out: Option<PathBuf>,
    options: &spin_scene::init::DraftOptions,
    force: bool,
) -> Result<(), String> {
    let out = out.unwrap_or_else(|| urdf.with_extension("toml"));
    if out.exists() && !force {
        return Err(format!(
            "{} exists; pass --force to overwrite it or --out to write elsewhere",
            out.display()
        ));
    }
    let draft = spin_scene::init::draft_robot_file(urdf, &out, options)?;
    spin_model::files::write_atomic(&out, draft.text.as_bytes())
        .map_err(|e| format!("{}: {e}", out.display()))?;
    let model = match RobotModel::load(&out) {
        Ok(m) => m,
        Err(e) => {
            let _ = std::fs::remove_file(&out);
            return Err(format!(
                "the drafted robot file does not load (removed): {e}"
            ));
        }
    };
    let mut text = String::new();
    for note in &draft.notes {
        let _ = writeln!(text, "{note}");
    }
    let _ = writeln!(
        text,
        "wrote {}: {} collision spheres, {} self-collision sphere pairs",
        out.display(),
        model.spheres.len(),
        model.self_pairs.len()
    );
    for w in &model.warnings {
        let _ = writeln!(text, "warning: {w}");
    }
    emit(&text)
}

fn spheres(path: &std::path::Path, rerun: Option<&std::path::Path>) -> Result<(), String> {
    let model = RobotModel::load(path).map_err(|e| e.to_string())?;
    let fits = model.mesh_fits()?;
    let mut text = spheres_text(path, &model, &fits);
    if let Some(rrd) = rerun {
        crate::write_sphere_recording(rrd, &model)?;
        let _ = writeln!(
            text,
            "\nRerun recording: {} (open it with `rerun {0}`)",
            rrd.display()
        );
    }
    emit(&text)
}

fn spheres_text(
    path: &std::path::Path,
    model: &RobotModel,
    fits: &[spin_scene::spheres::MeshFit],
) -> String {
    let links = model.robot.links();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: {} collision spheres on {} links, {} self-collision sphere pairs",
        path.display(),
        model.spheres.len(),
        links.len(),
        model.self_pairs.len()
    );
    let _ = writeln!(
        out,
        "\n{:<32} {:>7}  {:>10}",
        "link", "spheres", "max radius"
    );
    for (li, link) in links.iter().enumerate() {
        let own: Vec<_> = model.spheres.iter().filter(|s| s.link == li).collect();
        if own.is_empty() {
            continue;
        }
        let rmax = own.iter().map(|s| s.radius).fold(0.0, f64::max);
        let _ = writeln!(
            out,
            "{:<32} {:>7}  {:>7.1} mm",
            link.name,
            own.len(),
            1e3 * rmax
        );
    }
    if fits.is_empty() {
        let _ = writeln!(
            out,
            "\nno collision meshes: every sphere encloses a primitive exactly"
        );
        return out;
    }
    let _ = writeln!(
        out,
        "\nmesh fits (voxel h, slack τ; overshoot measured on the spheres' union boundary, \
         bound τ + (2√3 − ½)h; coverage of the mesh's surface samples):"
    );
    let _ = writeln!(
        out,
        "{:<28} {:>6} {:>7} {:>6} {:>6} {:>9} {:>9} {:>9} {:>8} {:>7}",
        "link",
        "meshes",
        "spheres",
        "h mm",
        "τ mm",
        "max mm",
        "mean mm",
        "bound mm",
        "coverage",
        "volume"
    );
    for f in fits {
        let r = &f.report;
        let _ = writeln!(
            out,
            "{:<28} {:>6} {:>7} {:>6.1} {:>6.1} {:>9.1} {:>9.1} {:>9.1} {:>7.1}% {:>6.2}×",
            links[f.link].name,
            f.meshes.len(),
            r.spheres,
            1e3 * r.voxel,
            1e3 * r.slack,
            1e3 * r.overshoot_max,
            1e3 * r.overshoot_mean,
            1e3 * r.bound,
            100.0 * r.coverage,
            r.volume_ratio
        );
    }
    out
}
