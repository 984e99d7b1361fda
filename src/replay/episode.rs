//! Recording episodes: what every replay format is written from.
//!
//! An [`Episode`] holds the scene's parts (shape, colour, the body each belongs to) once, and per
//! frame the world pose of every part, the contacts, and per step the reward terms. Frame 0 is
//! the state after reset; frame `k` the state after step `k`.

use rand::{Rng as _, SeedableRng};
use zoo_core::env::EnvBuffers;
use zoo_core::rng::Rng;
use zoo_core::{Algorithm, MultiAgentEnv};
use zoo_envs::bimanual_catch::{BimanualCatch, PartKind};
use zoo_envs::render::{Primitive, Shape};

/// One drawn part of the scene, fixed over an episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// The body it belongs to: a URDF link name, `table`, `stand_K`, or the object's name.
    pub name: String,
    /// What kind of body that is.
    pub kind: PartKind,
    /// Its shape in its local frame.
    pub shape: Shape,
    /// Its colour (sRGB).
    pub color: [u8; 3],
}

/// A part's world pose in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position (m, world frame, z up).
    pub position: [f32; 3],
    /// Orientation, unit quaternion `[x, y, z, w]`.
    pub rotation: [f32; 4],
}

/// Who touches the object in one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Contact {
    /// Fingertips touching the thrown object, per hand (left, right), 0..=4.
    pub tips_on_object: [u8; 2],
    /// Arm links (base to wrist_3) touching anything, per arm (left, right), 0..=7: what the
    /// reward's arm-contact penalty counts.
    pub arm: [u8; 2],
}

impl Contact {
    /// Whether anything of the robots touches in this frame.
    #[must_use]
    pub fn any(&self) -> bool {
        self.tips_on_object.iter().chain(&self.arm).any(|&n| n > 0)
    }
}

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    /// A terminal state (the object dropped or left the workspace).
    Terminated,
    /// The time limit.
    Truncated,
    /// Recording stopped before the episode ended (`--frame K` needs only K + 1 frames).
    Cut,
}

impl End {
    /// `terminated`, `truncated` or `cut`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Terminated => "terminated",
            Self::Truncated => "truncated",
            Self::Cut => "cut",
        }
    }
}

/// One reward term's value at every step.
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    /// The env's info name, e.g. `reward/hand_dist` or `r_catch`.
    pub name: String,
    /// Its value after each step (one per frame after the first).
    pub values: Vec<f32>,
}

/// A recorded episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// The seed it was reset with (also the random policy's seed).
    pub seed: u64,
    /// The thrown object's name.
    pub object: String,
    /// The scene's parts.
    pub parts: Vec<Part>,
    /// Per frame, the pose of every part (`poses[frame][part]`).
    pub poses: Vec<Vec<Pose>>,
    /// Per frame, the contacts.
    pub contacts: Vec<Contact>,
    /// The env's reward terms (info entries with unit `reward`), per step.
    pub terms: Vec<Term>,
    /// Whether the env counted the episode a success (the object held to the time limit).
    pub success: bool,
    /// How it ended.
    pub end: End,
}

impl Episode {
    /// Frames recorded (steps + 1).
    #[must_use]
    pub fn frames(&self) -> usize {
        self.poses.len()
    }

    /// The render primitives of frame `k`.
    ///
    /// # Panics
    /// If `k >= self.frames()`.
    #[must_use]
    pub fn primitives(&self, k: usize) -> Vec<Primitive> {
        self.parts
            .iter()
            .zip(&self.poses[k])
            .map(|(part, pose)| Primitive {
                shape: part.shape,
                position: pose.position,
                rotation: pose.rotation,
                color: part.color,
            })
            .collect()
    }

    /// Frame `k`'s primitives of the parts whose kind `keep` accepts.
    ///
    /// # Panics
    /// If `k >= self.frames()`.
    #[must_use]
    pub fn primitives_where(&self, k: usize, keep: impl Fn(PartKind) -> bool) -> Vec<Primitive> {
        self.primitives(k)
            .into_iter()
            .zip(&self.parts)
            .filter(|(_, p)| keep(p.kind))
            .map(|(q, _)| q)
            .collect()
    }
}

/// Who acts: a loaded run's policy (deterministic actions) or uniform random actions in [-1, 1].
pub enum Actor<'a> {
    /// A trained algorithm's policies.
    Policy(&'a mut dyn Algorithm),
    /// Uniform random actions seeded by the episode's seed.
    Random,
}

/// Plays one episode of `env` from `reset(seed)` to its end (or until `max_frames` frames are
/// recorded) and records it.
pub fn record(
    env: &mut BimanualCatch,
    actor: &mut Actor<'_>,
    seed: u64,
    max_frames: Option<usize>,
) -> Episode {
    let spec = env.spec().clone();
    let (obs_off, act_off) = (spec.obs_offsets(), spec.act_offsets());
    let mut bufs = EnvBuffers::new(&spec);
    let mut actions = vec![0.0; spec.total_act_dim()];
    let mut rng = Rng::seed_from_u64(seed);
    env.reset(Some(seed), bufs.out());
    let scene = env.sim().scene_parts();
    let object = env.objects()[env.object_id()].name.clone();
    let parts: Vec<Part> = scene
        .iter()
        .map(|p| Part {
            name: if p.kind == PartKind::Object {
                object.clone()
            } else {
                p.name.clone()
            },
            kind: p.kind,
            shape: p.primitive.shape,
            color: p.primitive.color,
        })
        .collect();
    let term_slots: Vec<usize> = (0..spec.info.len())
        .filter(|&i| spec.info[i].unit == "reward")
        .collect();
    let success_slot = spec.info.iter().position(|i| i.name == "success");
    let mut episode = Episode {
        seed,
        object,
        parts,
        poses: vec![poses_of(env)],
        contacts: vec![contact_of(env)],
        terms: term_slots
            .iter()
            .map(|&i| Term {
                name: spec.info[i].name.clone(),
                values: Vec::new(),
            })
            .collect(),
        success: false,
        end: End::Cut,
    };
    for _ in 0..spec.max_episode_steps {
        if max_frames.is_some_and(|m| episode.frames() >= m) {
            break;
        }
        for a in 0..spec.num_agents() {
            let acts = &mut actions[act_off[a]..act_off[a + 1]];
            match actor {
                Actor::Policy(p) => p.act(a, &bufs.obs[obs_off[a]..obs_off[a + 1]], true, acts),
                Actor::Random => acts
                    .iter_mut()
                    .for_each(|v| *v = rng.random_range(-1.0..1.0)),
            }
        }
        let done = env.step(&actions, bufs.out());
        episode.poses.push(poses_of(env));
        episode.contacts.push(contact_of(env));
        for (term, &i) in episode.terms.iter_mut().zip(&term_slots) {
            term.values.push(bufs.info[i]);
        }
        if done.any() {
            episode.success = success_slot.is_some_and(|i| bufs.info[i] > 0.5);
            episode.end = if done.terminated {
                End::Terminated
            } else {
                End::Truncated
            };
            break;
        }
    }
    episode
}

/// The world pose of every scene part now, in [`BimanualCatch::sim`]'s part order.
fn poses_of(env: &BimanualCatch) -> Vec<Pose> {
    env.sim()
        .scene_parts()
        .iter()
        .map(|p| Pose {
            position: p.primitive.position,
            rotation: p.primitive.rotation,
        })
        .collect()
}

fn contact_of(env: &BimanualCatch) -> Contact {
    let s = env.scene();
    let narrow = |v: [u32; 2]| v.map(|n| u8::try_from(n).unwrap_or(u8::MAX));
    Contact {
        tips_on_object: narrow(s.tip_object_contacts),
        arm: narrow(s.arm_contacts),
    }
}
