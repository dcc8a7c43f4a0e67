//! The synthetic camera of the corridor navigator (thesis ch. 5): a pinhole camera on the body, the
//! corridor's wall edges projected into its image, edge pixels sampled with seeded noise and outliers,
//! guidelines fitted robustly, and the two features the controller regulates — the abscissas of the
//! vanishing point V and of the corridor's middle point Mp on a fixed image row. Pure: the caller
//! passes the pose and the random stream.

pub mod camera;
pub mod edges;
pub mod features;
pub mod line_fit;

pub use camera::{Camera, CameraSettings, Segment2};
pub use edges::{EdgePoint, Guideline};
pub use features::{CorridorFeatures, FeatureError, Frame, SingleGuideline};
pub use line_fit::Line2;
