//! The true landmark map of a simulated world.

use nalgebra::Vector2;

/// True landmark positions, each with its id.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    pub landmarks: Vec<(u32, Vector2<f64>)>,
}

impl World {
    pub fn position(&self, id: u32) -> Option<Vector2<f64>> {
        self.landmarks
            .iter()
            .find(|(i, _)| *i == id)
            .map(|(_, p)| *p)
    }
}
