"""The study's tables as the experimenter exports them (CSV or Parquet): their columns, typed,
and the rows of each, produced participant by participant in enrolment order.

A table's rows come in batches, one per participant, so the writers (`table_streams`) can send
them as they come. Tables the store lists per participant (instructions, demonstrations,
history, evaluations) are read a few participants at a time; the ones it lists for the whole
study in one read (events, surveys, practice attempts, submissions, stages) are read once and
handed out per participant. Every row starts with `study_id, participant_id, condition`, except
the participants table, which is one row per participant.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Awaitable, Callable, Sequence
from dataclasses import dataclass
from functools import partial
from itertools import islice
from typing import Any, Literal, get_args

from interpretrt.gateway.state import GatewayState
from interpretrt.gateway.study_reads import STORE_CONCURRENCY, gather_capped
from interpretrt.store_api import protocol_schemas as p
from interpretrt.store_api import schemas as store

ColumnKind = Literal["int", "float", "bool", "text", "time", "json"]
Row = list[Any]


@dataclass(frozen=True)
class Column:
    name: str
    #: How Parquet types it (CSV writes every kind as text; `json` is compact JSON in one cell).
    kind: ColumnKind


def _columns(spec: str) -> tuple[Column, ...]:
    """Columns from "name:kind name:kind ..." (kind defaults to text)."""
    columns = []
    for item in spec.split():
        name, _, kind = item.partition(":")
        columns.append(Column(name, kind or "text"))  # type: ignore[arg-type]  # kinds of our own specs
    return tuple(columns)


@dataclass(frozen=True)
class ExportSource:
    """What every table is built from: the connections, the study and its participants."""

    state: GatewayState
    study: store.Study
    participants: list[store.Participant]


Batches = AsyncIterator[list[Row]]


@dataclass(frozen=True)
class Table:
    columns: tuple[Column, ...]
    #: The rows, one batch per participant, in enrolment order.
    rows: Callable[[ExportSource], Batches]


_HEAD = "study_id:int participant_id:int condition"


def _head(study: store.Study, participant: store.Participant) -> Row:
    return [study.id, participant.id, participant.condition]


# --- how rows are read ----------------------------------------------------------------------

PerParticipant = Callable[[ExportSource, store.Participant], Awaitable[list[Row]]]


def _per_participant(read: PerParticipant) -> Callable[[ExportSource], Batches]:
    """Rows read per participant, STORE_CONCURRENCY participants at a time (memory holds that
    many participants' rows at most)."""

    async def batches(source: ExportSource) -> Batches:
        people = iter(source.participants)
        while chunk := list(islice(people, STORE_CONCURRENCY)):
            for rows in await gather_capped(partial(read, source, one) for one in chunk):
                yield rows

    return batches


StudyWide = Callable[[GatewayState, int], Awaitable[Sequence[Any]]]
ToRows = Callable[[ExportSource, store.Participant, list[Any]], list[Row]]


def _study_wide(read: StudyWide, to_rows: ToRows) -> Callable[[ExportSource], Batches]:
    """Rows from one study-wide listing, handed out participant by participant."""

    async def batches(source: ExportSource) -> Batches:
        by_participant: dict[int, list[Any]] = {}
        for record in await read(source.state, source.study.id):
            by_participant.setdefault(record.participant_id, []).append(record)
        for participant in source.participants:
            yield to_rows(source, participant, by_participant.get(participant.id, []))

    return batches


# --- participants, instructions, demonstrations, history ------------------------------------


async def _participant_row(source: ExportSource, one: store.Participant) -> list[Row]:
    return [[source.study.id, source.study.name, one.id, one.label, one.join_code, one.condition,
             one.enrolment_index, one.tested_count, one.submitted_policy_id, one.submitted_at,
             one.joined_at, one.created_at, one.stage, one.withdrawn_at]]


async def _instruction_rows(source: ExportSource, one: store.Participant) -> list[Row]:
    if one.condition != "interpret":
        return []
    return [[*_head(source.study, one), i.id, i.position, i.used, i.text, i.created_at,
             i.updated_at] for i in await source.state.store.list_instructions(one.id)]


async def _demonstration_rows(source: ExportSource, one: store.Participant) -> list[Row]:
    # Discarded drives are listed too: the participant no longer sees them, the study keeps them.
    return [[*_head(source.study, one), d.id, d.track_seed, d.start, d.length, d.source, d.used,
             d.discarded, d.interrupted, d.note, d.metrics, d.npz_bytes, d.created_at,
             d.updated_at] for d in await source.state.store.list_demonstrations(one.id)]


async def _history_rows(source: ExportSource, one: store.Participant) -> list[Row]:
    return [[*_head(source.study, one), h.id, trial, h.policy_id,
             h.policy_id == one.submitted_policy_id, h.nominal_eas, h.rollout_id, h.job_id,
             h.created_at]
            for trial, h in enumerate(await source.state.store.history(one.id), start=1)]


# --- evaluations: one row per evaluation run ------------------------------------------------

#: The per-run columns of an evaluation's `results` (the suite's `RESULT_COLUMNS`), typed.
RUN_COLUMNS = _columns(
    "run_index:int suite_condition track_seed:int start_tile:int start_fraction:float "
    "lateral_offset:float heading_offset:float start_speed:float noise noise_seed:int "
    "eas:float tiles:int n_tiles:int progress:float time_s:float completed:bool "
    "off_track_s:float steps:int")
#: Where each run column is in a results row (the suite calls the two first `index`, `condition`).
_RESULT_KEYS = {"run_index": "index", "suite_condition": "condition"}


def run_values(result: dict[str, Any]) -> Row:
    return [result.get(_RESULT_KEYS.get(column.name, column.name)) for column in RUN_COLUMNS]


async def _evaluation_rows(source: ExportSource, one: store.Participant) -> list[Row]:
    state = source.state
    policies = await state.store.list_policies(one.id)
    evaluations = await gather_capped(partial(state.store.list_evaluations, policy.id)
                                      for policy in policies)
    rows: list[Row] = []
    for policy, listed in zip(policies, evaluations, strict=True):
        for evaluation in listed:
            head = [*_head(source.study, one), policy.id, policy.id == one.submitted_policy_id,
                    evaluation.id, evaluation.suite, evaluation.job_id, evaluation.created_at]
            rows.extend([*head, *run_values(result)] for result in evaluation.results)
    return rows


# --- the protocol's tables ------------------------------------------------------------------


async def _events(state: GatewayState, study_id: int) -> list[p.Event]:
    return await state.store.study_events(study_id)


async def _surveys(state: GatewayState, study_id: int) -> list[p.SurveyResponse]:
    return await state.store.study_surveys(study_id)


async def _practice(state: GatewayState, study_id: int) -> list[p.PracticeAttempt]:
    return await state.store.study_practice_attempts(study_id)


async def _submissions(state: GatewayState, study_id: int) -> list[p.SubmissionView]:
    return await state.store.study_submissions(study_id)


def _event_rows(source: ExportSource, one: store.Participant,
                events: list[p.Event]) -> list[Row]:
    return [[*_head(source.study, one), e.id, e.kind, e.detail, e.created_at] for e in events]


#: What a survey's derived scores are, for the `question` column.
SCORE_TEXTS = {"sus_sum": "System Usability Scale, sum of the item scores (0-40)",
               "sus_score": "System Usability Scale score (0-100: the sum times 2.5)"}


def questions_of(study: store.Study) -> dict[tuple[str, str], p.SurveyQuestion]:
    """(form, question id) -> the question, as the study's protocol asks it."""
    protocol = study.protocol
    if protocol is None:
        return {}
    return {**{("background", q.id): q for q in protocol.background_questions},
            **{("post_study", q.id): q for q in protocol.post_study_questions}}


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def _survey_rows(source: ExportSource, one: store.Participant,
                 responses: list[p.SurveyResponse]) -> list[Row]:
    questions = questions_of(source.study)
    rows = []
    for response in responses:
        head = [*_head(source.study, one), response.id, response.form]
        # Unanswered optional questions stay as rows with an empty answer: they were shown.
        for question_id, answer in response.answers.items():
            question = questions.get((response.form, question_id))
            rows.append([*head, "answer", question_id, question.text if question else "",
                         answer, _number(answer), response.created_at])
        rows.extend([*head, "score", name, SCORE_TEXTS.get(name, ""), value, value,
                     response.created_at] for name, value in response.scores.items())
    return rows


def _practice_rows(source: ExportSource, one: store.Participant,
                   attempts: list[p.PracticeAttempt]) -> list[Row]:
    return [[*_head(source.study, one), a.id, number, a.track_seed, a.progress,
             a.average_speed, a.steps, a.passed, a.created_at]
            for number, a in enumerate(attempts, start=1)]


def _submission_rows(source: ExportSource, one: store.Participant,
                     submissions: list[p.SubmissionView]) -> list[Row]:
    rows = []
    for s in submissions:
        total = (s.base_payment + s.bonus if s.base_payment is not None and s.bonus is not None
                 else None)
        rows.append([*_head(source.study, one), s.policy_id, s.history_entry_id, s.trial,
                     s.nominal_eas, s.submitted_at, s.evaluation_job_id, s.bonus_eas, s.bonus,
                     s.base_payment, total, s.evaluated_at, one.withdrawn_at])
    return rows


def stage_visits(events: list[p.Event]) -> list[tuple[p.Event, p.Event | None]]:
    """Each `stage` event with the next one (when the participant left that stage)."""
    stages = [event for event in events if event.kind == "stage"]
    return list(zip(stages, [*stages[1:], None], strict=True))


def _stage_rows(source: ExportSource, one: store.Participant,
                events: list[p.Event]) -> list[Row]:
    rows = []
    for visit, (entered, left) in enumerate(stage_visits(events), start=1):
        seconds = (left.created_at - entered.created_at).total_seconds() if left else None
        detail = entered.detail
        rows.append([*_head(source.study, one), visit, detail.get("to"), detail.get("from"),
                     entered.created_at, left.created_at if left else None, seconds,
                     detail.get("reason")])
    return rows


# --- the tables -----------------------------------------------------------------------------

TableName = Literal["participants", "instructions", "demonstrations", "history", "evaluations",
                    "events", "surveys", "practice_attempts", "submissions", "stages"]

TABLES: dict[str, Table] = {
    "participants": Table(_columns(
        "study_id:int study_name id:int label join_code condition enrolment_index:int "
        "tested_count:int submitted_policy_id:int submitted_at:time joined_at:time "
        "created_at:time stage withdrawn_at:time"), _per_participant(_participant_row)),
    "instructions": Table(_columns(
        f"{_HEAD} id:int position:int used:bool text created_at:time updated_at:time"),
        _per_participant(_instruction_rows)),
    "demonstrations": Table(_columns(
        f"{_HEAD} id:int track_seed:int start:json length:int source used:bool discarded:bool "
        "interrupted:bool note metrics:json npz_bytes:int created_at:time updated_at:time"),
        _per_participant(_demonstration_rows)),
    "history": Table(_columns(
        f"{_HEAD} id:int trial:int policy_id:int submitted:bool nominal_eas:float "
        "rollout_id:int job_id created_at:time"), _per_participant(_history_rows)),
    "evaluations": Table(_columns(
        f"{_HEAD} policy_id:int submitted:bool evaluation_id:int suite job_id "
        "evaluated_at:time") + RUN_COLUMNS, _per_participant(_evaluation_rows)),
    "events": Table(_columns(f"{_HEAD} id:int kind detail:json created_at:time"),
                    _study_wide(_events, _event_rows)),
    "surveys": Table(_columns(
        f"{_HEAD} response_id:int form entry question_id question answer answer_number:float "
        "created_at:time"), _study_wide(_surveys, _survey_rows)),
    "practice_attempts": Table(_columns(
        f"{_HEAD} id:int attempt:int track_seed:int progress:float average_speed:float "
        "steps:int passed:bool created_at:time"), _study_wide(_practice, _practice_rows)),
    "submissions": Table(_columns(
        f"{_HEAD} policy_id:int history_entry_id:int trial:int nominal_eas:float "
        "submitted_at:time evaluation_job_id bonus_eas:float bonus:float base_payment:float "
        "total_payment:float evaluated_at:time withdrawn_at:time"),
        _study_wide(_submissions, _submission_rows)),
    "stages": Table(_columns(
        f"{_HEAD} visit:int stage from_stage entered_at:time left_at:time seconds:float reason"),
        _study_wide(_events, _stage_rows)),
}

if set(TABLES) != set(get_args(TableName)):  # the route's path parameter lists the same tables
    raise RuntimeError("export_tables: TableName and TABLES disagree")
