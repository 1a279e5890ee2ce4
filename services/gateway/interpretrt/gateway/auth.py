"""Who is calling: the experimenter (the deployment's API key) or one participant (a bearer token).

Both travel as `Authorization: Bearer <secret>` (the experimenter may also send `X-API-Key`).
A missing or unknown secret is 401; a valid secret of the wrong role is 403. A participant's token
is checked by the store, which keeps only its hash; the gateway never stores tokens.

WebSocket clients (browsers cannot set headers on a WebSocket) may send the token as the
`token` query parameter of `/api/v1/drive`.

The routes declare both schemes through FastAPI's security classes, so OpenAPI lists them (the
docs page gets its "Authorize" button and generated clients know what to send); the classes
only read the headers (`auto_error=False`): the checks and their sentences are this module's.
A 401 carries `WWW-Authenticate: Bearer` as RFC 9110 asks.
"""

from __future__ import annotations

import hmac
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import APIKeyHeader, HTTPAuthorizationCredentials, HTTPBearer

from interpretrt.gateway.errors import ApiError
from interpretrt.gateway.state import GatewayState, get_state
from interpretrt.input_rules import plain_text_problem
from interpretrt.store_api.errors import InvalidInput, NotFound, Unauthorized
from interpretrt.store_api.schemas import MAX_TOKEN_CHARS
from interpretrt.store_api.schemas import Participant as StoreParticipant

_BEARER = "bearer "

#: The OpenAPI declarations: a bearer token (participants and the experimenter), or the
#: experimenter key in `X-API-Key`.
bearer_scheme = HTTPBearer(auto_error=False, scheme_name="bearer",
                           description="A participant token (POST /api/v1/join), or the "
                                       "experimenter key.")
api_key_scheme = APIKeyHeader(name="X-API-Key", auto_error=False, scheme_name="experimenterKey",
                              description="The experimenter key "
                                          "(INTERPRET_GATEWAY_EXPERIMENTER_KEY).")
BearerCredentials = Annotated[HTTPAuthorizationCredentials | None, Depends(bearer_scheme)]
ApiKeyHeaderValue = Annotated[str | None, Depends(api_key_scheme)]


@dataclass(frozen=True, slots=True)
class Experimenter:
    """The deployment's experimenter (one key per deployment)."""

    name: str = "experimenter"


def _secret_from_headers(request: Request) -> str | None:
    header = request.headers.get("authorization", "")
    if header[: len(_BEARER)].lower() == _BEARER:
        return header[len(_BEARER):].strip() or None
    return request.headers.get("x-api-key") or None


def _unauthorized(message: str) -> ApiError:
    return ApiError(401, "unauthorized", message,
                    headers={"WWW-Authenticate": 'Bearer realm="interpret"'})


def is_experimenter_key(state: GatewayState, secret: str) -> bool:
    return hmac.compare_digest(secret.encode(errors="surrogatepass"),
                               state.settings.experimenter_key.get_secret_value().encode())


def _could_be_token(token: str) -> bool:
    """Whether `token` has the shape of a token at all; anything else is refused unasked."""
    return len(token) <= MAX_TOKEN_CHARS and plain_text_problem(token) is None


async def participant_for_token(state: GatewayState, token: str) -> StoreParticipant:
    """The participant a token belongs to, or a 401 saying the token is not valid."""
    invalid = _unauthorized("this participant token is not valid: join again with your join "
                            "code (POST /api/v1/join)")
    if not _could_be_token(token):
        raise invalid  # a 300-character "token" is no token, not a malformed request
    cached = state.tokens.get(token)
    if cached is not None:
        return cached
    try:
        participant = await state.store.authenticate(token)
    except (NotFound, Unauthorized, InvalidInput):
        raise invalid from None
    state.tokens.put(token, participant)
    return participant


async def require_experimenter(request: Request, _bearer: BearerCredentials,
                               _key: ApiKeyHeaderValue) -> Experimenter:
    state = get_state(request)
    secret = _secret_from_headers(request)
    if secret is None:
        raise _unauthorized("this route needs the experimenter key: send "
                            "'Authorization: Bearer <key>' or 'X-API-Key: <key>'")
    if is_experimenter_key(state, secret):
        return Experimenter()
    # A valid participant token is the wrong role (403), anything else is no credential (401).
    try:
        await participant_for_token(state, secret)
    except ApiError:
        raise _unauthorized("the experimenter key is wrong: send the key from "
                            "INTERPRET_GATEWAY_EXPERIMENTER_KEY") from None
    raise ApiError(403, "forbidden", "participants cannot use experimenter routes")


async def require_participant(request: Request, _bearer: BearerCredentials) -> StoreParticipant:
    state = get_state(request)
    secret = _secret_from_headers(request)
    if secret is None:
        raise _unauthorized("this route needs a participant token: send "
                            "'Authorization: Bearer <token>' (POST /api/v1/join gives one)")
    if is_experimenter_key(state, secret):
        raise ApiError(403, "forbidden", "this route belongs to a participant: use the token "
                       "the participant got from POST /api/v1/join")
    return await participant_for_token(state, secret)


ExperimenterDep = Annotated[Experimenter, Depends(require_experimenter)]
ParticipantDep = Annotated[StoreParticipant, Depends(require_participant)]
