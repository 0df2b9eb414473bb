"""Plain data behind the terminal app: no Textual here (as frogmouth's `data/`).

`document` edits a scenario as a TOML-ready dict and checks it with `core.scenario.parse`;
`projection` turns a scenario and a path into character cells; `results` summarises runs like
the paper's Tables 4-5; `runs` is one run (result, scene, verified motion) and the app's one
call into `core.pipeline`; `planning` runs the planners in their own process; `board_session`
owns one board connection; `recording` wraps `core.recording`.
"""
