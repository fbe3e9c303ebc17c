//! An episode's random streams, each named: adding a draw to one does not move another.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The named random streams of one episode, all derived from its seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EpisodeSeeds {
    episode: u64,
}

/// The streams, in the order of their ChaCha stream numbers (never reorder: append).
#[derive(Clone, Copy, Debug)]
enum Stream {
    Layout,
    Scene,
    Sensor,
    Noise,
    Calibration,
    Perception,
    Liquid,
    Points,
}

impl EpisodeSeeds {
    /// The streams of episode seed `episode`.
    pub fn new(episode: u64) -> Self {
        Self { episode }
    }

    /// The episode's seed.
    pub fn episode(&self) -> u64 {
        self.episode
    }

    fn rng(&self, stream: Stream, k: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.episode);
        rng.set_stream(((stream as u64) << 32) | k);
        rng
    }

    fn seed(&self, stream: Stream, k: u64) -> u64 {
        rand::RngCore::next_u64(&mut self.rng(stream, k))
    }

    /// Where the objects stand.
    pub fn layout(&self) -> ChaCha8Rng {
        self.rng(Stream::Layout, 0)
    }

    /// The scene's appearance: the table's texture, the light, the tints.
    pub fn scene(&self) -> u64 {
        self.seed(Stream::Scene, 0)
    }

    /// The sensor noise of look `k`.
    pub fn sensor(&self, k: u64) -> u64 {
        self.seed(Stream::Sensor, k)
    }

    /// A noisy oracle's noise at look `k`.
    pub fn noise(&self, k: u64) -> ChaCha8Rng {
        self.rng(Stream::Noise, k)
    }

    /// The head camera's calibration error.
    pub fn calibration(&self) -> ChaCha8Rng {
        self.rng(Stream::Calibration, 0)
    }

    /// The estimator's own draws (point samples) at look `k`.
    pub fn perception(&self, k: u64) -> u64 {
        self.seed(Stream::Perception, k)
    }

    /// Where the water spheres start in a cup.
    pub fn liquid(&self) -> u64 {
        self.seed(Stream::Liquid, 0)
    }

    /// The points drawn from look `k`'s depth for a point-cloud observation.
    pub fn points(&self, k: u64) -> ChaCha8Rng {
        self.rng(Stream::Points, k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_repeat() {
        let s = EpisodeSeeds::new(7);
        let all = [
            s.scene(),
            s.sensor(0),
            s.sensor(1),
            s.perception(0),
            s.liquid(),
        ];
        for (i, a) in all.iter().enumerate() {
            assert!(all[i + 1..].iter().all(|b| a != b), "{all:?}");
        }
        assert_eq!(s.sensor(1), EpisodeSeeds::new(7).sensor(1));
        assert_ne!(s.sensor(0), EpisodeSeeds::new(8).sensor(0));
    }
}
