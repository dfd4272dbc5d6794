use super::*;

/// Every rater rates every clip: value = score + bias (no noise).
fn noiseless(scores: &[f64], biases: &[f64]) -> Vec<Rating> {
    let mut out = Vec::new();
    for (clip, s) in scores.iter().enumerate() {
        for (rater, b) in biases.iter().enumerate() {
            out.push(Rating {
                clip,
                rater,
                value: s + b,
            });
        }
    }
    out
}

#[test]
fn without_debiasing_the_scores_are_the_plain_means() {
    let ratings = [(0, 0, 2.0), (0, 1, 1.0), (1, 0, -2.0), (1, 1, -1.0), (1, 2, 0.0)]
        .map(|(clip, rater, value)| Rating { clip, rater, value });
    let fit = fit(3, 3, &ratings, &[], false);
    assert_eq!(fit.scores, vec![Some(1.5), Some(-1.0), None]);
    assert_eq!(fit.biases, vec![0.0; 3]);
}

#[test]
fn opposite_biases_are_recovered_up_to_the_ridge() {
    let truth: Vec<f64> = (0..20).map(|c| -2.0 + 0.2 * c as f64).collect();
    let fit = fit(20, 3, &noiseless(&truth, &[1.0, 0.0, -1.0]), &[], true);
    // The ridge weighs 3 ratings at zero bias against each rater's 20: b̂ = 20/23 · b.
    for (b, want) in fit.biases.iter().zip([1.0, 0.0, -1.0]) {
        assert!(
            (b - want * 20.0 / 23.0).abs() < 1e-6,
            "bias {b}, want {}",
            want * 20.0 / 23.0
        );
    }
    for (s, t) in fit.scores.iter().zip(&truth) {
        assert!((s.unwrap() - t).abs() < 1e-6, "score {s:?}, truth {t}");
    }
}

#[test]
fn gold_anchors_reveal_a_bias_the_whole_crowd_shares() {
    // Both raters read every clip one point too risky; clips 0..3 are gold with their true value.
    let truth = [0.0, -1.0, 1.0, -2.0, 0.5, 1.5, -0.5, 0.0];
    let ratings = noiseless(&truth, &[1.0, 1.0]);
    let free = fit(8, 2, &ratings, &[], true);
    assert!(
        free.biases.iter().all(|b| b.abs() < 0.3),
        "no anchor: {:?}",
        free.biases
    );
    let anchors: Vec<Option<f64>> = (0..8).map(|c| (c < 4).then_some(truth[c])).collect();
    let anchored = fit(8, 2, &ratings, &anchors, true);
    assert!(
        anchored.biases.iter().all(|b| *b > 0.45),
        "anchored: {:?}",
        anchored.biases
    );
    let error = |f: &RaterFit| -> f64 { (4..8).map(|c| (f.scores[c].unwrap() - truth[c]).abs()).sum() };
    assert!(
        error(&anchored) < 0.6 * error(&free),
        "{} vs {}",
        error(&anchored),
        error(&free)
    );
    assert_eq!(anchored.scores[0], Some(0.0), "an anchor keeps its gold value");
}

#[test]
fn the_debiased_score_corrects_a_clip_a_biased_rater_made_look_risky() {
    // Rater 0 reads clips 1.5 points riskier than raters 1..3; all four rate clips 0..5, and
    // only raters 0 and 1 rate clip 6, whose true score is −0.6.
    let truth = [-2.0, -1.0, -0.5, 0.5, 1.0, -1.5];
    let mut ratings = noiseless(&truth, &[1.5, 0.0, 0.0, 0.0]);
    ratings.push(Rating {
        clip: 6,
        rater: 0,
        value: -0.6 + 1.5,
    });
    ratings.push(Rating {
        clip: 6,
        rater: 1,
        value: -0.6,
    });
    let plain = fit(7, 4, &ratings, &[], false);
    let debiased = fit(7, 4, &ratings, &[], true);
    assert!(
        plain.scores[6].unwrap() > 0.0,
        "the mean says risky: {:?}",
        plain.scores[6]
    );
    assert!(
        debiased.scores[6].unwrap() < 0.0,
        "the debiased score says safe: {:?}",
        debiased.scores[6]
    );
}

#[test]
fn normal_cdf_matches_known_quantiles() {
    assert!((normal_cdf(0.0) - 0.5).abs() < 1e-12);
    assert!((normal_cdf(1.644_853_6) - 0.95).abs() < 1e-7);
    assert!((normal_cdf(-1.959_964) - 0.025).abs() < 1e-7);
    assert!((inverse_normal_cdf(0.975) - 1.959_964).abs() < 1e-6);
}

/// A campaign's fit with noise variance 0.5 and a wide prior at 0.
fn campaign_fit() -> RaterFit {
    RaterFit {
        scores: Vec::new(),
        biases: Vec::new(),
        noise_var: 0.5,
        score_prior: (0.0, 2.25),
    }
}

const RULE: DynamicOverlap = DynamicOverlap {
    min: 3,
    max: 9,
    confidence: 0.95,
};

#[test]
fn three_clear_ratings_settle_a_clip() {
    let s = RULE.settling(&[-2.0, -2.0, -1.0], Some(-5.0 / 3.0), &campaign_fit());
    assert!(s.settled && s.p_above_zero < 0.001 && s.expected_more == 0.0, "{s:?}");
}

#[test]
fn split_ratings_do_not_settle_and_ask_for_more() {
    let s = RULE.settling(&[2.0, -2.0, 1.0], Some(1.0 / 3.0), &campaign_fit());
    assert!(!s.settled, "{s:?}");
    // The posterior N(0.304, 0.394²) puts most of its weight where a clip needs max (9).
    assert!(s.expected_more > 3.0 && s.expected_more <= 6.0, "{s:?}");
}

#[test]
fn a_clear_lean_is_expected_to_need_fewer_ratings_than_a_split() {
    let lean = RULE.settling(&[1.0, 0.0, 1.0], Some(2.0 / 3.0), &campaign_fit());
    let split = RULE.settling(&[2.0, -2.0, 0.0], Some(0.0), &campaign_fit());
    assert!(!lean.settled && !split.settled);
    assert!(lean.expected_more < split.expected_more, "{lean:?} {split:?}");
    assert!(
        lean.expected_more >= 1.0,
        "an open clip needs at least one more: {lean:?}"
    );
}

#[test]
fn nothing_settles_before_min_and_everything_at_max() {
    assert!(!RULE.settling(&[2.0, 2.0], Some(2.0), &campaign_fit()).settled);
    let split = [2.0, -2.0, 2.0, -2.0, 2.0, -2.0, 2.0, -2.0, 0.0];
    assert!(RULE.settling(&split, Some(0.0), &campaign_fit()).settled);
}

#[test]
fn a_label_score_on_the_other_side_or_at_zero_keeps_a_clip_open() {
    let ratings = [-2.0, -2.0, -1.0];
    assert!(!RULE.settling(&ratings, Some(0.1), &campaign_fit()).settled);
    assert!(!RULE.settling(&ratings, Some(0.0), &campaign_fit()).settled);
}

#[test]
fn noisier_campaigns_need_more_ratings() {
    let noisy = RaterFit {
        noise_var: 2.0,
        ..campaign_fit()
    };
    let ratings = [1.0, 1.0, 1.0];
    assert!(RULE.settling(&ratings, Some(1.0), &campaign_fit()).settled);
    assert!(!RULE.settling(&ratings, Some(1.0), &noisy).settled);
}

#[test]
fn settled_alone_agrees_with_the_full_settling() {
    let cases: [(&[f64], Option<f64>); 5] = [
        (&[-2.0, -2.0, -1.0], Some(-5.0 / 3.0)),
        (&[2.0, -2.0, 1.0], Some(1.0 / 3.0)),
        (&[2.0, 2.0], Some(2.0)),
        (&[-2.0, -2.0, -1.0], Some(0.0)),
        (&[1.0, 0.0, 1.0], Some(2.0 / 3.0)),
    ];
    for (ratings, label) in cases {
        let full = RULE.settling(ratings, label, &campaign_fit());
        assert_eq!(
            RULE.settled(ratings, label, &campaign_fit()),
            full.settled,
            "{ratings:?}"
        );
    }
}
