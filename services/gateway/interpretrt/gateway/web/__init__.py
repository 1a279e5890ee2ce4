"""The web interface: participant and experimenter pages served by the gateway itself.

`mount_web(app)` adds the page routes (`/` to join; the protocol's `/consent`, `/background`,
`/practice`, `/questionnaire`, `/debrief`, `/done`, `/withdrawn`; the teaching pages `/home`,
`/drive`, `/watch`, `/strategy`; `/experimenter`) and the static files under `/static` to a gateway
app. The pages are plain HTML with ES modules and talk only to the public API under `/api/v1`;
there is no build step and nothing here reads the store or the simulator directly.
"""

from __future__ import annotations

from interpretrt.gateway.web.mount import PAGES, mount_web

__all__ = ["PAGES", "mount_web"]
