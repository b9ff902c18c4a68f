//! What grasp learned, as a picture: the records of a timeline file (`grasp learn
//! --timeline`, [`record`], defined in `grasp-domain`), their reader ([`timeline`]),
//! and the self-contained HTML page `grasp view` writes ([`page`]): a timeline of the
//! continuous scene graph's refined states (paper III-B) with the functional episodes,
//! the actions of Algorithm 1 and their zeta windows (III-C), a scrubber over the
//! tracked boxes, the learned domain and problem, and the skill calls of a Phase II
//! run (III-D).
//!
//! The page has no outside reference (script, styles and drawing inline), so it
//! opens from a file with no network.

#[doc(hidden)]
pub mod fuzzing;
pub mod page;
pub mod pddl;
/// The records of a timeline file: `grasp_domain::timeline`, where the learner's
/// recorder and this crate's reader both find them.
pub use grasp_domain::timeline as record;
pub mod timeline;

pub use grasp_domain::results::{RunAction, RunCall, RunResults};
pub use page::{write_page, PageError, PageInput};
pub use timeline::{Timeline, TimelineError};
