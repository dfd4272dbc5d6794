//! The ledger's assignment rules, without a database.

use super::*;

const NOW: i64 = 1_000_000;
const ME: i64 = 7;

/// A campaign of `clips` plain clips (`gold` of them gold, first) with overlap `k` and one annotator.
fn campaign(clips: usize, gold: usize, k: i64) -> CampaignState {
    let clips: Vec<ClipState> = (0..clips)
        .map(|i| ClipState {
            clip_id: format!("c{i}"),
            gold: i < gold,
            done: 0,
            leases: Vec::new(),
            ratings: Vec::new(),
            anchor: None,
            model_risk: None,
        })
        .collect();
    let index = clips.iter().enumerate().map(|(i, c)| (c.clip_id.clone(), i)).collect();
    let mut state = CampaignState {
        campaign: Campaign {
            id: 1,
            name: "t".into(),
            instructions: String::new(),
            overlap: k,
            dynamic_overlap: None,
            model_aware_order: false,
            gold_rate: 0.0,
            gold_pause_below: None,
            label_rule: "gt0".into(),
            lease_seconds: 600,
            model_file: None,
            require_full_play: false,
            quota: None,
            time_limit_minutes: None,
            completion_code: None,
            completion_url: None,
            screened_out_message: None,
            consent_text: None,
            returned_url: None,
            attention_fail_limit: None,
            completion_redirect_seconds: None,
        },
        clips,
        index,
        annotators: HashMap::new(),
        consensus: None,
    };
    state.annotators.insert(
        ME,
        AnnotatorState {
            seed: 42,
            ..AnnotatorState::default()
        },
    );
    state
}

fn lease(state: &mut CampaignState, annotator: i64, clip: usize, seq: i64, expires_at: i64) {
    let assignment = Assignment {
        seq,
        expires_at,
        completed: false,
    };
    state.record_assignment(annotator, clip, assignment);
}

#[test]
fn an_open_lease_is_handed_out_again_unless_the_client_holds_it() {
    let mut state = campaign(4, 0, 3);
    lease(&mut state, ME, 2, 0, NOW + 10);
    assert_eq!(state.choose(ME, NOW, &[]), Choice::Existing(2, NOW + 10));
    assert!(matches!(state.choose(ME, NOW, &["c2"]), Choice::New(c) if c != 2));
}

#[test]
fn two_open_leases_are_the_most_an_annotator_holds() {
    let mut state = campaign(4, 0, 3);
    lease(&mut state, ME, 0, 0, NOW + 10);
    lease(&mut state, ME, 1, 1, NOW + 10);
    assert_eq!(state.choose(ME, NOW, &["c0", "c1"]), Choice::TooManyLeases);
}

#[test]
fn the_first_three_assignments_are_gold_clips() {
    let state = campaign(6, 2, 3);
    assert!(matches!(state.choose(ME, NOW, &[]), Choice::New(c) if c < 2));
}

#[test]
fn open_leases_of_others_count_toward_k_until_they_expire() {
    let mut state = campaign(1, 0, 2);
    lease(&mut state, 1, 0, 0, NOW + 10);
    lease(&mut state, 2, 0, 0, NOW + 10);
    assert_eq!(state.choose(ME, NOW, &[]), Choice::Done, "k reached by open leases");
    assert_eq!(
        state.choose(ME, NOW + 10, &[]),
        Choice::New(0),
        "expired leases free the slot"
    );
}

#[test]
fn a_late_rating_is_refused_once_others_hold_the_free_slots() {
    let mut state = campaign(1, 0, 2);
    lease(&mut state, ME, 0, 0, NOW - 1);
    assert!(state.refuse_late_rating(ME, 0, NOW).is_ok(), "nobody took the slot");
    lease(&mut state, 1, 0, 0, NOW + 10);
    assert!(state.refuse_late_rating(ME, 0, NOW).is_ok(), "one slot is still free");
    lease(&mut state, 2, 0, 0, NOW + 10);
    let err = state.refuse_late_rating(ME, 0, NOW).unwrap_err();
    assert_eq!((err.status.as_u16(), err.code), (409, LEASE_REASSIGNED));
    assert!(
        state.refuse_late_rating(ME, 0, NOW + 10).is_ok(),
        "their leases expired too: the slot is free again"
    );
}

#[test]
fn nothing_beyond_the_quota_is_handed_out() {
    let mut state = campaign(5, 0, 3);
    state.campaign.quota = Some(2);
    lease(&mut state, ME, 0, 0, NOW + 10);
    state.complete(ME, 0, 0);
    lease(&mut state, ME, 1, 1, NOW + 10);
    assert_eq!(
        state.choose(ME, NOW, &[]),
        Choice::Existing(1, NOW + 10),
        "the held one"
    );
    assert_eq!(
        state.choose(ME, NOW, &["c1"]),
        Choice::Done,
        "rated plus held reach the quota"
    );
    state.complete(ME, 1, 0);
    assert_eq!(state.choose(ME, NOW, &[]), Choice::Done);
}

#[test]
fn the_time_limit_counts_from_the_join() {
    let mut state = campaign(1, 0, 1);
    state.campaign.time_limit_minutes = Some(1);
    state.annotators.get_mut(&ME).unwrap().started_at = NOW;
    assert!(!state.time_is_up(ME, NOW + 59_999));
    assert!(state.time_is_up(ME, NOW + 60_000));
}

#[test]
fn the_clip_closest_to_completion_comes_first() {
    let mut state = campaign(5, 0, 3);
    state.clips[3].done = 2;
    state.clips[1].done = 1;
    assert_eq!(state.choose(ME, NOW, &[]), Choice::New(3));
}

#[test]
fn completing_moves_a_lease_to_done() {
    let mut state = campaign(2, 0, 3);
    lease(&mut state, ME, 1, 0, NOW + 10);
    assert!(state.first_plain_rating(ME, "c1"));
    state.complete(ME, 1, 0);
    assert_eq!((state.clips[1].done, state.clips[1].leases.len()), (1, 0));
    assert!(
        !state.first_plain_rating(ME, "c1"),
        "a second blind rating is not a first one"
    );
}

#[test]
fn a_shared_ledger_forgets_a_campaign_whose_version_moved() {
    let mut ledger = Ledger::new(true);
    ledger.campaigns.insert(1, campaign(1, 0, 1));
    ledger.sync(1, 5);
    assert!(ledger.campaigns.is_empty(), "first sight: reloaded");
    ledger.campaigns.insert(1, campaign(1, 0, 1));
    ledger.sync(1, 5);
    assert!(ledger.campaigns.contains_key(&1), "unchanged: kept");
    ledger.committed(1);
    ledger.sync(1, 6);
    assert!(ledger.campaigns.contains_key(&1), "its own commit: kept");
    ledger.sync(1, 8);
    assert!(ledger.campaigns.is_empty(), "another server committed: reloaded");
}

/// A campaign of `clips` plain clips under dynamic overlap 3..`max` (confidence 0.9), with
/// annotators 1..=`annotators`.
fn dynamic(clips: usize, max: usize, annotators: i64) -> CampaignState {
    let mut state = campaign(clips, 0, max as i64);
    state.campaign.dynamic_overlap = Some(scenerisk_core::consensus::DynamicOverlap {
        min: 3,
        max,
        confidence: 0.9,
    });
    for (i, clip) in state.clips.iter_mut().enumerate() {
        clip.clip_id = format!("c{i}");
    }
    for a in 1..=annotators {
        state.annotators.insert(
            a,
            AnnotatorState {
                seed: a * 31,
                ..AnnotatorState::default()
            },
        );
    }
    state
}

/// Annotator `a` takes clip `clip` and rates it `value` at once.
fn rate(state: &mut CampaignState, a: i64, clip: usize, value: i8) {
    let seq = state.annotators[&a].assigned.len() as i64;
    lease(state, a, clip, seq, NOW + 1000);
    state.complete(a, clip, value);
    state.refresh_consensus();
}

#[test]
fn a_clip_whose_first_ratings_agree_is_settled_and_handed_out_no_more() {
    let mut state = dynamic(2, 9, 9);
    for a in 1..=3 {
        rate(&mut state, a, 0, -2);
    }
    assert!(state.settled(0));
    for a in 4..=9 {
        assert_eq!(state.choose(a, NOW, &[]), Choice::New(1), "annotator {a}");
    }
}

#[test]
fn a_split_clip_gets_more_ratings_up_to_max_and_then_none() {
    let mut state = dynamic(1, 5, 8);
    for (a, value) in [(1, 2), (2, -2), (3, 1), (4, -1)] {
        rate(&mut state, a, 0, value);
        assert!(!state.settled(0));
    }
    assert_eq!(state.choose(5, NOW, &[]), Choice::New(0));
    rate(&mut state, 5, 0, 0);
    assert!(state.settled(0), "max reached");
    assert_eq!(state.choose(6, NOW, &[]), Choice::Done);
}

#[test]
fn beyond_min_an_unsettled_clip_has_one_open_lease_at_a_time() {
    let mut state = dynamic(1, 9, 6);
    for (a, value) in [(1, 2), (2, -2), (3, 0)] {
        rate(&mut state, a, 0, value);
    }
    assert_eq!(state.choose(4, NOW, &[]), Choice::New(0));
    lease(&mut state, 4, 0, 0, NOW + 1000);
    assert_eq!(
        state.choose(5, NOW, &[]),
        Choice::Done,
        "annotator 4 holds the one lease"
    );
    assert_eq!(
        state.choose(5, NOW + 1000, &[]),
        Choice::New(0),
        "once it expired, the clip is free"
    );
}

#[test]
fn model_aware_order_hands_out_the_clip_the_model_doubts_most() {
    let mut state = dynamic(4, 9, 40);
    state.campaign.model_aware_order = true;
    for (clip, risk) in state.clips.iter_mut().zip([0.05, 0.9, 0.45, 0.7]) {
        clip.model_risk = Some(risk);
    }
    let firsts: Vec<Choice> = (1..=40).map(|a| state.choose(a, NOW, &[])).collect();
    let doubtful = firsts.iter().filter(|&&c| c == Choice::New(2)).count();
    // Three quarters of the turns are model turns; the rest follow each annotator's random order.
    assert!(
        (26..40).contains(&doubtful),
        "{doubtful} of 40 first clips were the doubtful one"
    );
}

/// One step of a crowd: annotator `who` asks for a clip, or rates what it holds with `value`, or
/// the clock moves on past some leases.
#[derive(Debug, Clone)]
enum Step {
    Next(i64),
    Rate(i64, i8),
    Wait(i64),
}

fn step() -> impl proptest::strategy::Strategy<Value = Step> {
    use proptest::prelude::*;
    prop_oneof![
        (1..=12i64).prop_map(Step::Next),
        (1..=12i64, -2..=2i8).prop_map(|(a, v)| Step::Rate(a, v)),
        (1..=400i64).prop_map(Step::Wait),
    ]
}

proptest::proptest! {
    #![proptest_config(proptest::test_runner::Config { cases: 64, ..Default::default() })]

    /// However a crowd of 12 asks, rates late and lets leases expire, no clip ever has more
    /// than `max` completed ratings plus valid leases, nor more than `max` ratings.
    #[test]
    fn dynamic_overlap_never_exceeds_max(steps in proptest::collection::vec(step(), 1..300)) {
        let mut state = dynamic(6, 5, 12);
        let mut now = NOW;
        for step in steps {
            match step {
                Step::Next(a) => {
                    state.rank_clips(a);
                    state.refresh_consensus();
                    if let Choice::New(clip) = state.choose(a, now, &[]) {
                        let seq = state.annotators[&a].assigned.len() as i64;
                        lease(&mut state, a, clip, seq, now + 500);
                    }
                }
                Step::Rate(a, value) => {
                    let held = state.annotators[&a].assigned.iter().find(|(_, s)| !s.completed).map(|(&c, s)| (c, *s));
                    if let Some((clip, held)) = held
                        && (held.expires_at > now || state.refuse_late_rating(a, clip, now).is_ok())
                    {
                        state.complete(a, clip, value);
                    }
                }
                Step::Wait(ms) => now += ms,
            }
            for clip in &state.clips {
                let valid = clip.leases.iter().filter(|&&(_, e)| e > now).count() as i64;
                proptest::prop_assert!(clip.done + valid <= 5, "{}: {} done + {valid} leases", clip.clip_id, clip.done);
                proptest::prop_assert_eq!(clip.done as usize, clip.ratings.len());
            }
        }
    }
}
