//! Physics helpers on rapier: loading a URDF robot as one reduced-coordinate multibody.
//!
//! - [`urdf`]: reads and validates a URDF (urdf-rs), maps it to a rapier multibody with
//!   `rapier3d-urdf`, and applies what that crate ignores (effort and velocity limits, damping).
//! - [`merge`]: merges links on fixed joints into their parents (fewer multibody links).
//! - [`robot`]: the loaded robot's joints: set and read positions and velocities, actuation,
//!   velocity clamping.

pub mod merge;
pub mod robot;
pub mod urdf;

pub use robot::{ActuatedJoint, Robot};
pub use urdf::{RobotOptions, load_robot};
