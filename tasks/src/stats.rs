//! Success rates with intervals a reviewer accepts. Episodes that share a test instance are
//! not independent: beside the Wilson interval (episodes independent), each rate carries a
//! Wilson interval over the effective number of episodes, the count divided by the design
//! effect that the spread between instances shows (Kish): the cluster-robust variance of the
//! pooled rate over its binomial variance, at least 1.

/// The median of `values` (the upper of the two middle values for an even count); `None`
/// for none.
pub(crate) fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    (!values.is_empty()).then(|| values[values.len() / 2])
}

/// Successes out of attempts with 95 % intervals.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rate {
    /// Successes.
    pub successes: usize,
    /// Attempts.
    pub attempts: usize,
    /// `successes / attempts` (0 without attempts).
    pub rate: f64,
    /// 95 % Wilson score interval `[low, high]`, taking the episodes as independent.
    pub ci95: [f64; 2],
    /// Instances the attempts were made on.
    #[serde(default)]
    pub instances: usize,
    /// The design effect of sharing instances: the cluster-robust variance of the rate over
    /// its binomial variance, at least 1 (1 below two instances).
    #[serde(default)]
    pub design_effect: f64,
    /// 95 % Wilson interval over `attempts / design_effect` episodes; `None` below two
    /// instances, where the spread between instances cannot be estimated.
    #[serde(default)]
    pub ci95_instances: Option<[f64; 2]>,
}

impl Rate {
    /// `successes` of `attempts` episodes taken as independent (one instance).
    pub fn new(successes: usize, attempts: usize) -> Self {
        Self::over_instances(&[(successes, attempts)])
    }

    /// The pooled rate of `(successes, attempts)` per instance, with both intervals.
    pub fn over_instances(per_instance: &[(usize, usize)]) -> Self {
        let groups: Vec<(usize, usize)> = per_instance
            .iter()
            .copied()
            .filter(|&(_, n)| n > 0)
            .collect();
        let successes: usize = groups.iter().map(|g| g.0).sum();
        let attempts: usize = groups.iter().map(|g| g.1).sum();
        let rate = successes as f64 / attempts.max(1) as f64;
        let design_effect = design_effect(&groups, rate);
        let n = attempts as f64;
        Self {
            successes,
            attempts,
            rate,
            ci95: wilson(rate, n),
            instances: groups.len(),
            design_effect,
            ci95_instances: (groups.len() >= 2).then(|| wilson(rate, n / design_effect)),
        }
    }
}

/// The 95 % Wilson score interval of a rate `p` over `n` episodes.
fn wilson(p: f64, n: f64) -> [f64; 2] {
    let n = n.max(1e-9);
    let z = 1.96f64;
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / (1.0 + z * z / n);
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// Kish's design effect of `groups` (`(successes, attempts)` per instance, each with
/// attempts) pooled at `rate`: the cluster-robust (ratio estimator) variance
/// `k/(k−1) · Σ (s_i − p·n_i)² / N²` over the binomial `p(1−p)/N`, at least 1.
fn design_effect(groups: &[(usize, usize)], rate: f64) -> f64 {
    let k = groups.len() as f64;
    let total: f64 = groups.iter().map(|g| g.1 as f64).sum();
    let binomial = rate * (1.0 - rate) / total.max(1.0);
    if groups.len() < 2 || binomial <= 0.0 {
        return 1.0;
    }
    let spread: f64 = groups
        .iter()
        .map(|&(s, n)| (s as f64 - rate * n as f64).powi(2))
        .sum();
    let clustered = k / (k - 1.0) * spread / (total * total);
    (clustered / binomial).max(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_a_worked_value() {
        // 18 of 20: the Wilson interval is [0.699, 0.972].
        let r = Rate::new(18, 20);
        assert!((r.ci95[0] - 0.699).abs() < 1e-3 && (r.ci95[1] - 0.972).abs() < 1e-3);
        assert_eq!(r.ci95_instances, None);
    }

    #[test]
    fn instances_that_differ_widen_the_interval() {
        // The same 30 of 40 episodes: alike across four instances, or all failures on one.
        let alike = Rate::over_instances(&[(8, 10), (7, 10), (8, 10), (7, 10)]);
        let apart = Rate::over_instances(&[(10, 10), (10, 10), (10, 10), (0, 10)]);
        assert_eq!((alike.successes, apart.successes), (30, 30));
        assert_eq!(alike.ci95, apart.ci95);
        let width = |r: &Rate| r.ci95_instances.map(|[a, b]| b - a).unwrap_or(0.0);
        assert!(width(&apart) > 2.0 * width(&alike), "{alike:?} {apart:?}");
        assert!(width(&apart) > apart.ci95[1] - apart.ci95[0]);
        let [low, high] = apart.ci95_instances.unwrap_or([1.0, 0.0]);
        assert!(low <= apart.rate && apart.rate <= high);
        // Alike instances do not narrow the interval below the independent one.
        assert!(alike.design_effect >= 1.0);
        // Every episode a success: no spread to see, the Wilson interval.
        let all = Rate::over_instances(&[(10, 10), (10, 10)]);
        assert_eq!(all.ci95_instances, Some(all.ci95));
        assert!(all.ci95[0] < 0.9);
    }
}
