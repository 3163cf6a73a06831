//! Scene geometry: solids built from boxes, extruded footprints and meshes ([`solid`]),
//! their planar facets for the image method ([`facet`]), and one parry3d world that answers
//! occlusion and inside-solid queries by ray casting ([`world`]).

pub mod facet;
pub mod solid;
pub mod world;

pub use facet::{Facet, Reflects, Surface};
pub use solid::Solid;
pub use world::World;
