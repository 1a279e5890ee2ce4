"""The study protocol through a real store process on each backend: stages in order, each with
its event; typed survey answers and SUS scores; the practice gate; a final submission of a
chosen trial that closes teaching; the bonus; withdrawal marks, never deletes."""

from __future__ import annotations

import uuid
from typing import Any

import pytest

from interpretrt.store_api.client import StoreClient
from interpretrt.store_api.errors import Conflict, InvalidInput, NotFound
from interpretrt.store_api.protocol_schemas import BonusSettings, ProtocolSettings
from tests.store import payloads

SUS_ALL_THREES = {f"sus_{n}": 3 for n in range(1, 11)}
BACKGROUND = {"age": 31, "gender": "woman", "ai_experience": "minimal or none",
              "driving_games": "rarely"}


def _study(client: StoreClient, **protocol: Any) -> int:
    return client.create_study(f"protocol-{uuid.uuid4().hex[:8]}", min_tests=2,
                               protocol=protocol).id


def _trained(client: StoreClient, participant_id: int, trials: int, tests: int) -> list[int]:
    """`trials` history entries (nominal 40, 41, ...) and `tests` test drives of the last."""
    entries = []
    for trial in range(trials):
        policy = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
        rollout = client.create_rollout(policy.id, {"purpose": "train_and_test",
                                                    "track_seed": 1, "eas": 40.0 + trial})
        entries.append(client.add_history(participant_id, policy.id, nominal_eas=40.0 + trial,
                                          rollout_id=rollout.id).id)
    for _ in range(tests):
        client.create_rollout(policy.id, {"purpose": "test", "track_seed": 1, "eas": 30.0})
    return entries


def test_a_participant_goes_through_every_stage_in_order(client: StoreClient) -> None:
    study_id = _study(client, practice={"passes_in_row": 2, "max_attempts": 5})
    person = client.create_participant(study_id, condition="interpret")
    client.join(person.join_code)
    assert client.protocol(person.id).stage == "consent"
    with pytest.raises(Conflict, match="consent") as early:
        client.add_instruction(person.id, "slow down before turns")
    assert early.value.code == "wrong_stage"
    assert client.consent(person.id, agree=True).stage == "background"
    client.answer_survey(person.id, "background", BACKGROUND)
    status = client.protocol(person.id)
    assert status.stage == "practice" and status.practice and not status.practice.done
    # Pass, fail, pass, pass: the gate wants two in a row.
    for progress, speed in ((0.95, 50.0), (0.5, 50.0), (0.92, 43.0)):
        gate = client.add_practice_attempt(person.id, track_seed=1001, progress=progress,
                                           average_speed=speed, steps=900)
        assert not gate.done
    assert client.protocol(person.id).stage == "practice"
    gate = client.add_practice_attempt(person.id, track_seed=1002, progress=0.9,
                                       average_speed=42.0, steps=900)
    assert gate.done and gate.passes_in_row == 2 and gate.attempts == 4
    assert client.protocol(person.id).stage == "teaching"
    client.add_instruction(person.id, "slow down before turns")
    entries = _trained(client, person.id, trials=3, tests=2)
    # Submit the second trial, not the newest: it names the trial and ends teaching.
    client.submit(person.id, history_entry_id=entries[1])
    submission = client.get_submission(person.id)
    assert (submission.trial, submission.nominal_eas) == (2, 41.0)
    status = client.protocol(person.id)
    assert status.stage == "questionnaire"
    for write in (lambda: client.add_instruction(person.id, "go faster"),
                  lambda: client.add_demonstration(person.id, payloads.demonstration().to_npz()),
                  lambda: client.create_job("train_and_test", participant_id=person.id),
                  lambda: client.create_rollout(submission.policy_id,
                                                {"purpose": "test", "track_seed": 1})):
        with pytest.raises(Conflict) as refused:
            write()
        assert refused.value.code == "teaching_closed", refused.value.message
    # The same submission again is a no-op; another trial is refused.
    client.submit(person.id, history_entry_id=entries[1])
    with pytest.raises(Conflict, match="final"):
        client.submit(person.id, history_entry_id=entries[2])
    survey = client.answer_survey(person.id, "post_study", {
        **SUS_ALL_THREES, "perception_seen": 6, "perception_unseen": 4, "feedback": ""})
    # All threes: odd items give 2, even items 2 -> 20 of 40, 50 of 100.
    assert survey.scores == {"sus_sum": 20.0, "sus_score": 50.0}
    assert client.protocol(person.id).stage == "debrief"
    assert client.finish(person.id).stage == "done"
    status = client.protocol(person.id)
    assert [visit.stage for visit in status.stages] == [
        "consent", "background", "practice", "teaching", "questionnaire", "debrief", "done"]
    times = [visit.entered_at for visit in status.stages]
    assert times == sorted(times)
    kinds = [event.kind for event in client.list_events(person.id)]
    for kind in ("joined", "consent", "survey", "practice_attempt", "instruction_added",
                 "test", "submit"):
        assert kind in kinds, kind


def test_answers_are_typed_and_refusals_name_the_question(client: StoreClient) -> None:
    person = client.create_participant(_study(client), condition="baseline")
    client.consent(person.id, agree=True)
    cases = [({**BACKGROUND, "age": "old"}, "age"), ({**BACKGROUND, "age": 12}, "age"),
             ({**BACKGROUND, "gender": "robot"}, "gender"),
             ({k: v for k, v in BACKGROUND.items() if k != "gender"}, "gender"),
             ({**BACKGROUND, "shoe_size": 42}, "shoe_size")]
    for answers, field in cases:
        with pytest.raises(InvalidInput) as refused:
            client.answer_survey(person.id, "background", answers)
        assert refused.value.details == {"field": field}, refused.value.message
    assert client.list_surveys(person.id) == []
    assert client.protocol(person.id).stage == "background"
    stored = client.answer_survey(person.id, "background", {**BACKGROUND, "age": "31"})
    assert stored.answers["age"] == 31
    with pytest.raises(Conflict, match="already answered"):
        client.answer_survey(person.id, "background", BACKGROUND)


def test_twenty_attempts_move_on_without_a_pass(client: StoreClient) -> None:
    person = client.create_participant(_study(client, background_questions=[]))
    assert client.consent(person.id, agree=True).stage == "practice"  # no survey to answer
    for attempt in range(20):
        gate = client.add_practice_attempt(person.id, track_seed=1001, progress=0.3,
                                           average_speed=20.0, steps=400)
        assert gate.done == (attempt == 19)
    assert client.protocol(person.id).stage == "teaching"
    with pytest.raises(Conflict):
        client.add_practice_attempt(person.id, track_seed=1001, progress=1.0,
                                    average_speed=60.0, steps=900)


def test_practice_can_be_turned_off(client: StoreClient) -> None:
    person = client.create_participant(_study(client, practice={"required": False}))
    client.consent(person.id, agree=True)
    client.answer_survey(person.id, "background", BACKGROUND)
    assert client.protocol(person.id).stage == "teaching"


def test_declining_consent_or_withdrawing_marks_the_data(client: StoreClient) -> None:
    study_id = _study(client)
    declined = client.create_participant(study_id)
    status = client.consent(declined.id, agree=False)
    assert status.stage == "withdrawn" and status.withdrawn_at is not None
    later = client.create_participant(study_id, condition="baseline")
    client.consent(later.id, agree=True)
    client.withdraw(later.id, reason="had to leave")
    participant = client.get_participant(later.id)
    assert participant.stage == "withdrawn" and participant.withdrawn_at is not None
    assert client.protocol(later.id).stages[-1].stage == "withdrawn"
    with pytest.raises(Conflict):
        client.consent(later.id, agree=True)


def test_the_bonus_follows_the_study_rule(client: StoreClient) -> None:
    rule = BonusSettings(maximum=5.0, speed_for_zero=20.0, speed_for_maximum=70.0)
    assert [rule.amount(speed) for speed in (10.0, 20.0, 45.0, 70.0, 90.0)] == [
        0.0, 0.0, 2.5, 5.0, 5.0]
    study_id = _study(client, practice={"required": False}, background_questions=[])
    person = client.create_participant(study_id, condition="baseline")
    client.consent(person.id, agree=True)
    with pytest.raises(NotFound):
        client.set_submission_evaluation(person.id, 45.0)
    _trained(client, person.id, trials=1, tests=2)
    client.submit(person.id)
    with pytest.raises(InvalidInput, match="no job"):
        client.set_submission_evaluation(person.id, 45.0, job_id="no-such-job")
    evaluated = client.set_submission_evaluation(person.id, 45.0, job_id=None)
    assert (evaluated.bonus_eas, evaluated.bonus, evaluated.base_payment) == (45.0, 2.5, 15.0)
    again = client.set_submission_evaluation(person.id, 60.0)  # the first evaluation stands
    assert again.bonus == 2.5
    assert [row.bonus for row in client.study_submissions(study_id)] == [2.5]


def test_a_study_without_protocol_teaches_at_once_and_submitting_ends_it(
        client: StoreClient) -> None:
    study = client.create_study(f"no-protocol-{uuid.uuid4().hex[:8]}", min_tests=0)
    assert study.protocol is None
    person = client.create_participant(study.id, condition="interpret")
    assert client.protocol(person.id).stage == "teaching"
    with pytest.raises(Conflict, match="without a protocol"):
        client.consent(person.id, agree=True)
    with pytest.raises(Conflict, match="no trained agent"):
        client.submit(person.id)
    _trained(client, person.id, trials=2, tests=0)
    client.submit(person.id)
    assert client.get_submission(person.id).trial == 2
    assert client.protocol(person.id).stage == "done"
    with pytest.raises(Conflict) as refused:
        client.add_instruction(person.id, "go faster")
    assert refused.value.code == "teaching_closed"


def test_protocol_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="unique"):
        ProtocolSettings.model_validate({"background_questions": [
            {"id": "age", "text": "Age?", "kind": "number"},
            {"id": "age", "text": "Age again?", "kind": "number"}]})
    with pytest.raises(ValueError, match="two options"):
        ProtocolSettings.model_validate({"background_questions": [
            {"id": "pick", "text": "Pick", "kind": "choice", "options": ["only"]}]})
    with pytest.raises(ValueError, match="above"):
        ProtocolSettings.model_validate({"bonus": {"speed_for_zero": 50,
                                                   "speed_for_maximum": 40}})
    defaults = ProtocolSettings()
    assert [q.id for q in defaults.post_study_questions][:10] == list(SUS_ALL_THREES)
    assert defaults.practice.pass_speed == 42.0 and defaults.practice.max_attempts == 20
