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
        })
        .collect();
    let index = clips.iter().enumerate().map(|(i, c)| (c.clip_id.clone(), i)).collect();
    let mut state = CampaignState {
        campaign: Campaign {
            id: 1,
            name: "t".into(),
            instructions: String::new(),
            overlap: k,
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
    state.complete(ME, 0);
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
    state.complete(ME, 1);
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
    state.complete(ME, 1);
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
