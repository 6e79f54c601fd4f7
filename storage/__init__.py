"""gaitwatch.storage: the SQLite database of gait parameters (never an image).

- `gaitwatch.storage.db`: ``open_database(path) -> Database`` (WAL, foreign keys, busy
  timeout, file mode 0600, Alembic migrations to head), ``Database.session(write=False)``.
- `gaitwatch.storage.schemas`: ``EpisodeCreate`` (what the daemon stores), ``NightlyReport``.
- `gaitwatch.storage.repository`: ``record_episode(*, session, episode) -> int`` and readers.
- `gaitwatch.storage.summaries`: local days, daily medians, trends per week.
- `gaitwatch.storage.reports`: ``compute_nightly_report``, ``catch_up_reports``.
- `gaitwatch.storage.retention`: ``apply_retention``.
"""
