//! The link tree of a URDF: its links and joints by name, the one root, the depth-first walk
//! that folds fixed joints into their parents, and the mimic joints tied to their leaders.

use super::{Builder, Tree, MAX_LINKS};
use crate::error::ModelError;
use crate::model::{Joint, JointKind, Link, Mimic, Robot};
use crate::spatial::{Inertia, Se3};
use nalgebra::Vector3;
use std::collections::HashMap;

impl Builder<'_> {
    /// The model of `urdf`: its size checked, its link tree found, walked depth-first from
    /// the root (children in file order) into links and movable joints, and its mimic joints
    /// tied to their leaders.
    pub(super) fn build(&self, urdf: &urdf_rs::Robot) -> Result<Robot, ModelError> {
        self.check_size(urdf)?;
        let tree = self.tree(urdf)?;
        let (links, mut joints, mimics) = self.walk(urdf, &tree)?;
        let joint_index: HashMap<String, usize> = joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.clone(), i))
            .collect();
        self.tie_mimics(&mut joints, &joint_index, &mimics, &tree.joint_by_name)?;
        let link_index = links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.clone(), i))
            .collect();
        Ok(Robot {
            name: urdf.name.clone(),
            joints,
            links,
            link_index,
            joint_index,
            gravity: Vector3::new(0.0, 0.0, -9.81),
        })
    }

    /// At least one link, at most [`MAX_LINKS`].
    pub(super) fn check_size(&self, urdf: &urdf_rs::Robot) -> Result<(), ModelError> {
        if urdf.links.is_empty() {
            return Err(self.err("robot", &urdf.name, "", "the robot has no <link>"));
        }
        if urdf.links.len() > MAX_LINKS {
            return Err(self.err(
                "robot",
                &urdf.name,
                "",
                format!(
                    "{} links; SPIN loads robots of at most {MAX_LINKS} (a 10 000-link chain \
                     made `scene check` run for minutes)",
                    urdf.links.len()
                ),
            ));
        }
        Ok(())
    }

    /// The links and joints by name (each name once), each link's parent joint (one at
    /// most), each link's child joints, and the one root.
    pub(super) fn tree<'u>(&self, urdf: &'u urdf_rs::Robot) -> Result<Tree<'u>, ModelError> {
        let mut link_by_name: HashMap<&str, usize> = HashMap::new();
        for (i, l) in urdf.links.iter().enumerate() {
            if link_by_name.insert(l.name.as_str(), i).is_some() {
                return Err(self.err_at("link", &l.name, 1, "", "a second link has this name"));
            }
        }
        let mut joint_by_name: HashMap<&str, usize> = HashMap::new();
        let mut parent_of: Vec<Option<(usize, usize)>> = vec![None; urdf.links.len()];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); urdf.links.len()];
        for (ji, j) in urdf.joints.iter().enumerate() {
            if joint_by_name.insert(j.name.as_str(), ji).is_some() {
                return Err(self.err_at("joint", &j.name, 1, "", "a second joint has this name"));
            }
            let link = |name: &str, tag: &str| {
                link_by_name.get(name).copied().ok_or_else(|| {
                    self.err("joint", &j.name, tag, format!("unknown link '{name}'"))
                })
            };
            let p = link(&j.parent.link, "<parent>")?;
            let c = link(&j.child.link, "<child>")?;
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
        let root = self.root(urdf, &parent_of)?;
        Ok(Tree {
            link_by_name,
            joint_by_name,
            parent_of,
            children,
            root,
        })
    }

    /// The one link without a parent.
    pub(super) fn root(
        &self,
        urdf: &urdf_rs::Robot,
        parent_of: &[Option<(usize, usize)>],
    ) -> Result<usize, ModelError> {
        let roots: Vec<usize> = (0..urdf.links.len())
            .filter(|&l| parent_of[l].is_none())
            .collect();
        match roots.as_slice() {
            [r] => Ok(*r),
            [] => Err(self.err(
                "robot",
                &urdf.name,
                "",
                "every link has a parent: the joints form a cycle",
            )),
            many => {
                let names: Vec<&str> = many.iter().map(|&l| urdf.links[l].name.as_str()).collect();
                Err(self.err(
                    "robot",
                    &urdf.name,
                    "",
                    format!(
                        "several root links ({}): a URDF is one tree; join them with fixed joints",
                        names.join(", ")
                    ),
                ))
            }
        }
    }

    /// Depth-first from the root, children in file order: the links in that order, the
    /// movable joints (a fixed joint's child link rides on its parent's joint), and the
    /// mimic elements to tie once every joint has its index.
    #[allow(clippy::type_complexity)]
    pub(super) fn walk<'u>(
        &self,
        urdf: &'u urdf_rs::Robot,
        tree: &Tree,
    ) -> Result<
        (
            Vec<Link>,
            Vec<Joint>,
            Vec<(usize, &'u urdf_rs::Mimic, &'u str)>,
        ),
        ModelError,
    > {
        let mut links: Vec<Link> = Vec::with_capacity(urdf.links.len());
        let mut joints: Vec<Joint> = Vec::new();
        let mut new_index: Vec<Option<usize>> = vec![None; urdf.links.len()];
        let mut mimics = Vec::new();
        let mut stack: Vec<usize> = vec![tree.root];
        while let Some(ul) = stack.pop() {
            let link = &urdf.links[ul];
            let (owner, placement, parent) = match tree.parent_of[ul] {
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
                            let index = joints.len();
                            if let Some(m) = &j.mimic {
                                mimics.push((index, m, j.name.as_str()));
                            }
                            let joint =
                                self.movable(j, kind, parent_link.joint, placement, links.len())?;
                            joints.push(joint);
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
            for &uj in tree.children[ul].iter().rev() {
                stack.push(tree.link_by_name[urdf.joints[uj].child.link.as_str()]);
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
        Ok((links, joints, mimics))
    }

    /// A movable joint of `kind` after joint `parent`, at `placement` (in the parent joint's
    /// frame), moving link `child_link`: its limits and its `<dynamics>` (damping and
    /// friction, finite and ≥ 0; none: 0). Its inertia is added as its links are walked.
    pub(super) fn movable(
        &self,
        j: &urdf_rs::Joint,
        kind: JointKind,
        parent: Option<usize>,
        placement: Se3,
        child_link: usize,
    ) -> Result<Joint, ModelError> {
        let limits = self.limits(j)?;
        let (damping, friction) = match &j.dynamics {
            Some(d) => {
                self.finite("joint", &j.name, "<dynamics>", [d.damping, d.friction])?;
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
        Ok(Joint {
            name: j.name.clone(),
            kind,
            parent,
            placement,
            inertia: Inertia::zero(),
            limits,
            damping,
            friction,
            armature: 0.0,
            mimic: None,
            child_link,
        })
    }

    /// Each `<mimic>` tied to its leader: a movable joint other than itself, not a mimic
    /// itself, with a finite multiplier and offset.
    pub(super) fn tie_mimics(
        &self,
        joints: &mut [Joint],
        joint_index: &HashMap<String, usize>,
        mimics: &[(usize, &urdf_rs::Mimic, &str)],
        joint_by_name: &HashMap<&str, usize>,
    ) -> Result<(), ModelError> {
        for &(index, m, name) in mimics {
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
        for j in joints.iter() {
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
        Ok(())
    }
}
