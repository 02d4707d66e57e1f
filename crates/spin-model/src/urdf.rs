//! Building a [`Robot`] from URDF (parsed by `urdf-rs`), with validation.
//!
//! Fixed joints are folded into their parent (their links become frames of the parent's
//! joint, their inertias are added to it); movable joints (`revolute`, `continuous`,
//! `prismatic`) become the dofs, ordered depth-first from the root with children in file
//! order. `floating`, `planar` and `spherical` joints are rejected with an error.

use crate::error::{Location, ModelError};
use crate::model::{Collision, Geometry, Joint, JointKind, JointLimits, Link, Mimic, Robot};
use crate::spatial::{rotation_from_rpy, Inertia, Se3};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

impl Robot {
    /// Reads and validates a URDF file.
    ///
    /// Mesh files named by the URDF are not opened here: kinematics and dynamics need none.
    ///
    /// ```
    /// let robot = spin_model::Robot::from_urdf_file(concat!(
    ///     env!("CARGO_MANIFEST_DIR"), "/../../robots/panda.urdf"))?;
    /// assert_eq!(robot.dof(), 9);
    /// # Ok::<(), spin_model::ModelError>(())
    /// ```
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Robot, ModelError> {
        let path = path.as_ref();
        let text =
            crate::files::read_text(path, crate::files::TEXT_LIMIT, "URDF").map_err(|source| {
                ModelError::Io {
                    path: path.to_path_buf(),
                    source,
                }
            })?;
        Self::from_urdf_str_at(&text, path)
    }

    /// Builds a robot from URDF text; errors name the file as `<string>`.
    pub fn from_urdf_str(text: &str) -> Result<Robot, ModelError> {
        Self::from_urdf_str_at(text, Path::new("<string>"))
    }

    /// Builds a robot from URDF text that was read from `path` (used in error messages).
    pub fn from_urdf_str_at(text: &str, path: &Path) -> Result<Robot, ModelError> {
        // The XML parser behind urdf-rs recurses per element: 30 000 nested elements overflowed
        // the stack (an abort no `catch_unwind` contains). A URDF nests four deep.
        let depth = xml_depth(text);
        if depth > MAX_XML_DEPTH {
            return Err(ModelError::Parse {
                path: path.to_path_buf(),
                message: format!(
                    "elements nested {depth} deep (at most {MAX_XML_DEPTH} are read): not a URDF"
                ),
            });
        }
        // urdf-rs reports missing required attributes and bad numbers; it must not panic on
        // any input, but it is a dependency: contain a panic as a parse error all the same.
        let parsed = std::panic::catch_unwind(|| urdf_rs::read_from_string(text));
        let urdf = match parsed {
            Ok(Ok(u)) => u,
            Ok(Err(e)) => {
                return Err(ModelError::Parse {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                })
            }
            Err(_) => {
                return Err(ModelError::Parse {
                    path: path.to_path_buf(),
                    message: "the URDF parser failed on this input".into(),
                })
            }
        };
        Builder {
            text,
            path: path.to_path_buf(),
        }
        .build(&urdf)
    }
}

struct Builder<'a> {
    text: &'a str,
    path: PathBuf,
}

impl Builder<'_> {
    fn err(&self, tag: &str, name: &str, detail: &str, reason: impl Into<String>) -> ModelError {
        self.err_at(tag, name, 0, detail, reason)
    }

    /// As [`Self::err`], locating the `nth` (0-based) element of that tag and name.
    fn err_at(
        &self,
        tag: &str,
        name: &str,
        nth: usize,
        detail: &str,
        reason: impl Into<String>,
    ) -> ModelError {
        let element = if detail.is_empty() {
            format!("{tag} '{name}'")
        } else {
            format!("{tag} '{name}' {detail}")
        };
        ModelError::Invalid {
            location: Location {
                file: self.path.clone(),
                element,
                line_col: find_element(self.text, tag, name, nth),
            },
            reason: reason.into(),
        }
    }

    fn finite<const N: usize>(
        &self,
        tag: &str,
        name: &str,
        what: &str,
        v: [f64; N],
    ) -> Result<(), ModelError> {
        // Bounded too: an axis of 1e300 overflowed to a zero axis in its norm, a mass of 1e308
        // gave NaN bias forces.
        if v.iter()
            .all(|x| x.is_finite() && x.abs() <= MAX_URDF_MAGNITUDE)
        {
            Ok(())
        } else {
            Err(self.err(
                tag,
                name,
                what,
                format!(
                    "a value in {v:?} is not finite or beyond ±{MAX_URDF_MAGNITUDE:e} (origins, \
                     axes, masses and inertias)"
                ),
            ))
        }
    }

    fn pose(
        &self,
        tag: &str,
        name: &str,
        what: &str,
        p: &urdf_rs::Pose,
    ) -> Result<Se3, ModelError> {
        self.finite(tag, name, what, p.xyz.0)?;
        self.finite(tag, name, what, p.rpy.0)?;
        Ok(Se3::from_xyz_rpy(p.xyz.0, p.rpy.0))
    }

    fn build(&self, urdf: &urdf_rs::Robot) -> Result<Robot, ModelError> {
        let robot_name = urdf.name.clone();
        if urdf.links.is_empty() {
            return Err(self.err("robot", &robot_name, "", "the robot has no <link>"));
        }
        if urdf.links.len() > MAX_LINKS {
            return Err(self.err(
                "robot",
                &robot_name,
                "",
                format!(
                    "{} links; SPIN loads robots of at most {MAX_LINKS} (a 10 000-link chain \
                     made `scene check` run for minutes)",
                    urdf.links.len()
                ),
            ));
        }
        let mut link_by_name: HashMap<&str, usize> = HashMap::new();
        for (i, l) in urdf.links.iter().enumerate() {
            if link_by_name.insert(l.name.as_str(), i).is_some() {
                return Err(self.err_at("link", &l.name, 1, "", "a second link has this name"));
            }
        }
        let mut joint_by_name: HashMap<&str, usize> = HashMap::new();
        // parent_of[child link] = (urdf joint index, parent link index)
        let mut parent_of: Vec<Option<(usize, usize)>> = vec![None; urdf.links.len()];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); urdf.links.len()];
        for (ji, j) in urdf.joints.iter().enumerate() {
            if joint_by_name.insert(j.name.as_str(), ji).is_some() {
                return Err(self.err_at("joint", &j.name, 1, "", "a second joint has this name"));
            }
            let p = *link_by_name.get(j.parent.link.as_str()).ok_or_else(|| {
                self.err(
                    "joint",
                    &j.name,
                    "<parent>",
                    format!("unknown link '{}'", j.parent.link),
                )
            })?;
            let c = *link_by_name.get(j.child.link.as_str()).ok_or_else(|| {
                self.err(
                    "joint",
                    &j.name,
                    "<child>",
                    format!("unknown link '{}'", j.child.link),
                )
            })?;
            if p == c {
                return Err(self.err("joint", &j.name, "", "parent and child are the same link"));
            }
            if let Some((other, _)) = parent_of[c] {
                return Err(self.err(
                    "joint",
                    &j.name,
                    "<child>",
                    format!(
                        "link '{}' is already the child of joint '{}'; a link has one parent",
                        j.child.link, urdf.joints[other].name
                    ),
                ));
            }
            parent_of[c] = Some((ji, p));
            children[p].push(ji);
        }
        let roots: Vec<usize> = (0..urdf.links.len())
            .filter(|&l| parent_of[l].is_none())
            .collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => {
                return Err(self.err(
                    "robot",
                    &robot_name,
                    "",
                    "every link has a parent: the joints form a cycle",
                ))
            }
            many => {
                let names: Vec<&str> = many.iter().map(|&l| urdf.links[l].name.as_str()).collect();
                return Err(self.err(
                    "robot",
                    &robot_name,
                    "",
                    format!(
                        "several root links ({}): a URDF is one tree; join them with fixed joints",
                        names.join(", ")
                    ),
                ));
            }
        };

        // Depth-first from the root, children in file order.
        let mut links: Vec<Link> = Vec::with_capacity(urdf.links.len());
        let mut joints: Vec<Joint> = Vec::new();
        let mut new_index: Vec<Option<usize>> = vec![None; urdf.links.len()];
        let mut mimic_names: Vec<(usize, &urdf_rs::Mimic, &str)> = Vec::new();
        let mut stack: Vec<usize> = vec![root];
        while let Some(ul) = stack.pop() {
            let link = &urdf.links[ul];
            let (owner, placement, parent) = match parent_of[ul] {
                None => (None, Se3::identity(), None),
                Some((uj, up)) => {
                    let j = &urdf.joints[uj];
                    let pl = new_index[up].expect("parents are visited first");
                    let parent_link = &links[pl];
                    let origin = self.pose("joint", &j.name, "<origin>", &j.origin)?;
                    let placement = parent_link.placement.compose(&origin);
                    match self.movable_kind(j)? {
                        None => (parent_link.joint, placement, Some((pl, j.name.clone()))),
                        Some(kind) => {
                            let limits = self.limits(j)?;
                            let (damping, friction) = match &j.dynamics {
                                Some(d) => {
                                    self.finite(
                                        "joint",
                                        &j.name,
                                        "<dynamics>",
                                        [d.damping, d.friction],
                                    )?;
                                    if d.damping < 0.0 || d.friction < 0.0 {
                                        return Err(self.err(
                                            "joint",
                                            &j.name,
                                            "<dynamics>",
                                            "damping and friction must be ≥ 0",
                                        ));
                                    }
                                    (d.damping, d.friction)
                                }
                                None => (0.0, 0.0),
                            };
                            let index = joints.len();
                            if let Some(m) = &j.mimic {
                                mimic_names.push((index, m, j.name.as_str()));
                            }
                            joints.push(Joint {
                                name: j.name.clone(),
                                kind,
                                parent: parent_link.joint,
                                placement,
                                inertia: Inertia::zero(),
                                limits,
                                damping,
                                friction,
                                mimic: None,
                                child_link: links.len(),
                            });
                            (Some(index), Se3::identity(), Some((pl, j.name.clone())))
                        }
                    }
                }
            };
            let (mass, inertia) = self.inertial(link)?;
            if let Some(j) = owner {
                joints[j].inertia = joints[j].inertia.add(&inertia.transformed_by(&placement));
            }
            let collisions = link
                .collision
                .iter()
                .map(|c| self.collision(&link.name, c))
                .collect::<Result<Vec<_>, _>>()?;
            new_index[ul] = Some(links.len());
            links.push(Link {
                name: link.name.clone(),
                joint: owner,
                placement,
                parent,
                mass,
                collisions,
            });
            for &uj in children[ul].iter().rev() {
                let child = link_by_name[urdf.joints[uj].child.link.as_str()];
                stack.push(child);
            }
        }
        if links.len() != urdf.links.len() {
            let lost = (0..urdf.links.len())
                .find(|&l| new_index[l].is_none())
                .unwrap_or(0);
            return Err(self.err(
                "link",
                &urdf.links[lost].name,
                "",
                "not reachable from the root link: its joints form a cycle",
            ));
        }

        let joint_index: HashMap<String, usize> = joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.clone(), i))
            .collect();
        for (index, m, name) in mimic_names {
            let leader = *joint_index.get(m.joint.as_str()).ok_or_else(|| {
                let why = if joint_by_name.contains_key(m.joint.as_str()) {
                    format!(
                        "joint '{}' is fixed; a mimic must follow a movable joint",
                        m.joint
                    )
                } else {
                    format!("unknown joint '{}'", m.joint)
                };
                self.err("joint", name, "<mimic>", why)
            })?;
            let multiplier = m.multiplier.unwrap_or(1.0);
            let offset = m.offset.unwrap_or(0.0);
            self.finite("joint", name, "<mimic>", [multiplier, offset])?;
            if leader == index {
                return Err(self.err("joint", name, "<mimic>", "a joint cannot mimic itself"));
            }
            joints[index].mimic = Some(Mimic {
                leader,
                multiplier,
                offset,
            });
        }
        for j in &joints {
            if let Some(m) = j.mimic {
                if joints[m.leader].mimic.is_some() {
                    return Err(self.err(
                        "joint",
                        &j.name,
                        "<mimic>",
                        format!(
                            "joint '{}' is itself a mimic; chains of mimics are not supported",
                            joints[m.leader].name
                        ),
                    ));
                }
            }
        }
        let link_index = links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.clone(), i))
            .collect();
        Ok(Robot {
            name: robot_name,
            joints,
            links,
            link_index,
            joint_index,
            gravity: Vector3::new(0.0, 0.0, -9.81),
        })
    }

    fn movable_kind(&self, j: &urdf_rs::Joint) -> Result<Option<JointKind>, ModelError> {
        use urdf_rs::JointType as T;
        let unit_axis = || -> Result<Vector3<f64>, ModelError> {
            self.finite("joint", &j.name, "<axis>", j.axis.xyz.0)?;
            let a = Vector3::from(j.axis.xyz.0);
            let n = a.norm();
            if n < 1e-9 {
                return Err(self.err("joint", &j.name, "<axis>", "the axis is zero"));
            }
            Ok(a / n)
        };
        Ok(match j.joint_type {
            T::Fixed => None,
            T::Revolute | T::Continuous => Some(JointKind::Revolute { axis: unit_axis()? }),
            T::Prismatic => Some(JointKind::Prismatic { axis: unit_axis()? }),
            T::Floating | T::Planar | T::Spherical => {
                return Err(self.err(
                    "joint",
                    &j.name,
                    "",
                    format!(
                        "joint type {:?} is not supported (a fixed-base tree of revolute, continuous, prismatic and fixed joints is)",
                        j.joint_type
                    )
                    .to_lowercase(),
                ))
            }
        })
    }

    fn limits(&self, j: &urdf_rs::Joint) -> Result<JointLimits, ModelError> {
        let l = &j.limit;
        self.finite(
            "joint",
            &j.name,
            "<limit>",
            [l.lower, l.upper, l.velocity, l.effort],
        )?;
        if l.velocity < 0.0 || l.effort < 0.0 {
            return Err(self.err(
                "joint",
                &j.name,
                "<limit>",
                "velocity and effort limits must be ≥ 0",
            ));
        }
        let or_inf = |x: f64| if x > 0.0 { x } else { f64::INFINITY };
        let (lower, upper) = if j.joint_type == urdf_rs::JointType::Continuous {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            if l.lower >= l.upper {
                return Err(self.err(
                    "joint",
                    &j.name,
                    "<limit>",
                    format!(
                        "lower limit {} is not below upper limit {} (a {} joint needs <limit lower=… upper=…>)",
                        l.lower,
                        l.upper,
                        format!("{:?}", j.joint_type).to_lowercase()
                    ),
                ));
            }
            (l.lower, l.upper)
        };
        Ok(JointLimits {
            lower,
            upper,
            velocity: or_inf(l.velocity),
            effort: or_inf(l.effort),
        })
    }

    /// The link's mass and spatial inertia in the link frame.
    fn inertial(&self, link: &urdf_rs::Link) -> Result<(f64, Inertia), ModelError> {
        let ine = &link.inertial;
        let i = &ine.inertia;
        let what = "<inertial>";
        self.finite(
            "link",
            &link.name,
            what,
            [ine.mass.value, i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz],
        )?;
        let origin = self.pose("link", &link.name, what, &ine.origin)?;
        let m = ine.mass.value;
        let tensor = Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        if m < 0.0 {
            return Err(self.err("link", &link.name, what, format!("negative mass {m}")));
        }
        let scale = tensor.abs().max();
        if m == 0.0 && scale > 0.0 {
            return Err(self.err(
                "link",
                &link.name,
                what,
                "zero mass with a non-zero inertia tensor",
            ));
        }
        if scale > 0.0 {
            let eig = SymmetricEigen::new(tensor).eigenvalues;
            let tol = 1e-9 * scale;
            if eig.iter().any(|&e| e < -tol) {
                return Err(self.err(
                    "link",
                    &link.name,
                    what,
                    format!(
                        "inertia tensor is not positive semi-definite (principal moments {:?})",
                        eig.as_slice()
                    ),
                ));
            }
            for k in 0..3 {
                let (a, b, c) = (eig[k], eig[(k + 1) % 3], eig[(k + 2) % 3]);
                if a + b < c - tol {
                    return Err(self.err(
                        "link",
                        &link.name,
                        what,
                        format!(
                            "principal moments {:?} violate the triangle inequality (A + B ≥ C): no rigid body has this inertia",
                            eig.as_slice()
                        ),
                    ));
                }
            }
        }
        let rot = rotation_from_rpy(ine.origin.rpy.0);
        let inertia = Inertia::from_com(m, origin.trans, rot * tensor * rot.transpose());
        Ok((m, inertia))
    }

    fn collision(&self, link: &str, c: &urdf_rs::Collision) -> Result<Collision, ModelError> {
        use urdf_rs::Geometry as G;
        let what = "<collision>";
        let origin = self.pose("link", link, what, &c.origin)?;
        let positive = |vals: &[f64]| -> Result<(), ModelError> {
            if vals.iter().all(|v| v.is_finite() && *v >= 0.0) {
                Ok(())
            } else {
                Err(self.err(
                    "link",
                    link,
                    what,
                    format!("geometry sizes must be finite and ≥ 0, got {vals:?}"),
                ))
            }
        };
        let geometry = match &c.geometry {
            G::Box { size } => {
                positive(&size.0)?;
                Geometry::Box {
                    size: Vector3::from(size.0),
                }
            }
            G::Cylinder { radius, length } => {
                positive(&[*radius, *length])?;
                Geometry::Cylinder {
                    radius: *radius,
                    length: *length,
                }
            }
            G::Capsule { radius, length } => {
                positive(&[*radius, *length])?;
                Geometry::Capsule {
                    radius: *radius,
                    length: *length,
                }
            }
            G::Sphere { radius } => {
                positive(&[*radius])?;
                Geometry::Sphere { radius: *radius }
            }
            G::Mesh { filename, scale } => {
                let s = scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3]);
                self.finite("link", link, what, s)?;
                Geometry::Mesh {
                    filename: filename.clone(),
                    scale: Vector3::from(s),
                }
            }
        };
        Ok(Collision { origin, geometry })
    }
}

/// 1-based line and column of the `nth` (0-based) start tag `<tag … name="name" …>` in `text`.
fn find_element(text: &str, tag: &str, name: &str, nth: usize) -> Option<(usize, usize)> {
    let open = format!("<{tag}");
    let mut from = 0;
    let mut seen = 0;
    while let Some(rel) = text[from..].find(&open) {
        let start = from + rel;
        let after = start + open.len();
        let end = text[after..]
            .find('>')
            .map(|e| after + e)
            .unwrap_or(text.len());
        let is_tag = text[after..].starts_with(|c: char| c.is_whitespace() || c == '>' || c == '/');
        let head = &text[after..end];
        if is_tag
            && (head.contains(&format!("name=\"{name}\""))
                || head.contains(&format!("name='{name}'")))
        {
            seen += 1;
        }
        if is_tag && seen == nth + 1 {
            let line = text[..start].matches('\n').count() + 1;
            let col = start - text[..start].rfind('\n').map(|p| p + 1).unwrap_or(0) + 1;
            return Some((line, col));
        }
        from = after;
    }
    None
}

/// The most links of a robot loaded (an arm with a hand has a few dozen).
pub const MAX_LINKS: usize = 1024;

/// The largest magnitude of an origin, axis, mass or inertia value in a URDF.
pub const MAX_URDF_MAGNITUDE: f64 = 1e9;

/// The deepest XML element nesting read (a URDF's is four).
pub const MAX_XML_DEPTH: usize = 256;

/// The deepest element nesting of an XML text, by a scan of its tags (comments, processing
/// instructions, declarations and CDATA skipped; quoted attribute values may hold `>`).
fn xml_depth(text: &str) -> usize {
    let b = text.as_bytes();
    let (mut i, mut depth, mut deepest) = (0, 0usize, 0usize);
    let skip_to = |from: usize, end: &[u8]| {
        b[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(b.len(), |k| from + k + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i + 1..];
        if rest.starts_with(b"!--") {
            i = skip_to(i, b"-->");
        } else if rest.starts_with(b"![CDATA[") {
            i = skip_to(i, b"]]>");
        } else if rest.starts_with(b"?") || rest.starts_with(b"!") {
            i = skip_to(i, b">");
        } else if rest.starts_with(b"/") {
            depth = depth.saturating_sub(1);
            i = skip_to(i, b">");
        } else {
            // A start tag: to its '>' outside quotes; self-closing if "/>".
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, q @ (b'"' | b'\'')) => quote = Some(q),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            if j < b.len() && b[j - 1] != b'/' {
                depth += 1;
                deepest = deepest.max(depth);
            }
            i = j + 1;
        }
    }
    deepest
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINK: &str = r#"<robot name="r">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="revolute">
    <parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>"#;

    fn error_of(text: &str) -> String {
        Robot::from_urdf_str(text).unwrap_err().to_string()
    }

    #[test]
    fn deep_nesting_is_refused_before_the_parser_recurses() {
        // 30 000 nested elements overflowed the stack in the XML parser (an abort).
        let deep = format!(
            "<robot name=\"r\"><link name=\"a\"/>{}{}</robot>",
            "<x>".repeat(30_000),
            "</x>".repeat(30_000)
        );
        let e = error_of(&deep);
        assert!(
            e.contains("nested 30001 deep") && e.contains("not a URDF"),
            "{e}"
        );
        // Comments, declarations, quoted '>' and self-closing tags do not count.
        let text = "<?xml version=\"1.0\"?><!-- <a><b> --><robot name=\"a>b\"><link name=\"x\"/><![CDATA[<c><d>]]></robot>";
        assert_eq!(xml_depth(text), 1);
        assert_eq!(xml_depth(TWO_LINK), 3);
    }

    #[test]
    fn loads_a_valid_chain() {
        let r = Robot::from_urdf_str(TWO_LINK).unwrap();
        assert_eq!(r.dof(), 1);
        assert_eq!(r.links().len(), 2);
        assert_eq!(r.joints()[0].child_link, 1);
    }

    #[test]
    fn zero_axis_is_an_error_with_its_line() {
        let e = error_of(&TWO_LINK.replace("0 0 1", "0 0 0"));
        assert!(
            e.contains("<string>:4:3: joint 'j' <axis>: the axis is zero"),
            "{e}"
        );
    }

    #[test]
    fn unknown_links_are_named() {
        let e = error_of(&TWO_LINK.replace("<child link=\"a\"/>", "<child link=\"nope\"/>"));
        assert!(e.contains("unknown link 'nope'"), "{e}");
    }

    #[test]
    fn several_roots_are_listed() {
        let e = error_of(&TWO_LINK.replace(
            "<link name=\"base\"/>",
            "<link name=\"base\"/><link name=\"stray\"/>",
        ));
        assert!(e.contains("several root links (base, stray)"), "{e}");
    }

    #[test]
    fn cycles_are_found() {
        let cyc = TWO_LINK.replace(
            "</robot>",
            r#"<link name="b"/><link name="c"/>
            <joint name="x" type="fixed"><parent link="b"/><child link="c"/></joint>
            <joint name="y" type="fixed"><parent link="c"/><child link="b"/></joint></robot>"#,
        );
        let e = error_of(&cyc);
        assert!(e.contains("cycle"), "{e}");
    }

    #[test]
    fn bad_inertias_are_rejected() {
        let huge = TWO_LINK.replace("<mass value=\"1\"/>", "<mass value=\"1e308\"/>");
        assert!(
            error_of(&huge).contains("beyond ±1e9"),
            "{}",
            error_of(&huge)
        );
        let axis = TWO_LINK.replace("0 0 1", "0 0 1e300");
        assert!(
            error_of(&axis).contains("joint 'j' <axis>"),
            "{}",
            error_of(&axis)
        );
        let neg = TWO_LINK.replace("<mass value=\"1\"/>", "<mass value=\"-1\"/>");
        assert!(error_of(&neg).contains("negative mass"));
        let npd = TWO_LINK.replace("ixx=\"1\"", "ixx=\"-1\"");
        assert!(error_of(&npd).contains("not positive semi-definite"));
        let tri = TWO_LINK.replace("izz=\"1\"", "izz=\"3\"");
        assert!(error_of(&tri).contains("triangle inequality"));
        let nan = TWO_LINK.replace("iyy=\"1\"", "iyy=\"nan\"");
        assert!(
            error_of(&nan).contains("is not finite"),
            "{}",
            error_of(&nan)
        );
    }

    #[test]
    fn unsupported_and_malformed_input() {
        let fl = TWO_LINK.replace("type=\"revolute\"", "type=\"floating\"");
        assert!(error_of(&fl).contains("not supported"));
        assert!(error_of("<robot name='x'>").contains("not a valid URDF"));
        assert!(error_of("").contains("not a valid URDF"));
        let lim = TWO_LINK.replace("lower=\"-1\"", "lower=\"2\"");
        assert!(error_of(&lim).contains("not below upper limit"));
        let e = Robot::from_urdf_file("/nonexistent/robot.urdf")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/nonexistent/robot.urdf: cannot read the file"),
            "{e}"
        );
    }

    #[test]
    fn mimic_must_follow_a_movable_joint() {
        let m = TWO_LINK.replace("</joint>", "<mimic joint=\"ghost\"/></joint>");
        assert!(error_of(&m).contains("unknown joint 'ghost'"));
    }

    #[test]
    fn element_lookup_gives_line_and_column() {
        let text = "<robot>\n  <link name=\"a\"/>\n  <linker name=\"b\"/>\n   <link name='b'/>\n";
        assert_eq!(find_element(text, "link", "a", 0), Some((2, 3)));
        assert_eq!(find_element(text, "link", "b", 0), Some((4, 4)));
        assert_eq!(find_element(text, "link", "b", 1), None);
        assert_eq!(find_element(text, "joint", "a", 0), None);
    }
}
