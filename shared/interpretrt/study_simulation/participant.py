"""One simulated participant through the whole protocol, over the REST API and the drive socket:
join, consent, background survey, practice, teaching, submission, questionnaire, bonus, debrief.

The stage the server reports decides what comes next (as the web pages follow it), so a study
that turns the practice off, or has no background questions, is followed as configured. The
questionnaire is answered while the agent is being evaluated, as in the paper ("during that time,
their agent was automatically evaluated"); the participant finishes once the bonus is known.
A failing step ends this participant only: the error says who, at which step, and what the server
said, and the others carry on.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from typing import Any

from interpretrt.study_simulation.client import ApiClient, StepFailed
from interpretrt.study_simulation.driver import LaypersonDriver
from interpretrt.study_simulation.live import drive_live
from interpretrt.study_simulation.profiles import Profile
from interpretrt.study_simulation.questionnaire import background_answers, post_study_answers
from interpretrt.study_simulation.session import Outcome, PhaseDone, Recorder, Session, Timeouts
from interpretrt.study_simulation.teaching import submit, teach

BONUS_POLL_S = 3.0


async def run_participant(profile: Profile, join_code: str, base_url: str, recorder: Recorder,
                          timeouts: Timeouts, phase_done: PhaseDone) -> Outcome:
    """Take part in the study with `join_code`; the outcome holds what happened (and the error
    that stopped it, if one did)."""
    outcome = Outcome(label=profile.label, archetype=profile.archetype)
    anonymous = ApiClient(base_url, who=profile.label, timeout_s=timeouts.request_s)
    try:
        joined = await anonymous.post("join", "/join", {"join_code": join_code})
    except StepFailed as failure:
        outcome.error = str(failure)
        return outcome
    finally:
        await anonymous.aclose()
    outcome.participant_id = int(joined["participant_id"])
    outcome.condition = str(joined["condition"])
    api = ApiClient(base_url, f"{profile.label} (participant {outcome.participant_id}, "
                              f"{outcome.condition})", joined["token"], timeouts.request_s)
    session = Session(profile=profile, api=api, base_url=base_url, token=joined["token"],
                      participant_id=outcome.participant_id, condition=outcome.condition,
                      recorder=recorder, timeouts=timeouts, phase_done=phase_done,
                      outcome=outcome, skill=profile.skill)
    try:
        await _protocol(session)
    except StepFailed as failure:
        outcome.error = str(failure)
    except Exception as error:  # a bug here, not the server: still name who and where
        outcome.error = f"{api.who}: unexpected {type(error).__name__}: {error}"
    finally:
        # a withdrawn participant's token may be gone: then keep the last stage seen
        with contextlib.suppress(StepFailed):
            outcome.stage = (await api.get("reading the stage", "/protocol"))["stage"]
        await api.aclose()
    return outcome


async def _protocol(s: Session) -> None:
    status = await s.api.get("reading the protocol", "/protocol")
    s.outcome.stage = status["stage"]
    if status["stage"] == "consent":
        with s.phase("consent"):
            status = await s.api.post("consent", "/consent",
                                      {"agree": not s.profile.declines})
        s.outcome.stage = status["stage"]
        if s.profile.declines:
            return
    settings: dict[str, Any] = status.get("settings") or {}
    if status["stage"] == "background":
        with s.phase("background"):
            answers = background_answers(s.profile, settings["background_questions"])
            await s.api.post("background survey", "/surveys/background", {"answers": answers})
            status = await s.api.get("background survey: reading the stage", "/protocol")
    if status["stage"] == "practice":
        with s.phase("practice"):
            await practise(s)
    with s.phase("teaching"):
        await teach(s)
    with s.phase("submit"):
        await submit(s)
    status = await s.api.get("after submitting: reading the stage", "/protocol")
    s.outcome.stage = status["stage"]
    if not status["has_protocol"]:
        return  # a teaching-only study ends at the submission: no survey, bonus or debrief
    if status["stage"] == "questionnaire":
        with s.phase("questionnaire"):
            answers = post_study_answers(s.profile, settings["post_study_questions"],
                                         s.experience)
            response = await s.api.post("post-study questionnaire", "/surveys/post_study",
                                        {"answers": answers})
            s.outcome.sus_sum = (response.get("scores") or {}).get("sus_sum")
    with s.phase("bonus"):
        await wait_for_bonus(s)
    with s.phase("finish"):
        status = await s.api.post("finishing after the debrief", "/finish")
        s.outcome.stage = status["stage"]


async def practise(s: Session) -> None:
    """Practice laps on the server's random tracks until its gate moves the participant on."""
    assert s.skill is not None
    skill = s.skill
    gate = await s.api.get("practice: reading the gate", "/practice")
    for attempt in range(1, int(gate["max_attempts"]) + 2):
        if gate["done"]:
            break
        step = f"practice lap {attempt} on track {gate['next_track_seed']}"
        drive = await drive_live(s.base_url, s.token, LaypersonDriver(skill), who=s.who,
                                 step=step, seed=s.next_seed(),
                                 track_seed=int(gate["next_track_seed"]),
                                 stop_at_share=float(gate["pass_progress"]),
                                 timeout_s=s.timeouts.socket_s)
        measured = drive.stopped.get("practice")
        if measured is None:
            raise StepFailed(s.who, step, "the gateway did not measure the lap: "
                             f"{drive.stopped.get('store_error')}")
        s.outcome.practice_attempts += 1
        s.experience.practice_speeds.append(float(measured["last"]["average_speed"]))
        skill = skill.practised()
        if measured["done"]:
            gate = measured
            break
        gate = await s.api.get("practice: reading the gate", "/practice")
    else:
        raise StepFailed(s.who, "practice", f"the gate was not met after {gate['attempts']} "
                         f"attempts (max_attempts {gate['max_attempts']})")
    s.skill = skill
    s.outcome.practice_passed = int(gate["passes_in_row"]) >= int(gate["passes_needed"])


async def wait_for_bonus(s: Session) -> None:
    """Poll the submission until its bonus is known; fail at once if the evaluation failed."""
    deadline = time.monotonic() + s.timeouts.bonus_s
    job_id = s.outcome.evaluation_job_id
    view: dict[str, Any] = {}
    while time.monotonic() < deadline:
        view = await s.api.get("waiting for the bonus", "/submission")
        if view.get("bonus") is not None:
            s.outcome.bonus = float(view["bonus"])
            s.outcome.bonus_eas = view.get("bonus_eas")
            return
        job_id = view.get("evaluation_job_id") or job_id
        if job_id:
            job = await s.api.get("waiting for the bonus: the evaluation job", f"/jobs/{job_id}")
            if job["state"] == "failed":
                raise StepFailed(s.who, "evaluation", f"job {job_id} failed: {job.get('error')}")
        await asyncio.sleep(BONUS_POLL_S)
    raise StepFailed(s.who, "waiting for the bonus", f"no bonus within {s.timeouts.bonus_s:.0f} s "
                     f"of submitting (evaluation job {job_id}, submission {view})")
