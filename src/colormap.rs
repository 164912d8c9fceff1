//! The `magma` colour map (matplotlib's, from `colorous`) and the min-max normalisation the
//! authors' demos use for display: darkest = smallest value.

/// The magma colour of `level` out of 256 (0 = black-purple, 255 = pale yellow).
pub fn magma(level: usize) -> [u8; 3] {
    let c = colorous::MAGMA.eval_rational(level.min(255), 256);
    [c.r, c.g, c.b]
}

/// Maps each value to a magma colour after [`normalize`]. Returns interleaved RGB bytes.
pub fn colorize(values: &[f32]) -> Vec<u8> {
    normalize(values)
        .into_iter()
        .flat_map(|t| magma((t * 255.0).round() as usize))
        .collect()
}

/// Each value in [0, 1] after normalising the range between the values' 1st and 99th
/// percentile (values outside are clipped), so that a few extreme pixels (a network's
/// corners often are) do not wash out a map; a constant map is all 0.
pub fn normalize(values: &[f32]) -> Vec<f32> {
    let mut sorted: Vec<f32> = values.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f32::total_cmp);
    let at = |q: f32| {
        sorted
            .get(((sorted.len().saturating_sub(1)) as f32 * q).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let (lo, hi) = (at(0.01), at(0.99));
    let range = hi - lo;
    values
        .iter()
        .map(|&v| {
            if range > 0.0 && range.is_finite() {
                ((v - lo) / range).clamp(0.0, 1.0)
            } else {
                0.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extremes_map_to_the_ends_of_magma() {
        let rgb = colorize(&[2.0, 5.0, 3.5]);
        assert_eq!(&rgb[0..3], &magma(0));
        assert_eq!(&rgb[3..6], &magma(255));
        assert_eq!(&rgb[6..9], &magma(128));
        // 1 .. 200 and one far outlier, 201 values: the 1st and 99th percentiles are the
        // sorted values at indices round(200 * 0.01) = 2 and round(200 * 0.99) = 198, that
        // is 3 and 199. The outlier clips to the top instead of darkening everything else.
        let mut v: Vec<f32> = (1..=200).map(|i| i as f32).collect();
        v.push(1e6);
        let rgb = colorize(&v);
        assert_eq!(&rgb[200 * 3..], &magma(255), "outlier clipped");
        assert_eq!(&rgb[198 * 3..199 * 3], &magma(255), "199 at the top");
        assert_eq!(
            &rgb[0..3],
            &magma(0),
            "1, below the 1st percentile, clipped"
        );
        assert_eq!(&rgb[2 * 3..3 * 3], &magma(0), "3 at the bottom");
        // (101 - 3) / (199 - 3) = 0.5: the middle of the map.
        assert_eq!(&rgb[100 * 3..101 * 3], &magma(128));
        // magma runs from near-black to pale yellow.
        assert!(magma(0).iter().all(|&c| c < 10) && magma(255)[0] > 250 && magma(255)[2] > 180);
    }

    /// colorous's magma against matplotlib's 256-level table (the one wgdepth shipped
    /// before, sampled): within 1 of 255 on every channel.
    #[test]
    fn colorous_magma_matches_matplotlib_to_one_level() {
        let matplotlib: [(usize, [u8; 3]); 9] = [
            (0, [0, 0, 4]),
            (32, [29, 17, 71]),
            (64, [81, 18, 124]),
            (96, [131, 38, 129]),
            (128, [183, 55, 121]),
            (160, [231, 82, 99]),
            (192, [252, 137, 97]),
            (224, [254, 196, 136]),
            (255, [252, 253, 191]),
        ];
        for (i, want) in matplotlib {
            let got = magma(i);
            for ch in 0..3 {
                assert!(
                    got[ch].abs_diff(want[ch]) <= 1,
                    "level {i}: colorous {got:?} vs matplotlib {want:?}"
                );
            }
        }
    }
}
