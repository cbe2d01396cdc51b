"""The closed loop as a user runs it: one MuJoCo episode (:mod:`~butterfly_mj.runs.episode`) and
campaigns of many (:mod:`~butterfly_mj.runs.campaign`: the spec and the shipped specs,
:mod:`~butterfly_mj.runs.campaign_run`: the runner, :mod:`~butterfly_mj.runs.campaign_report`:
the report). The report's own studies are in :mod:`butterfly_mj.studies`, which may use this
wing; this wing never imports them."""
