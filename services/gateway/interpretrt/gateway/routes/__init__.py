"""The gateway's routers: one module per part of the participant's loop, plus the experimenter."""
