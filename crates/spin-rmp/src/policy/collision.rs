//! Stages 2 and 3 of the step: the collision leaves (sphere ↔ obstacle and target parts,
//! barrier on the signed distance, [`leaves::barrier`] through [`maps::obstacle_distance`])
//! and the self-collision leaves (sphere ↔ sphere, [`maps::sphere_distance`]). Collision RMPs
//! are gathered per link at its origin (`J_c = G J_o`, `G = [I, −[r]×]`) and pulled back once
//! per link, through a `J_o` without the finger joints' columns: the fingers are the hand
//! servo's, not coordinates of these leaves (see `Policy::group_kinematics`).

use super::data::PolicyData;
use super::model::Policy;
use crate::{leaves, maps};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use spin_model::spatial::skew;
use spin_scene::geometry::Part;

impl Policy {
    /// The 6-vector `Gᵀ v = [v; r × v]` that maps a point quantity at offset `r` from a link's
    /// origin onto the link's `[v; ω]` Jacobian rows (`J_c = G J_o`, `G = [I, −[r]×]`).
    #[inline]
    fn at_origin(r: &Vector3<f64>, v: &Vector3<f64>) -> Vector6<f64> {
        let m = r.cross(v);
        Vector6::new(v.x, v.y, v.z, m.x, m.y, m.z)
    }

    /// Stage 2: collision leaves, per (sphere, part) on the distance, aggregated per sphere
    /// into one 3-D RMP at its centre (`f = Σ n m (a − ċᵀHċ)`, `M = Σ m n nᵀ`: the 1-D maps'
    /// `J = nᵀ J_c`, `J̇q̇ = nᵀ J̇_c q̇ + ċᵀ H ċ`, summed), then gathered per link at its origin
    /// (`J_c = G J_o`, `G = [I, −[r]×]`: force `Gᵀ(f − M J̇q̇_c)`, metric `Gᵀ M G`) and pulled
    /// back once per link through `J_o` — the same RMP as a pullback per sphere, with one
    /// Jacobian per link instead of one per sphere.
    pub(super) fn collision_leaves(
        &self,
        data: &mut PolicyData,
        qd: &[f64],
        active_target: Option<usize>,
    ) {
        let p = &self.params.collision;
        let targets = self.target_parts.iter().map(|(t, part)| (Some(*t), part));
        for (g, group) in self.groups.iter().enumerate() {
            if !self.moving[group.spheres.start] {
                continue;
            }
            let reach = p.radius + group.radius;
            for (owner, part) in self
                .obstacle_parts
                .iter()
                .map(|part| (None, part))
                .chain(targets.clone())
            {
                if part.aabb_distance_squared(&data.group_centre[g]) > reach * reach {
                    continue;
                }
                for k in group.spheres.clone() {
                    if owner.is_some() && self.gripper_sphere[k] && owner == active_target {
                        continue;
                    }
                    self.sphere_obstacle(data, k, part, qd);
                }
            }
            self.gather_at_origin(data, g);
        }
    }

    /// Gathers group `g`'s sphere RMPs at its link's origin `o` (sphere `k` at offset
    /// `r = c_k − o`): force `Σ Gᵀ(f − M J̇q̇_c)`, metric `Σ Gᵀ M G` with `G = [I, −[r]×]`,
    /// then pulls them back once through the link's Jacobian `J_o` (if any sphere was hit).
    fn gather_at_origin(&self, data: &mut PolicyData, g: usize) {
        let group = &self.groups[g];
        let mut any = false;
        data.group_f[g] = Vector6::zeros();
        data.group_m[g] = Matrix6::zeros();
        for k in group.spheres.clone() {
            if !data.sphere_hit[k] {
                continue;
            }
            any = true;
            let r = data.centre[k] - data.group_origin[g];
            let m = data.sphere_m[k];
            let effective = data.sphere_f[k] - m * data.centre_jdqd[k];
            data.group_f[g] += Self::at_origin(&r, &effective);
            // Gᵀ M G with G = [I, −[r]×]: [[M, −M[r]×], [[r]×M, −[r]×M[r]×]].
            let rx = skew(&r);
            let m_rx = m * rx;
            let mut block = Matrix6::zeros();
            block.fixed_view_mut::<3, 3>(0, 0).copy_from(&m);
            block.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-m_rx));
            block.fixed_view_mut::<3, 3>(3, 0).copy_from(&(rx * m));
            block
                .fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&(-(rx * m_rx)));
            data.group_m[g] += block;
        }
        if any {
            data.rmp
                .add_pulled6(&data.group_jac[g], &data.group_f[g], &data.group_m[g]);
        }
    }

    /// One (sphere, part) distance leaf, accumulated into the sphere's 3-D RMP.
    fn sphere_obstacle(&self, data: &mut PolicyData, k: usize, part: &Part, qd: &[f64]) {
        let p = &self.params.collision;
        let Some(prox) = part.sphere_proximity(&data.centre[k], self.spheres[k].radius, p.radius)
        else {
            return;
        };
        if prox.distance >= p.radius {
            return;
        }
        self.sphere_kinematics(data, k, qd);
        data.report.active_pairs += 1;
        data.report.min_clearance = data.report.min_clearance.min(prox.distance);
        let (d_dot, d_jdqd) =
            maps::obstacle_distance(&prox, &data.centre_dot[k], &data.centre_jdqd[k]);
        let (a, m) = leaves::barrier(p, prox.distance, d_dot);
        if m == 0.0 {
            return;
        }
        // The sphere's 3-D RMP is pulled back with the centre's own J̇q̇ (nᵀ of which is part of
        // d_jdqd), so only the normal-turning term is folded into the force here.
        let curvature = d_jdqd - prox.normal.dot(&data.centre_jdqd[k]);
        if !data.sphere_hit[k] {
            data.sphere_f[k] = Vector3::zeros();
            data.sphere_m[k] = Matrix3::zeros();
            data.sphere_hit[k] = true;
        }
        data.sphere_f[k] += prox.normal * (m * (a - curvature));
        data.sphere_m[k] += prox.normal * prox.normal.transpose() * m;
    }

    /// Stage 3: self-collision leaves between sphere pairs of non-adjacent links, on
    /// `d = ‖c_i − c_j‖ − r_i − r_j`: `J = nᵀ (J_i − J_j)`,
    /// `J̇q̇ = nᵀ (J̇_i q̇ − J̇_j q̇) + Δċᵀ (I − n nᵀ) Δċ / ‖c_i − c_j‖`.
    pub(super) fn self_collision_leaves(&self, data: &mut PolicyData, qd: &[f64]) {
        let p = &self.params.self_collision;
        for (ga, gb, range) in &self.self_groups {
            let gap = (data.group_centre[*ga] - data.group_centre[*gb]).norm()
                - self.groups[*ga].radius
                - self.groups[*gb].radius;
            if gap >= p.radius {
                continue;
            }
            for &(i, j) in &self.self_pairs[range.clone()] {
                self.self_pair(data, i, j, qd);
            }
        }
    }

    /// One self-collision sphere pair.
    fn self_pair(&self, data: &mut PolicyData, i: usize, j: usize, qd: &[f64]) {
        let p = &self.params.self_collision;
        let delta = data.centre[i] - data.centre[j];
        let rho = delta.norm();
        let d = rho - self.spheres[i].radius - self.spheres[j].radius;
        if d >= p.radius || rho < 1e-9 {
            return;
        }
        self.sphere_kinematics(data, i, qd);
        self.sphere_kinematics(data, j, qd);
        data.report.min_self_clearance = data.report.min_self_clearance.min(d);
        let dv = data.centre_dot[i] - data.centre_dot[j];
        let (n, d_dot, jdqd) =
            maps::sphere_distance(&delta, &dv, &(data.centre_jdqd[i] - data.centre_jdqd[j]));
        let (a, m) = leaves::barrier(p, d, d_dot);
        if m == 0.0 {
            return;
        }
        let (gi, gj) = (self.sphere_group[i], self.sphere_group[j]);
        let wi = Self::at_origin(&(data.centre[i] - data.group_origin[gi]), &n);
        let wj = Self::at_origin(&(data.centre[j] - data.group_origin[gj]), &n);
        for c in 0..data.row.len() {
            data.row[c] =
                data.group_jac[gi].column(c).dot(&wi) - data.group_jac[gj].column(c).dot(&wj);
        }
        let row = std::mem::take(&mut data.row);
        data.rmp.add_scalar(&row, jdqd, 1.0, a, m);
        data.row = row;
    }
}
