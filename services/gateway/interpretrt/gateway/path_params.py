"""The id parameters the routes share: record ids and job ids, with their real ranges.

A record id is a 32-bit integer column in the store (PostgreSQL's INTEGER), so a larger number,
zero or a negative one is refused here with a 422 naming the range, instead of travelling to the
store and overflowing there. A job id is checked against what the store's ids can hold by
`is_job_id`: the routes answer anything else with the same 404 as an unknown job, since no job
can have that id.
"""

from __future__ import annotations

import re
from typing import Annotated

from fastapi import Path, Query

from interpretrt.store_api.schemas import JOB_ID_PATTERN, MAX_JOB_ID_CHARS, MAX_ROW_ID

#: A record id in a path (study, participant, instruction, demonstration, policy, rollout).
RecordId = Annotated[int, Path(ge=1, le=MAX_ROW_ID, description="A record id.",
                               examples=[1])]

#: A record id in a query string, left out for "the current one".
OptionalRecordId = Annotated[int | None, Query(ge=1, le=MAX_ROW_ID)]

_JOB_ID = re.compile(JOB_ID_PATTERN)


def is_job_id(text: str) -> bool:
    """Whether `text` could be a job id at all (letters, digits, `_` and `-`, at most 64)."""
    return len(text) <= MAX_JOB_ID_CHARS and _JOB_ID.match(text) is not None
