"""The analysis input: a study's three tidy tables, as `interpretrt.analysis.load_study_data`
reads them (participants.csv, evaluation_runs.csv, trials.csv; the names and columns are that
package's contract, `analysis.study_data`).

Every measure is the submitted trial's, never a newer agent's: the nominal EAS of the submitted
history entry, the demonstration steps that policy was trained on, the runs of that policy's
evaluation. A missing value is an empty cell.
"""

from __future__ import annotations

import asyncio
import csv
import io
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from functools import partial
from pathlib import Path
from typing import Any

from interpretrt.gateway.state import GatewayState
from interpretrt.gateway.study_reads import gather_capped
from interpretrt.store_api import protocol_schemas as p
from interpretrt.store_api import schemas as store

PARTICIPANTS_FILE = "participants.csv"
RUNS_FILE = "evaluation_runs.csv"
TRIALS_FILE = "trials.csv"

PARTICIPANT_COLUMNS = ("participant_id", "condition", "status", "nominal_eas", "demo_steps",
                       "sus_sum", "perception_seen", "perception_unseen", "completion_minutes",
                       "bonus")
RUN_COLUMNS = ("participant_id", "condition", "suite_condition", "track_seed", "run_index", "eas")
TRIAL_COLUMNS = ("participant_id", "condition", "trial_index", "nominal_eas")
#: The robustness suite's conditions; the bonus drives (condition `bonus`) are not among them.
SUITE_CONDITIONS = ("nominal", "unseen", "edge", "noise_low", "noise_high")


@dataclass(frozen=True)
class TidyTables:
    participants: list[dict[str, Any]]
    evaluation_runs: list[dict[str, Any]]
    trials: list[dict[str, Any]]

    def files(self) -> dict[str, str]:
        """File name -> CSV text."""
        return {PARTICIPANTS_FILE: _csv(PARTICIPANT_COLUMNS, self.participants),
                RUNS_FILE: _csv(RUN_COLUMNS, self.evaluation_runs),
                TRIALS_FILE: _csv(TRIAL_COLUMNS, self.trials)}

    def write(self, directory: Path) -> Path:
        for name, text in self.files().items():
            (directory / name).write_text(text, encoding="utf-8")
        return directory

    def zipped(self) -> bytes:
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            for name, text in self.files().items():
                archive.writestr(name, text)
        return buffer.getvalue()


def _csv(columns: Sequence[str], rows: list[dict[str, Any]]) -> str:
    # No spreadsheet escaping is needed: every cell is a number, an id or one of a few words.
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    writer.writerows({key: "" if row.get(key) is None else row[key] for key in columns}
                     for row in rows)
    return buffer.getvalue()


# --- per participant ------------------------------------------------------------------------


@dataclass(frozen=True)
class _Record:
    """What the tables need of one participant, read from the store."""

    participant: store.Participant
    history: list[store.HistoryEntry]
    #: The submitted policy and the demonstrations it was trained on (None: no submission).
    policy: store.Policy | None
    demonstrations: list[store.Demonstration]
    evaluation: store.Evaluation | None


def status_of(participant: store.Participant) -> str:
    if participant.withdrawn_at is not None:
        return "withdrawn"
    return "complete" if participant.submitted_policy_id is not None else "incomplete"


def _chosen_evaluation(evaluations: list[store.Evaluation],
                       submission: p.SubmissionView | None) -> store.Evaluation | None:
    """The submission's own evaluation (the job started on submit), else the newest one."""
    if submission and submission.evaluation_job_id:
        for evaluation in evaluations:
            if evaluation.job_id == submission.evaluation_job_id:
                return evaluation
    return evaluations[-1] if evaluations else None


async def _record(state: GatewayState, participant: store.Participant,
                  submission: p.SubmissionView | None) -> _Record:
    policy_id = submission.policy_id if submission else participant.submitted_policy_id
    if policy_id is None:
        return _Record(participant, await state.store.history(participant.id), None, [], None)
    history, policy, demonstrations, evaluations = await asyncio.gather(
        state.store.history(participant.id), state.store.get_policy(policy_id),
        state.store.list_demonstrations(participant.id), state.store.list_evaluations(policy_id))
    return _Record(participant, history, policy, demonstrations,
                   _chosen_evaluation(evaluations, submission))


def _minutes(start: datetime | None, end: datetime | None) -> float | None:
    if start is None or end is None or end < start:
        return None
    return round((end - start).total_seconds() / 60.0, 3)


def _completion_minutes(participant: store.Participant, events: list[p.Event],
                        post_study: p.SurveyResponse | None) -> float | None:
    """From joining (or the first stage event) to the `done` stage (or the questionnaire)."""
    stages = [event for event in events if event.kind == "stage"]
    start = participant.joined_at or (stages[0].created_at if stages else None)
    done = next((e.created_at for e in stages if e.detail.get("to") == "done"), None)
    return _minutes(start, done or (post_study.created_at if post_study else None))


def _likert(answers: dict[str, Any], question_id: str) -> int | None:
    value = answers.get(question_id)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return int(value) if float(value).is_integer() else None


def _participant_row(record: _Record, submission: p.SubmissionView | None,
                     events: list[p.Event], surveys: list[p.SurveyResponse]) -> dict[str, Any]:
    one = record.participant
    post = next((s for s in surveys if s.form == "post_study"), None)
    answers = post.answers if post else {}
    nominal = submission.nominal_eas if submission else None
    if nominal is None and record.policy is not None:
        nominal = record.policy.nominal_eas  # a submission named by a policy without a trial
    steps = None
    if record.policy is not None:
        lengths = {d.id: d.length for d in record.demonstrations}
        steps = sum(lengths.get(i, 0) for i in record.policy.demonstration_ids)
    return {"participant_id": one.id, "condition": one.condition, "status": status_of(one),
            "nominal_eas": nominal, "demo_steps": steps,
            "sus_sum": post.scores.get("sus_sum") if post else None,
            "perception_seen": _likert(answers, "perception_seen"),
            "perception_unseen": _likert(answers, "perception_unseen"),
            "completion_minutes": _completion_minutes(one, events, post),
            "bonus": submission.bonus if submission else None}


def _run_rows(record: _Record) -> list[dict[str, Any]]:
    if record.evaluation is None:
        return []
    one = record.participant
    return [{"participant_id": one.id, "condition": one.condition,
             "suite_condition": result.get("condition"), "track_seed": result.get("track_seed"),
             "run_index": result.get("index"), "eas": result.get("eas")}
            for result in record.evaluation.results
            if result.get("condition") in SUITE_CONDITIONS]


def _trial_rows(record: _Record) -> list[dict[str, Any]]:
    one = record.participant
    return [{"participant_id": one.id, "condition": one.condition, "trial_index": index,
             "nominal_eas": entry.nominal_eas}
            for index, entry in enumerate(record.history, start=1)]


async def tidy_tables(state: GatewayState, study: store.Study,
                      participants: list[store.Participant]) -> TidyTables:
    """The three tables of the study, participants in enrolment order."""
    submissions, surveys, events = await asyncio.gather(
        state.store.study_submissions(study.id), state.store.study_surveys(study.id),
        state.store.study_events(study.id))
    submission_of = {s.participant_id: s for s in submissions}
    surveys_of: dict[int, list[p.SurveyResponse]] = {}
    for response in surveys:
        surveys_of.setdefault(response.participant_id, []).append(response)
    events_of: dict[int, list[p.Event]] = {}
    for event in events:
        events_of.setdefault(event.participant_id, []).append(event)
    records = await gather_capped(partial(_record, state, one, submission_of.get(one.id))
                                  for one in participants)
    people, runs, trials = [], [], []
    for record in records:
        pid = record.participant.id
        people.append(_participant_row(record, submission_of.get(pid), events_of.get(pid, []),
                                       surveys_of.get(pid, [])))
        runs.extend(_run_rows(record))
        trials.extend(_trial_rows(record))
    return TidyTables(people, runs, trials)
