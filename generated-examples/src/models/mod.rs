//! The thesis's problems, declared with `ocp!`.

pub mod aerial;
pub mod bump;
pub mod chain;
pub mod gallery;
pub mod grid_robot;
pub mod ground;
pub mod path_following;
pub mod relative;
pub mod squaring;
pub mod unicycle;

pub use aerial::{AerialMpcS1, AerialMpcS2};
pub use grid_robot::{GridRobot, GridRobotRelaxed};
pub use ground::{GroundMhe30, GroundMpcS3};
pub use path_following::{PathFollowing, PathFollowingOnPath};
pub use relative::{RelativeMhe20, RelativeMhe20Robust, RelativeMhe30, RelativeMhe30Robust};
pub use unicycle::{UnicycleQuadratic, UnicycleQuartic};
