//! `CraneWorld`: the rapier world of one episode. The crane structure is kinematic and
//! moved by the actuator model; the rope links, hook and payload are dynamic bodies
//! joined by spherical impulse joints; the static scene comes from crane-core.

use crane_core::geometry::{link_collider, pose3};
use crane_core::{CraneSpec, DVec3, JointPos, LinkFrame, Scenario};
use rapier3d::prelude::*;

use crate::SimConfig;

/// Collision groups. Interactions (both sides must agree):
/// static <-> rope, static <-> load, crane <-> load, crane <-> scene (obstacles and
/// environment, not the truck the crane stands on nor the ground). The rope does not
/// collide with the crane it hangs from, nor with the hook and payload it carries.
mod groups {
    use rapier3d::prelude::Group;
    pub const STATIC: Group = Group::GROUP_1;
    /// Seen by the lidar: obstacles and environment (everything but the load with
    /// `[lidar] sees = "everything"`).
    pub const LIDAR: Group = Group::GROUP_2;
    pub const CRANE: Group = Group::GROUP_3;
    pub const ROPE: Group = Group::GROUP_4;
    pub const LOAD: Group = Group::GROUP_5;
    /// Obstacles and environment: what the crane's structure must not touch.
    pub const SCENE: Group = Group::GROUP_6;
}

/// What a dynamic part of the suspended load is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadPart {
    /// A rope link.
    Rope,
    /// The hook.
    Hook,
    /// The payload.
    Payload,
}

impl LoadPart {
    /// The part's name in a collision (`rope`, `hook`, `payload`).
    pub fn name(self) -> &'static str {
        match self {
            LoadPart::Rope => "rope",
            LoadPart::Hook => "hook",
            LoadPart::Payload => "payload",
        }
    }
}

/// A contact that ends an episode ([`CraneWorld::first_contact`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact<'a> {
    /// Name of what was touched (`fence`, `ground`, ...).
    pub with: &'a str,
    /// The part that touched it (`rope`, `hook`, `payload` or a crane link).
    pub by: &'a str,
    /// The deepest contact point, on the part's surface (world, m).
    pub point: DVec3,
}

/// The gap within which the payload counts as landing on its support (m): a landing is
/// judged as it meets the support, before the solver's contact has slowed it; only an
/// actual contact can be a collision.
pub const SUPPORT_GAP_M: f32 = 0.005;

/// The rapier world of one episode and the handles of its parts.
pub struct CraneWorld {
    /// Sets and pipeline (public for inspection and tests).
    pub world: PhysicsWorld,
    /// Kinematic bodies of the column, the boom and the extension.
    pub crane_bodies: [RigidBodyHandle; 3],
    /// Rope links from the tip down.
    pub rope: Vec<RigidBodyHandle>,
    /// The hook.
    pub hook: RigidBodyHandle,
    /// The payload.
    pub payload: RigidBodyHandle,
    /// Joints from the tip down to the payload (rope links, hook, payload).
    pub joints: Vec<ImpulseJointHandle>,
    /// Colliders of rope, hook and payload, checked for contacts.
    pub load_colliders: Vec<(ColliderHandle, LoadPart)>,
    /// Colliders of the crane's structure with their links' names, checked for contacts
    /// with obstacles and environment.
    pub crane_colliders: Vec<(ColliderHandle, String)>,
    /// Names by collider `user_data`.
    pub names: Vec<String>,
    /// `user_data` of the start surface (contact allowed until lift-off).
    pub start_surface: u128,
    /// `user_data` of the target's support (the payload's contacts with it are judged
    /// as touchdowns, [`CraneWorld::support_contact`]).
    pub support: u128,
    /// Link length of the rope (m).
    pub link_m: f64,
    /// Extension-frame x of the tip (m).
    tip_local_x: f32,
    /// Whether a physics step has run: rapier's broad phase, which the query pipeline
    /// searches, is empty until then.
    stepped: bool,
}

fn v3(v: DVec3) -> Vector {
    v.as_vec3()
}

impl CraneWorld {
    /// Builds the world for `scenario` with the crane at joint position `q` and the rope
    /// hanging straight down from the tip to the payload resting at its start.
    pub fn build(scenario: &Scenario, q: &JointPos, cfg: &SimConfig) -> CraneWorld {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        let ip = &mut world.integration_parameters;
        ip.dt = (scenario.limits.control_period_s / f64::from(scenario.limits.physics_substeps))
            as Real;
        ip.num_solver_iterations = cfg.solver_iterations;
        ip.warmstart_joints = cfg.warmstart_joints;
        ip.num_internal_pgs_iterations = cfg.pgs_iterations;

        let mut names: Vec<String> = Vec::new();
        let name_id = |names: &mut Vec<String>, n: &str| -> u128 {
            if let Some(i) = names.iter().position(|x| x == n) {
                i as u128
            } else {
                names.push(n.to_string());
                (names.len() - 1) as u128
            }
        };

        // What the hook lidar sees (see `groups::LIDAR`).
        let everything = scenario.lidar.sees == crane_core::LidarSees::Everything;
        // Static scene: one fixed collider per item.
        let mut start_surface = u128::MAX;
        let mut support = u128::MAX;
        for item in &scenario.scene.items {
            let id = name_id(&mut names, &item.name);
            if item.name == scenario.start_surface.0 {
                start_surface = id;
            }
            if item.name == scenario.support.0 {
                support = id;
            }
            let mut member = if item.lidar_visible || everything {
                groups::STATIC | groups::LIDAR
            } else {
                groups::STATIC
            };
            let scene_item = matches!(
                item.kind,
                crane_core::SceneKind::Obstacle | crane_core::SceneKind::Environment
            );
            if scene_item {
                member |= groups::SCENE;
            }
            let filter = if scene_item {
                groups::ROPE | groups::LOAD | groups::CRANE
            } else {
                groups::ROPE | groups::LOAD
            };
            let collider = ColliderBuilder::new(item.shape.clone())
                .position(item.pose)
                .user_data(id)
                .friction(0.6)
                .collision_groups(InteractionGroups::new(
                    member,
                    filter,
                    InteractionTestMode::And,
                ));
            world.insert_collider(collider, None);
        }

        // Crane structure: three kinematic bodies carrying their links' colliders.
        let crane = &scenario.crane;
        let poses = crane.poses(q);
        let frames = [LinkFrame::Column, LinkFrame::Boom, LinkFrame::Extension];
        let mut crane_bodies = [RigidBodyHandle::invalid(); 3];
        let mut crane_colliders = Vec::new();
        let crane_member = if everything {
            groups::CRANE | groups::LIDAR
        } else {
            groups::CRANE
        };
        for (k, frame) in frames.iter().enumerate() {
            let body =
                RigidBodyBuilder::kinematic_position_based().pose(pose3(&poses.frame(*frame)));
            let h = world.insert_body(body);
            crane_bodies[k] = h;
            for s in crane.shapes.iter().filter(|s| s.frame == *frame) {
                let id = name_id(&mut names, &s.link);
                let (shape, local) = link_collider(s);
                let collider = ColliderBuilder::new(shape)
                    .position(local)
                    .user_data(id)
                    // Kinematic against fixed: contacts are computed, not resolved.
                    .active_collision_types(
                        ActiveCollisionTypes::default() | ActiveCollisionTypes::KINEMATIC_FIXED,
                    )
                    .collision_groups(InteractionGroups::new(
                        crane_member,
                        groups::LOAD | groups::SCENE,
                        InteractionTestMode::And,
                    ));
                let ch = world.insert_collider(collider, Some(h));
                crane_colliders.push((ch, s.link.clone()));
            }
        }
        let tip_local_x = (crane.tip_offset_m - crane.telescope_origin_m) as f32;

        // Rope, hook and payload hanging straight below the tip.
        let tip = v3(poses.tip);
        let links = cfg.rope_links.unwrap_or(scenario.rope.links).max(1);
        let link_m = scenario.rope.length_m / f64::from(links);
        let half = (link_m * 0.5) as f32;
        let radius = scenario.rope.radius_m as f32;
        let link_mass = (scenario.rope.mass_per_m_kg * link_m) as Real;
        let rope_id = name_id(&mut names, "rope");
        let rope_groups =
            InteractionGroups::new(groups::ROPE, groups::STATIC, InteractionTestMode::And);
        let load_groups = InteractionGroups::new(
            groups::LOAD,
            groups::STATIC | groups::CRANE,
            InteractionTestMode::And,
        );
        let mut rope = Vec::new();
        let mut joints = Vec::new();
        let mut load_colliders = Vec::new();
        let mut parent = crane_bodies[2];
        let mut parent_anchor = Vector::new(tip_local_x, 0.0, 0.0);
        for i in 0..links {
            let center = tip - Vector::Z * (half * (2 * i + 1) as f32);
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .translation(center)
                    .can_sleep(false)
                    .additional_solver_iterations(cfg.rope_extra_iterations),
            );
            let c = world.insert_collider(
                ColliderBuilder::capsule_z((half - radius).max(0.0), radius)
                    .mass(link_mass)
                    .user_data(rope_id)
                    .collision_groups(rope_groups),
                Some(body),
            );
            load_colliders.push((c, LoadPart::Rope));
            joints.push(world.insert_impulse_joint(
                parent,
                body,
                spherical(parent_anchor, Vector::Z * half, cfg),
            ));
            rope.push(body);
            parent = body;
            parent_anchor = -Vector::Z * half;
        }
        let rh = scenario.hook.radius_m as f32;
        let hook_center = tip - Vector::Z * (scenario.rope.length_m as f32 + rh);
        let hook = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(hook_center)
                .can_sleep(false)
                .additional_solver_iterations(cfg.rope_extra_iterations),
        );
        let hook_id = name_id(&mut names, "hook");
        let hc = world.insert_collider(
            ColliderBuilder::ball(rh)
                .mass(scenario.hook.mass_kg as Real)
                .user_data(hook_id)
                .collision_groups(load_groups),
            Some(hook),
        );
        load_colliders.push((hc, LoadPart::Hook));
        joints.push(world.insert_impulse_joint(
            parent,
            hook,
            spherical(parent_anchor, Vector::Z * rh, cfg),
        ));

        let p = &scenario.payload;
        let payload_center = v3(p.start);
        let body_rot = Rotation::from_rotation_z(p.yaw_rad as f32);
        let payload = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(payload_center, body_rot))
                .can_sleep(false)
                .additional_solver_iterations(cfg.rope_extra_iterations),
        );
        let payload_id = name_id(&mut names, "payload");
        // parry's cylinder axis is y: turn it onto the body's x (the column's axis).
        let pc = world.insert_collider(
            ColliderBuilder::cylinder((p.length_m * 0.5) as Real, p.radius_m as Real)
                .rotation(Vector::new(0.0, 0.0, -std::f32::consts::FRAC_PI_2))
                .mass(p.mass_kg as Real)
                .friction(0.6)
                .user_data(payload_id)
                .collision_groups(load_groups),
            Some(payload),
        );
        load_colliders.push((pc, LoadPart::Payload));
        let sling_top = (p.radius_m + scenario.hook.sling_m) as f32;
        joints.push(world.insert_impulse_joint(
            hook,
            payload,
            spherical(-Vector::Z * rh, Vector::Z * sling_top, cfg),
        ));

        CraneWorld {
            world,
            crane_bodies,
            rope,
            hook,
            payload,
            joints,
            load_colliders,
            crane_colliders,
            names,
            start_surface,
            support,
            link_m,
            tip_local_x,
            stepped: false,
        }
    }

    /// Moves the kinematic crane bodies to joint position `q` at the end of the next step.
    pub fn set_crane_target(&mut self, crane: &CraneSpec, q: &JointPos) {
        let poses = crane.poses(q);
        let frames = [LinkFrame::Column, LinkFrame::Boom, LinkFrame::Extension];
        for (h, f) in self.crane_bodies.iter().zip(frames) {
            if let Some(b) = self.world.bodies.get_mut(*h) {
                b.set_next_kinematic_position(pose3(&poses.frame(f)));
            }
        }
    }

    /// Sets the wind's drag on the payload and the hook as their external forces for
    /// the next physics step (the payload's projected area from its current
    /// orientation; its long axis is the body's x).
    pub fn apply_wind(&mut self, wind: &crate::disturb::Wind, s: &Scenario) {
        let (vel, axis) = {
            let b = &self.world.bodies[self.payload];
            (
                b.linvel().as_dvec3(),
                (*b.rotation() * Vector::X).as_dvec3(),
            )
        };
        let f = wind.payload_force(vel, axis, s.payload.length_m, s.payload.radius_m);
        let hook_vel = self.vel(self.hook);
        let fh = wind.hook_force(hook_vel, s.hook.radius_m);
        for (h, f) in [(self.payload, f), (self.hook, fh)] {
            if let Some(b) = self.world.bodies.get_mut(h) {
                b.reset_forces(false);
                b.add_force(v3(f), true);
            }
        }
    }

    /// Advances the physics by one step.
    pub fn step(&mut self) {
        self.world.step();
        self.stepped = true;
    }

    /// The first contact of rope, hook or payload with anything, or of the crane's
    /// structure with an obstacle or the environment: `(what was touched, the part that
    /// touched it)`. Contacts with the start surface are ignored while `allow_start` is
    /// set, and the payload's contacts with the support while `allow_support` is (they
    /// are judged by [`CraneWorld::support_contact`]).
    pub fn first_contact(&self, allow_start: bool, allow_support: bool) -> Option<Contact<'_>> {
        let name = |id: u128| {
            self.names
                .get(id as usize)
                .map_or("unknown", |s| s.as_str())
        };
        for (c, part) in &self.load_colliders {
            let skip_support = allow_support && *part == LoadPart::Payload;
            if let Some((id, point)) = self.touching(*c, |id| {
                !(allow_start && id == self.start_surface || skip_support && id == self.support)
            }) {
                return Some(Contact {
                    with: name(id),
                    by: part.name(),
                    point,
                });
            }
        }
        for (c, link) in &self.crane_colliders {
            // Contacts with the load are the load's, found above.
            if let Some((id, point)) = self.touching(*c, |_| true) {
                return Some(Contact {
                    with: name(id),
                    by: link.as_str(),
                    point,
                });
            }
        }
        None
    }

    /// The deepest point of the payload's contact with the support (world, m) and
    /// whether they touch (otherwise they are within [`SUPPORT_GAP_M`]), if either.
    pub fn support_contact(&self) -> Option<(DVec3, bool)> {
        let (c, _) = self
            .load_colliders
            .iter()
            .find(|(_, p)| *p == LoadPart::Payload)?;
        self.within_gap(*c, SUPPORT_GAP_M, |id| id == self.support)
            .map(|(_, p, dist)| (p, dist <= 0.0))
    }

    /// The name of the support.
    pub fn support_name(&self) -> &str {
        self.names
            .get(self.support as usize)
            .map_or("unknown", |s| s.as_str())
    }

    /// The sling's pull on the payload in the last physics step: the vertical component
    /// of the force of the hook-payload joint on the payload (N, upward positive; its
    /// weight when it hangs still, about 0 when its support carries it).
    pub fn sling_pull_n(&self) -> f64 {
        let Some(j) = self
            .joints
            .last()
            .and_then(|h| self.world.impulse_joints.get(*h))
        else {
            return 0.0;
        };
        // The impulse written back is the last solver substep's.
        let ip = &self.world.integration_parameters;
        let dt = f64::from(ip.dt) / ip.num_solver_iterations.max(1) as f64;
        // The joint's impulse is in its first body's (the hook's) frame and acts on the
        // second body (the payload) with this sign.
        let i = j.impulses;
        let frame1 = *self.world.bodies[self.hook].rotation() * j.data.local_frame1.rotation;
        let world = frame1 * Vector::new(i[0], i[1], i[2]);
        -f64::from(world.z) / dt
    }

    /// The `user_data` of a collider in contact with `c` that `keep` accepts, and the
    /// deepest contact point on `c` (world, m).
    fn touching(&self, c: ColliderHandle, keep: impl Fn(u128) -> bool) -> Option<(u128, DVec3)> {
        self.within_gap(c, 0.0, keep).map(|(id, p, _)| (id, p))
    }

    /// [`Self::touching`] for contacts closer than `gap` (m), with the contact's distance
    /// (at most 0 when touching): the solver's speculative contacts hold a body that
    /// comes down slowly a hair above what it lands on, so a landing is seen within a
    /// small gap, before the solver has slowed the body.
    fn within_gap(
        &self,
        c: ColliderHandle,
        gap: f32,
        keep: impl Fn(u128) -> bool,
    ) -> Option<(u128, DVec3, f32)> {
        for pair in self.world.contact_pairs_with(c) {
            if !pair.has_any_active_contact() {
                continue;
            }
            let Some((_, contact)) = pair.find_deepest_contact() else {
                continue;
            };
            if contact.dist > gap {
                continue;
            }
            let (other, on_c) = if pair.collider1 == c {
                (pair.collider2, contact.local_p1)
            } else {
                (pair.collider1, contact.local_p2)
            };
            let (Some(col), Some(mine)) =
                (self.world.colliders.get(other), self.world.colliders.get(c))
            else {
                continue;
            };
            if keep(col.user_data) {
                let point = mine.position().transform_point(on_c).as_dvec3();
                return Some((col.user_data, point, contact.dist));
            }
        }
        None
    }

    /// Position of a body (m).
    pub fn pos(&self, h: RigidBodyHandle) -> DVec3 {
        self.world.bodies[h].translation().as_dvec3()
    }

    /// Orientation of a body.
    pub fn rot(&self, h: RigidBodyHandle) -> crane_core::DQuat {
        let q = self.world.bodies[h].rotation();
        crane_core::DQuat::from_xyzw(
            f64::from(q.x),
            f64::from(q.y),
            f64::from(q.z),
            f64::from(q.w),
        )
    }

    /// Velocity of a body's centre of mass (m/s).
    pub fn vel(&self, h: RigidBodyHandle) -> DVec3 {
        self.world.bodies[h].linvel().as_dvec3()
    }

    /// The top end of each rope link, from the tip down (world, m): the rope is the
    /// chain through these points to the hook.
    pub fn rope_points(&self) -> Vec<DVec3> {
        let half = (self.link_m * 0.5) as Real;
        self.rope
            .iter()
            .map(|h| {
                self.world.bodies[*h]
                    .position()
                    .transform_point(Vector::Z * half)
                    .as_dvec3()
            })
            .collect()
    }

    /// The point where the rope hangs from the tip, in the world (m).
    pub fn tip(&self) -> DVec3 {
        let b = &self.world.bodies[self.crane_bodies[2]];
        b.position()
            .transform_point(Vector::new(self.tip_local_x, 0.0, 0.0))
            .as_dvec3()
    }

    /// Total separation of the joint anchors from the tip to the hook, over the rope
    /// length: how much the link chain has stretched (0.01 = 1 %).
    pub fn rope_stretch(&self, rope_length_m: f64) -> f64 {
        let n = self.joints.len() - 1; // the last joint is the sling to the payload
        let mut gap = 0.0;
        for jh in &self.joints[..n] {
            let Some(j) = self.world.impulse_joints.get(*jh) else {
                continue;
            };
            let a1 = self.world.bodies[j.body1()].position() * j.data.local_frame1.translation;
            let a2 = self.world.bodies[j.body2()].position() * j.data.local_frame2.translation;
            gap += f64::from((a1 - a2).length());
        }
        gap / rope_length_m
    }

    /// Whether every dynamic body has a finite pose and a speed below `max_speed`.
    pub fn is_sane(&self, max_speed: f64) -> bool {
        let max2 = (max_speed * max_speed) as Real;
        self.rope
            .iter()
            .chain([&self.hook, &self.payload])
            .all(|h| {
                let b = &self.world.bodies[*h];
                b.position().is_finite()
                    && b.linvel().is_finite()
                    && b.linvel().length_squared() < max2
                    && b.angvel().is_finite()
            })
    }

    /// Casts the lidar rays from `origin` against what the scenario's lidar sees
    /// (`[lidar] sees`: obstacles and environment, or everything but the load); writes
    /// the hit distances (or `range`) into `out`.
    pub fn lidar(&self, origin: DVec3, dirs: &[Vector], range: f32, out: &mut Vec<f32>) {
        out.clear();
        let filter = QueryFilter::default().groups(InteractionGroups::new(
            groups::LOAD,
            groups::LIDAR,
            InteractionTestMode::And,
        ));
        let o = v3(origin);
        if self.stepped {
            let qp = self.world.query_pipeline_with_filter(filter);
            for d in dirs {
                let ray = Ray::new(o, *d);
                out.push(qp.cast_ray(&ray, range, true).map_or(range, |(_, t)| t));
            }
            return;
        }
        // Before the first step the broad phase holds nothing: cast against every
        // collider the filter accepts, shape by shape (the same casts the pipeline makes).
        let seen: Vec<&Collider> = self
            .world
            .colliders
            .iter()
            .filter(|(h, c)| filter.test(&self.world.bodies, *h, c))
            .map(|(_, c)| c)
            .collect();
        for d in dirs {
            let ray = Ray::new(o, *d);
            let hit = seen
                .iter()
                .filter_map(|c| c.shape().cast_ray(c.position(), &ray, range, true))
                .fold(range, f32::min);
            out.push(hit);
        }
    }
}

fn spherical(anchor1: Vector, anchor2: Vector, cfg: &SimConfig) -> SphericalJointBuilder {
    let mut j = SphericalJointBuilder::new()
        .local_anchor1(anchor1)
        .local_anchor2(anchor2)
        .contacts_enabled(false);
    if let Some((freq, damping)) = cfg.joint_softness {
        j = j.softness(SpringCoefficients::new(freq, damping));
    }
    j
}
