"""`interpret study simulate`: the paper's study run by scripted layperson participants.

Everything goes through the gateway's public REST API and its live-driving socket, as a lab's
participants and experimenter would use them:

- `profiles`, `driver`, `instructions`: who the participants are and how they drive and speak;
- `participant`, `teaching`, `questionnaire`, `live`, `session`, `client`: one participant's
  way through the protocol (consent to debrief);
- `study`, `runner`, `system`: the experimenter's side and the whole run, on a running system or
  one started here;
- `simulate`, `report`, `progress`: analysing the export and printing the result.
"""
