//! Rigid-body simulation of a 6- or 7-revolute serial arm on rapier3d-f64 (reduced-coordinate multibody).
//!
//! Rapier's public math is glam (`DVec3`, `DQuat`, `DPose3` via glamx); this module speaks
//! nalgebra and converts at the boundary (`From` impls from glamx's / nalgebra's `convert-glam033`).
//!
//! Model notes (rapier 0.36.1):
//! - The base is a fixed rigid body; each link is a dynamic body joined to its parent by a
//!   *multibody* joint (reduced coordinates, no drift). The joint frames are set explicitly:
//!   `local_frame1 = parent_from_joint · R`, `local_frame2 = R`, `R` the minimal rotation taking
//!   +X to the joint axis, so the free DoF (ANG_X) is exactly the URDF angle about `axis`.
//! - The body frame is the URDF link frame (= joint frame); mass properties are given with a local
//!   COM and principal inertia + principal frame.
//! - No colliders at all (no contacts) and one solver iteration (= one substep of `dt`).
//! - Rapier has no joint-torque input: τᵢ is applied as `+zᵢτᵢ` on the child body and `−zᵢτᵢ` on
//!   the parent body (`zᵢ` the joint axis in world). User forces persist across steps, so they
//!   are reset at the start of every `step`.
//! - Rapier integrates v⁺ = v + dt·a with a *semi-implicit* `a` (gyroscopic and Coriolis terms
//!   linearised into the mass matrix, damping implicit), then q⁺ = q + dt·v⁺. With v = 0 this is
//!   exactly ABA; with v ≠ 0 it differs from ABA by O(dt).
use nalgebra::{Isometry3, Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Pose, Rotation, Vector};
use rapier3d_f64::prelude::{
    GenericJointBuilder, IntegrationParameters, JointAxesMask, MassProperties, Multibody,
    MultibodyJointHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};

use crate::robot::{JointArray, MAX_DOF as NJ, RobotModel};

/// The simulated arm.
pub struct Sim {
    world: PhysicsWorld,
    /// Joints of the arm (6 or 7); arrays below are sized for [`NJ`], entries past `n` unused.
    n: usize,
    /// Handle of the first joint (any joint handle identifies the multibody).
    mb_handle: MultibodyJointHandle,
    bodies: [RigidBodyHandle; NJ],
    /// Multibody link ids (internal ids, stable; not the DoF index).
    link_ids: [usize; NJ],
    /// DoF index of each joint in the generalized vectors (valid once the root is fixed).
    dof: [usize; NJ],
    /// Joint axis in the link frame.
    axis: [Vector3<f64>; NJ],
    /// COM of the last link in its frame (the external force is applied about it).
    last_com: Vector3<f64>,
}

fn v3(v: Vector3<f64>) -> Vector {
    v.into()
}

/// Principal moments and principal frame of a symmetric inertia tensor: `I = R·diag(λ)·Rᵀ`.
pub fn principal_inertia(i: &Matrix3<f64>) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let sym = 0.5 * (i + i.transpose());
    let eig = SymmetricEigen::new(sym);
    let mut vecs = eig.eigenvectors;
    let mut vals = eig.eigenvalues;
    if vecs.determinant() < 0.0 {
        vecs.swap_columns(1, 2);
        vals.swap_rows(1, 2);
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&vecs));
    (vals.map(|x| x.max(0.0)), rot)
}

/// Rapier mass properties of a link: mass, COM (link frame), inertia about the COM (link axes).
pub fn mass_properties(mass: f64, com: &Vector3<f64>, inertia: &Matrix3<f64>) -> MassProperties {
    let (principal, frame) = principal_inertia(inertia);
    let frame: Rotation = frame.into();
    MassProperties::with_principal_inertia_frame(v3(*com), mass, v3(principal), frame)
}

impl Sim {
    /// The integration parameters vguide steps with, time step `dt_s`.
    pub fn integration_parameters(dt_s: f64) -> IntegrationParameters {
        IntegrationParameters {
            dt: dt_s,
            // One substep; no contacts. The only constraints are the joint friction rows
            // (docs/architecture.md §4), one PGS pass each, solved before the positions are
            // integrated: with no stabilization pass, rapier solves friction in the first
            // (and only) pass, so the step's friction impulse moves this step's positions.
            num_solver_iterations: 1,
            num_internal_pgs_iterations: 1,
            num_internal_stabilization_iterations: 0,
            // No colliders, so no continuous collision detection: 0 skips the CCD flags pass.
            max_ccd_substeps: 0,
            ..IntegrationParameters::default()
        }
    }

    /// Builds the multibody of `model` (root fixed at the world origin), time step `dt_s`.
    pub fn new(model: &RobotModel, dt_s: f64, gravity_m_per_s2: Vector3<f64>) -> Self {
        Self::with_parameters(model, Self::integration_parameters(dt_s), gravity_m_per_s2)
    }

    /// [`Sim::new`] with explicit integration parameters (for benchmarks and experiments).
    pub fn with_parameters(
        model: &RobotModel,
        params: IntegrationParameters,
        gravity_m_per_s2: Vector3<f64>,
    ) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = v3(gravity_m_per_s2);
        world.integration_parameters = params;

        let base_pose: Pose = Isometry3::identity().into();
        let base = world.insert_body(RigidBodyBuilder::fixed().pose(base_pose));

        let mut parent = base;
        let mut world_from_parent = Isometry3::identity();
        let n = model.dof();
        let mut bodies = [base; NJ];
        let mut handles = Vec::with_capacity(n);
        let mut axis = [Vector3::zeros(); NJ];
        for (k, (l, b)) in model.joints.iter().zip(&model.bodies).enumerate() {
            let a = l.axis.into_inner();
            axis[k] = a;
            let world_from_link = world_from_parent * l.parent_from_joint; // q = 0
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(world_from_link.into())
                    .additional_mass_properties(mass_properties(
                        b.mass_kg,
                        &b.com_m,
                        &b.inertia_kg_m2,
                    ))
                    .can_sleep(false),
            );
            // Frame whose +X is the joint axis; ANG_X is the only free DoF.
            let r = UnitQuaternion::rotation_between(&Vector3::x(), &a).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
            });
            let frame1: Pose = (l.parent_from_joint * r).into();
            let frame2: Pose = Isometry3::from_parts(Default::default(), r).into();
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(frame1)
                .local_frame2(frame2)
                .contacts_enabled(false)
                .build();
            let h = world
                .multibody_joints
                .insert(parent, body, joint, true)
                .expect("multibody joint insertion failed");
            handles.push(h);
            bodies[k] = body;
            parent = body;
            world_from_parent = world_from_link;
        }

        let mb_handle = handles[0];
        let link_ids: [usize; NJ] = std::array::from_fn(|k| {
            handles
                .get(k)
                .map_or(0, |h| world.multibody_joints.get(*h).unwrap().1)
        });
        let mut sim = Sim {
            world,
            n,
            mb_handle,
            bodies,
            link_ids,
            dof: [0; NJ],
            axis,
            last_com: model.bodies[n - 1].com_m,
        };
        {
            let (mb, _) = sim.world.multibody_joints.get_mut(mb_handle).unwrap();
            // Resolves the root type: fixed base => the 6 root DoFs disappear.
            mb.forward_kinematics(&sim.world.bodies, true);
            assert_eq!(mb.ndofs(), n, "root of the multibody is not fixed");
            for k in 0..n {
                sim.dof[k] = mb.link(link_ids[k]).unwrap().assembly_id();
            }
            for (k, l) in model.joints.iter().enumerate() {
                // Rapier gives every new multibody DoF a damping of 0.1 by default.
                mb.damping_mut()[sim.dof[k]] = l.damping_n_m_s_per_rad;
                mb.armature_mut()[sim.dof[k]] = l.armature_kg_m2;
                // Dry friction as rapier's implicit friction row (MuJoCo's `frictionloss`):
                // it holds a joint at rest below the bound instead of chattering about 0.
                mb.frictions_mut()[sim.dof[k]] = l.friction_n_m;
            }
            mb.update_rigid_bodies(&mut sim.world.bodies, true);
        }
        sim
    }

    fn mb(&self) -> &Multibody {
        self.world.multibody_joints.get(self.mb_handle).unwrap().0
    }

    /// Sets joint positions and velocities; link poses are updated immediately.
    pub fn set_state(&mut self, q: &JointArray, dq: &JointArray) {
        let n = self.n;
        let (mb, _) = self.world.multibody_joints.get_mut(self.mb_handle).unwrap();
        let mut disp = [0.0; NJ];
        for k in 0..n {
            let cur = mb.link(self.link_ids[k]).unwrap().joint().coords()[3];
            disp[self.dof[k]] = q[k] - cur;
        }
        mb.apply_displacements(&disp[..n]);
        {
            let mut v = mb.generalized_velocity_mut();
            for k in 0..n {
                v[self.dof[k]] = dq[k];
            }
        }
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
    }

    /// Joint angles, rad (entries past the dof: 0).
    pub fn q(&self) -> JointArray {
        let mb = self.mb();
        std::array::from_fn(|k| {
            if k < self.n {
                mb.link(self.link_ids[k]).unwrap().joint().coords()[3]
            } else {
                0.0
            }
        })
    }

    /// Joint speeds, rad/s (entries past the dof: 0).
    pub fn dq(&self) -> JointArray {
        let v = self.mb().generalized_velocity();
        std::array::from_fn(|k| if k < self.n { v[self.dof[k]] } else { 0.0 })
    }

    /// World pose of link i's frame (i in 0..dof).
    pub fn link_pose(&self, i: usize) -> Isometry3<f64> {
        (*self.mb().link(self.link_ids[i]).unwrap().local_to_world()).into()
    }

    /// One step: joint torques tau (N·m) and an external wrench on the last link: force (N, world) applied at point (m, world), plus a pure torque (N·m, world).
    pub fn step(
        &mut self,
        tau: &JointArray,
        force_n: Vector3<f64>,
        at_point_m: Vector3<f64>,
        torque_n_m: Vector3<f64>,
    ) {
        let n = self.n;
        let poses: [Isometry3<f64>; NJ] = std::array::from_fn(|k| {
            if k < n {
                self.link_pose(k)
            } else {
                Isometry3::identity()
            }
        });
        for &h in &self.bodies[..n] {
            let rb = &mut self.world.bodies[h];
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
        for k in 0..n {
            let z = poses[k].rotation * self.axis[k];
            let t = v3(z * tau[k]);
            self.world.bodies[self.bodies[k]].add_torque(t, true);
            if k > 0 {
                self.world.bodies[self.bodies[k - 1]].add_torque(-t, true);
            }
        }
        // Wrench on the last link, reduced to its COM (where rapier applies body forces).
        let com = poses[n - 1] * nalgebra::Point3::from(self.last_com);
        let torque = torque_n_m + (at_point_m - com.coords).cross(&force_n);
        let last = &mut self.world.bodies[self.bodies[n - 1]];
        last.add_force(v3(force_n), true);
        last.add_torque(v3(torque), true);
        self.world.step();
    }

    /// Multibody DoF Coulomb friction bounds currently used by rapier, N·m (for checks).
    pub fn frictions(&self) -> JointArray {
        let f = self.mb().frictions();
        std::array::from_fn(|k| if k < self.n { f[self.dof[k]] } else { 0.0 })
    }

    /// Multibody DoF damping currently used by rapier (for checks).
    pub fn damping(&self) -> JointArray {
        let d = self.mb().damping();
        std::array::from_fn(|k| if k < self.n { d[self.dof[k]] } else { 0.0 })
    }
}
