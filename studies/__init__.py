"""User studies on the simulated pin display, with people or agents as participants.

protocol (YAML protocols, Latin-square counterbalancing, seeded plans), scenes (trial scenes on
the pin area), log (crash-safe JSON Lines, docs/LOG_SCHEMA.md), game (the pygame session),
simulate (agents through the envs), replay and metrics (what the finger felt; accuracy,
confusion, information transfer, exploration), compare (paired label-set comparison), sweep
(process pool or Ray) and report (CSV, JSON, PNG). CLI: ``semsynth study``.
"""
