//! Exact one-dimensional k-means: the clustering of minimum within-cluster sum of squares.
//!
//! Lloyd's algorithm, even with restarts, settles in local optima on skewed data such as
//! acceleration peaks. In one dimension the optimum is found exactly by dynamic programming
//! over the sorted values (the method of Ckmeans.1d.dp, Wang and Song 2011): an optimal
//! cluster is a run of consecutive sorted values, and
//!
//! ```text
//! D[m][i] = min over j ≤ i of D[m−1][j−1] + SSE(x_j .. x_i)
//! ```
//!
//! is the least SSE of the first i values in m clusters. The best split j is non-decreasing
//! in i, so each row is filled by divide and conquer in O(n log n); with prefix sums every
//! SSE costs O(1). In all O(k n log n) time and O(k n) memory.

/// Why no clustering could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KMeansError {
    /// k is 0.
    #[error("k must be at least 1")]
    ZeroClusters,
    /// Fewer distinct values than clusters.
    #[error("{k} clusters need at least {k} distinct values; there are {distinct} (of {n})")]
    TooFewDistinct {
        /// Clusters asked for.
        k: usize,
        /// Distinct values given.
        distinct: usize,
        /// Values given.
        n: usize,
    },
    /// A value that is NaN or infinite.
    #[error("value {index} is {value}, not a finite number")]
    NotFinite {
        /// Position of the value in the input.
        index: usize,
        /// The value.
        value: f64,
    },
}

/// An optimal clustering, clusters in increasing order of their centre.
#[derive(Debug, Clone, PartialEq)]
pub struct Clustering {
    /// Cluster centres (means), increasing.
    pub centers: Vec<f64>,
    /// Values per cluster.
    pub sizes: Vec<usize>,
    /// Within-cluster sum of squares of each cluster.
    pub sse: Vec<f64>,
    /// Largest value of each cluster: cluster c holds the values in (upper[c−1], upper[c]].
    pub upper: Vec<f64>,
}

impl Clustering {
    /// The total within-cluster sum of squares.
    pub fn total_sse(&self) -> f64 {
        self.sse.iter().sum()
    }

    /// The share of the values in each cluster.
    pub fn shares(&self) -> Vec<f64> {
        let n: usize = self.sizes.iter().sum();
        self.sizes.iter().map(|s| *s as f64 / n as f64).collect()
    }
}

/// Prefix sums of the sorted values, for O(1) cluster costs.
struct Prefix {
    sum: Vec<f64>,
    sq: Vec<f64>,
}

impl Prefix {
    fn new(sorted: &[f64]) -> Prefix {
        // Centre on the median first: sums of squares of large, close values lose precision.
        let shift = sorted[sorted.len() / 2];
        let mut sum = vec![0.0; sorted.len() + 1];
        let mut sq = vec![0.0; sorted.len() + 1];
        for (i, x) in sorted.iter().enumerate() {
            let d = x - shift;
            sum[i + 1] = sum[i] + d;
            sq[i + 1] = sq[i] + d * d;
        }
        Prefix { sum, sq }
    }

    /// SSE of the sorted values j..=i (0-based, inclusive).
    fn sse(&self, j: usize, i: usize) -> f64 {
        let n = (i + 1 - j) as f64;
        let s = self.sum[i + 1] - self.sum[j];
        let q = self.sq[i + 1] - self.sq[j];
        (q - s * s / n).max(0.0)
    }
}

/// The optimal clustering of `values` into `k` clusters.
pub fn kmeans_1d(values: &[f64], k: usize) -> Result<Clustering, KMeansError> {
    if k == 0 {
        return Err(KMeansError::ZeroClusters);
    }
    if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(KMeansError::NotFinite { index, value });
    }
    let mut x = values.to_vec();
    x.sort_by(f64::total_cmp);
    let distinct = 1 + x.windows(2).filter(|w| w[1] > w[0]).count();
    if x.is_empty() || distinct < k {
        return Err(KMeansError::TooFewDistinct {
            k,
            distinct: if x.is_empty() { 0 } else { distinct },
            n: x.len(),
        });
    }
    let n = x.len();
    let prefix = Prefix::new(&x);
    // cost[m][i]: least SSE of x[0..=i] in m+1 clusters; split[m][i]: start of the last one.
    let mut cost = vec![vec![f64::INFINITY; n]; k];
    let mut split = vec![vec![0usize; n]; k];
    for (i, c) in cost[0].iter_mut().enumerate() {
        *c = prefix.sse(0, i);
    }
    for m in 1..k {
        let (done, rest) = cost.split_at_mut(m);
        fill_row(
            &prefix,
            &done[m - 1],
            &mut rest[0],
            &mut split[m],
            m,
            m,
            n - 1,
            m,
            n - 1,
        );
    }
    // Walk the splits back from the last value.
    let mut bounds = Vec::with_capacity(k);
    let mut end = n - 1;
    for m in (0..k).rev() {
        let start = if m == 0 { 0 } else { split[m][end] };
        bounds.push((start, end));
        end = start.saturating_sub(1);
    }
    bounds.reverse();
    let mut clustering = Clustering {
        centers: Vec::with_capacity(k),
        sizes: Vec::with_capacity(k),
        sse: Vec::with_capacity(k),
        upper: Vec::with_capacity(k),
    };
    for (start, end) in bounds {
        let size = end + 1 - start;
        clustering.sizes.push(size);
        clustering
            .centers
            .push(x[start..=end].iter().sum::<f64>() / size as f64);
        clustering.sse.push(prefix.sse(start, end));
        clustering.upper.push(x[end]);
    }
    Ok(clustering)
}

/// Fills `row[lo..=hi]` (m+1 clusters) from `prev` (m clusters), knowing the best start of the
/// last cluster lies in `opt_lo..=opt_hi`: divide and conquer on the monotone split.
#[allow(clippy::too_many_arguments)]
fn fill_row(
    prefix: &Prefix,
    prev: &[f64],
    row: &mut [f64],
    split: &mut [usize],
    m: usize,
    lo: usize,
    hi: usize,
    opt_lo: usize,
    opt_hi: usize,
) {
    if lo > hi {
        return;
    }
    let mid = (lo + hi) / 2;
    let mut best = (f64::INFINITY, opt_lo.max(m));
    // The last cluster starts at j ≥ m (each earlier cluster needs a value) and j ≤ mid.
    for j in opt_lo.max(m)..=opt_hi.min(mid) {
        let c = prev[j - 1] + prefix.sse(j, mid);
        if c < best.0 {
            best = (c, j);
        }
    }
    row[mid] = best.0;
    split[mid] = best.1;
    if mid > lo {
        fill_row(prefix, prev, row, split, m, lo, mid - 1, opt_lo, best.1);
    }
    fill_row(prefix, prev, row, split, m, mid + 1, hi, best.1, opt_hi);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The least SSE over every assignment of the values to k non-empty labels: no
    /// assumption about contiguity or ordering.
    fn brute_force(values: &[f64], k: usize) -> f64 {
        let n = values.len();
        let mut best = f64::INFINITY;
        let mut labels = vec![0usize; n];
        loop {
            let mut sums = vec![(0.0, 0.0, 0usize); k];
            for (x, l) in values.iter().zip(&labels) {
                sums[*l].0 += x;
                sums[*l].1 += x * x;
                sums[*l].2 += 1;
            }
            if sums.iter().all(|s| s.2 > 0) {
                let sse: f64 = sums.iter().map(|(s, q, c)| q - s * s / *c as f64).sum();
                best = best.min(sse);
            }
            // Next assignment, as a base-k counter.
            let mut i = 0;
            loop {
                if i == n {
                    return best;
                }
                labels[i] += 1;
                if labels[i] < k {
                    break;
                }
                labels[i] = 0;
                i += 1;
            }
        }
    }

    proptest! {
        #[test]
        fn the_dynamic_programme_finds_the_brute_force_optimum(
            values in prop::collection::vec(prop_oneof![3.0f64..10.0, 3.0f64..90.0], 1..9),
            k in 1usize..4,
        ) {
            let distinct = {
                let mut v = values.clone();
                v.sort_by(f64::total_cmp);
                v.dedup();
                v.len()
            };
            match kmeans_1d(&values, k) {
                Ok(c) => {
                    let optimum = brute_force(&values, k);
                    prop_assert!((c.total_sse() - optimum).abs() <= 1e-9 * (1.0 + optimum),
                        "dp {} brute {}", c.total_sse(), optimum);
                    prop_assert_eq!(c.sizes.iter().sum::<usize>(), values.len());
                    prop_assert!(c.centers.windows(2).all(|w| w[0] < w[1]));
                }
                Err(e) => prop_assert!(distinct < k, "{}", e),
            }
        }
    }

    #[test]
    fn a_local_optimum_of_lloyd_is_not_returned() {
        // Lloyd's from the k-means++-like start {1, 2, 100} stays at {1}, {2, 3}, {100, 101,
        // 102, 150}; the optimum splits the high group.
        let values = [1.0, 2.0, 3.0, 100.0, 101.0, 102.0, 150.0];
        let c = kmeans_1d(&values, 3).unwrap();
        assert_eq!(c.sizes, vec![3, 3, 1]);
        assert_eq!(c.centers, vec![2.0, 101.0, 150.0]);
    }

    #[test]
    fn errors_name_the_problem() {
        assert_eq!(kmeans_1d(&[1.0], 0), Err(KMeansError::ZeroClusters));
        assert_eq!(
            kmeans_1d(&[4.0, 4.0, 5.0], 3),
            Err(KMeansError::TooFewDistinct {
                k: 3,
                distinct: 2,
                n: 3
            })
        );
        assert!(matches!(
            kmeans_1d(&[4.0, f64::NAN], 1),
            Err(KMeansError::NotFinite { index: 1, .. })
        ));
        assert!(matches!(
            kmeans_1d(&[], 1),
            Err(KMeansError::TooFewDistinct { n: 0, .. })
        ));
    }
}
